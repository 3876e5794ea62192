//! `cempack analyze`: what an image holds.

use clap::Args;
use std::path::PathBuf;

/// Options of `cempack analyze`.
#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// Phase image (.img, any header variant VCCTL or THAMES writes).
    pub image: PathBuf,
    /// Particle image (.pimg) of the same size: adds particle count and size histogram.
    #[arg(long, value_name = "FILE.pimg")]
    pub pimg: Option<PathBuf>,
    /// Voxel order of the files [default: from the header: z-fastest for 7.0, x-fastest for
    /// headerless and THAMES files].
    #[arg(long, value_enum)]
    pub order: Option<cempack::io::vcctl::VoxelOrder>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Porosity profile along x, y and z.
    #[arg(long)]
    pub profile: bool,
    /// Wall-effect (ITZ) thickness at both ends of this axis (x, y or z).
    #[arg(long, value_name = "AXIS")]
    pub itz: Option<char>,
    /// Porosity margin above the bulk that counts as wall effect.
    #[arg(long, default_value_t = 0.02)]
    pub itz_margin: f64,
    /// Smoothing window (slices) of the wall-effect profile.
    #[arg(long, default_value_t = 3)]
    pub itz_window: usize,
    /// REV analysis (the paper's Eq. 9, 8 corner sub-cubes per size, chi^2 < 0.03 %).
    #[arg(long)]
    pub rev: bool,
    /// Cube edges for --rev, comma separated [default: 10, 20, ... up to the region].
    #[arg(long, value_name = "L,L,...")]
    pub rev_sizes: Option<String>,
    /// Restrict --rev to a band of z slices, Z0:Z1 (e.g. the bulk of a packed bed).
    #[arg(long, value_name = "Z0:Z1")]
    pub z_range: Option<String>,
    /// Coordination numbers from the --pimg (paper's Moore rule and face contacts).
    #[arg(long, requires = "pimg")]
    pub coordination: bool,
    /// Smallest particle (voxels) whose coordination is counted (2 skips one-voxel fines).
    #[arg(long, default_value_t = 2)]
    pub min_voxels: u32,
    /// Treat z as walled (a packed bed) instead of periodic for --coordination.
    #[arg(long)]
    pub walled_z: bool,
    /// Two-point correlation S(r) of this set of phases (names or ids, comma separated,
    /// e.g. `1,2` for the silicates), by FFT over the periodic box.
    #[arg(long, value_name = "PHASES")]
    pub two_point: Option<String>,
    /// Largest distance (voxels) of --two-point.
    #[arg(long, default_value_t = 30)]
    pub r_max: usize,
    /// Surface-area fraction of each solid phase (voxel faces shared with pore).
    #[arg(long)]
    pub surface: bool,
    /// Also write profile.csv, rev.csv, coordination.csv, two-point.csv into this folder.
    #[arg(long, value_name = "DIR")]
    pub csv: Option<PathBuf>,
    /// Print the image size and the estimated memory and time; do nothing else.
    #[arg(long)]
    pub dry_run: bool,
}

#[derive(serde::Serialize)]
struct PhaseRow {
    id: u8,
    name: String,
    voxels: u64,
    volume_fraction: f64,
}

#[derive(serde::Serialize)]
struct SizeBin {
    /// Equivalent diameter class (voxels): the cube root of 6V/pi rounded.
    diameter_voxels: u32,
    particles: u64,
    voxels: u64,
}

#[derive(serde::Serialize)]
struct Report {
    image: String,
    header: cempack::io::vcctl::ImgHeader,
    dims: [usize; 3],
    resolution_um: f64,
    porosity: f64,
    solid_fraction: f64,
    wc_ratio: f64,
    phases: Vec<PhaseRow>,
    #[serde(skip_serializing_if = "Option::is_none")]
    particles: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_particle_id: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    solid_voxels_without_particle: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    size_histogram: Option<Vec<SizeBin>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    porosity_profile: Option<[Vec<f64>; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    wall_effect: Option<cempack::analysis::profile::WallEffect>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rev: Option<cempack::analysis::rev::Rev>,
    #[serde(skip_serializing_if = "Option::is_none")]
    coordination: Option<cempack::analysis::coordination::Coordination>,
    #[serde(skip_serializing_if = "Option::is_none")]
    two_point: Option<TwoPointReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    surface_fractions: Option<Vec<SurfaceRow>>,
}

#[derive(serde::Serialize)]
struct TwoPointReport {
    phases: Vec<u8>,
    r_um: Vec<f64>,
    s: Vec<f64>,
    normalised: Vec<f64>,
}

#[derive(serde::Serialize)]
struct SurfaceRow {
    id: u8,
    name: String,
    surface_fraction: f64,
}

pub fn run(a: AnalyzeArgs) -> anyhow::Result<()> {
    if a.dry_run {
        // The image (3-4 bytes per voxel while read), the particle image (4 + text) and
        // the per-particle contact lists of --coordination.
        let per_voxel = 4.0 + if a.pimg.is_some() { 10.0 } else { 0.0 };
        let ns = 30.0
            + if a.coordination { 300.0 } else { 0.0 }
            + if a.two_point.is_some() { 400.0 } else { 0.0 };
        return super::estimate::image_dry_run(&a.image, "analyze", per_voxel, ns);
    }
    use cempack::io::vcctl;
    let order = a.order;
    let (header, img) = vcctl::read_img_file(&a.image, order)?;
    let counts = img.counts();
    let n = img.voxels.len() as f64;
    let phases: Vec<PhaseRow> = counts
        .iter()
        .enumerate()
        .filter(|(_, &c)| c > 0)
        .map(|(id, &c)| PhaseRow {
            id: id as u8,
            name: cempack::phase::name(id as u8),
            voxels: c,
            volume_fraction: c as f64 / n,
        })
        .collect();
    let mut report = Report {
        image: a.image.display().to_string(),
        dims: img.lattice.dims,
        resolution_um: img.lattice.resolution_um,
        header,
        porosity: counts[0] as f64 / n,
        solid_fraction: 1.0 - counts[0] as f64 / n,
        wc_ratio: cempack::mix::wc_from_counts(&counts),
        phases,
        particles: None,
        max_particle_id: None,
        solid_voxels_without_particle: None,
        size_histogram: None,
        porosity_profile: None,
        wall_effect: None,
        rev: None,
        coordination: None,
        two_point: None,
        surface_fractions: None,
    };
    let mut pimg_loaded = None;
    if let Some(pp) = &a.pimg {
        let (_, pimg) = vcctl::read_pimg_file(pp, order)?;
        vcctl::check_pair(pp, &img.lattice, &pimg.lattice)?;
        let max = pimg.max_id();
        let mut sizes = vec![0u64; max as usize + 1];
        let mut orphans = 0u64;
        for (i, &id) in pimg.ids.iter().enumerate() {
            sizes[id as usize] += 1;
            if id == 0 && img.voxels[i] != 0 {
                orphans += 1;
            }
        }
        let mut bins: Vec<SizeBin> = Vec::new();
        let mut count = 0;
        for &v in sizes.iter().skip(1).filter(|&&v| v > 0) {
            count += 1;
            let d = ((6.0 * v as f64 / std::f64::consts::PI).cbrt())
                .round()
                .max(1.0) as u32;
            match bins.iter_mut().find(|b| b.diameter_voxels == d) {
                Some(b) => {
                    b.particles += 1;
                    b.voxels += v;
                }
                None => bins.push(SizeBin {
                    diameter_voxels: d,
                    particles: 1,
                    voxels: v,
                }),
            }
        }
        bins.sort_by_key(|b| b.diameter_voxels);
        report.particles = Some(count);
        report.max_particle_id = Some(max);
        report.solid_voxels_without_particle = Some(orphans);
        report.size_histogram = Some(bins);
        pimg_loaded = Some(pimg);
    }
    use cempack::analysis::{coordination, profile, rev};
    if a.profile || a.itz.is_some() {
        report.porosity_profile = Some([0, 1, 2].map(|ax| profile::porosity_profile(&img, ax)));
    }
    if let Some(c) = a.itz {
        let axis = match c {
            'x' => 0,
            'y' => 1,
            'z' => 2,
            _ => anyhow::bail!("invalid --itz `{c}`: expected x, y or z"),
        };
        let prof = &report.porosity_profile.as_ref().expect("profile")[axis];
        report.wall_effect = Some(profile::wall_effect(
            prof,
            axis,
            a.itz_margin,
            a.itz_window,
            img.lattice.resolution_um,
        ));
    }
    if a.rev {
        let d = img.lattice.dims;
        let mut region = [[0, d[0]], [0, d[1]], [0, d[2]]];
        if let Some(r) = &a.z_range {
            let (z0, z1) = r
                .split_once(':')
                .and_then(|(p, q)| {
                    Some((
                        p.trim().parse::<usize>().ok()?,
                        q.trim().parse::<usize>().ok()?,
                    ))
                })
                .filter(|&(p, q)| p < q && q <= d[2])
                .ok_or_else(|| {
                    anyhow::anyhow!(
                        "invalid --z-range `{r}`: expected Z0:Z1 with Z0 < Z1 <= {}",
                        d[2]
                    )
                })?;
            region[2] = [z0, z1];
        }
        let extent = (0..3)
            .map(|k| region[k][1] - region[k][0])
            .min()
            .unwrap_or(0);
        let sizes: Vec<usize> = match &a.rev_sizes {
            Some(list) => list
                .split(',')
                .map(|t| {
                    t.trim().parse::<usize>().map_err(|_| {
                        anyhow::anyhow!(
                            "invalid --rev-sizes `{list}`: `{t}` is not a positive integer"
                        )
                    })
                })
                .collect::<anyhow::Result<_>>()?,
            None => (1..).map(|k| 10 * k).take_while(|&l| l <= extent).collect(),
        };
        report.rev = Some(rev::rev(&img, &sizes, region, rev::PAPER_CRITERION));
    }
    if a.coordination {
        let mut p = pimg_loaded.take().expect("--coordination requires --pimg");
        if a.walled_z {
            p.lattice = cempack::Lattice::walled_z(p.lattice.dims, p.lattice.resolution_um);
        }
        report.coordination = Some(coordination::coordination(&p, a.min_voxels));
    }
    if let Some(list) = &a.two_point {
        let mut ids = Vec::new();
        for t in list.split(',') {
            let p = cempack::phase::by_name(t.trim()).ok_or_else(|| {
                anyhow::anyhow!("invalid --two-point `{list}`: `{t}` is not a phase name or id")
            })?;
            ids.push(p.id);
        }
        let tp = cempack::analysis::correlation::two_point(&img, &ids, a.r_max);
        report.two_point = Some(TwoPointReport {
            normalised: tp.normalised(),
            phases: ids,
            r_um: tp.r_um.clone(),
            s: tp.s.clone(),
        });
    }
    if a.surface {
        let solid: Vec<u8> = report
            .phases
            .iter()
            .map(|p| p.id)
            .filter(|&id| id != 0)
            .collect();
        report.surface_fractions = Some(
            cempack::analysis::surface::surface_fractions(&img, &solid)
                .into_iter()
                .map(|(id, f)| SurfaceRow {
                    id,
                    name: cempack::phase::name(id),
                    surface_fraction: f,
                })
                .collect(),
        );
    }
    if let Some(dir) = &a.csv {
        write_csvs(dir, &report)?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    print_text(&report);
    Ok(())
}

fn write_csvs(dir: &std::path::Path, r: &Report) -> anyhow::Result<()> {
    use std::io::Write;
    std::fs::create_dir_all(dir)?;
    if let Some(p) = &r.porosity_profile {
        cempack::io::atomic::write_file(&dir.join("profile.csv"), |w| {
            writeln!(w, "axis,slice,porosity")?;
            for (axis, prof) in ["x", "y", "z"].iter().zip(p) {
                for (i, v) in prof.iter().enumerate() {
                    writeln!(w, "{axis},{i},{v}")?;
                }
            }
            Ok(())
        })?;
    }
    if let Some(rev) = &r.rev {
        cempack::io::atomic::write_file(&dir.join("rev.csv"), |w| {
            writeln!(w, "size,mean_porosity,chi2,p1,p2,p3,p4,p5,p6,p7,p8")?;
            for row in &rev.rows {
                let ps: Vec<String> = row.porosities.iter().map(|p| p.to_string()).collect();
                writeln!(w, "{},{},{},{}", row.size, row.mean, row.chi2, ps.join(","))?;
            }
            Ok(())
        })?;
    }
    if let Some(t) = &r.two_point {
        cempack::io::atomic::write_file(&dir.join("two-point.csv"), |w| {
            writeln!(w, "r_um,s,normalised")?;
            for i in 0..t.s.len() {
                writeln!(w, "{},{},{}", t.r_um[i], t.s[i], t.normalised[i])?;
            }
            Ok(())
        })?;
    }
    if let Some(c) = &r.coordination {
        cempack::io::atomic::write_file(&dir.join("coordination.csv"), |w| {
            writeln!(w, "contacts,particles_moore,particles_face")?;
            let max = c
                .histogram_moore
                .keys()
                .chain(c.histogram_face.keys())
                .copied()
                .max()
                .unwrap_or(0);
            for k in 0..=max {
                writeln!(
                    w,
                    "{k},{},{}",
                    c.histogram_moore.get(&k).copied().unwrap_or(0),
                    c.histogram_face.get(&k).copied().unwrap_or(0)
                )?;
            }
            Ok(())
        })?;
    }
    Ok(())
}

fn print_text(report: &Report) {
    println!("{}", report.image);
    println!(
        "  header {:?} (version {}), {}x{}x{} voxels at {} um/voxel",
        report.header.kind,
        report.header.version,
        report.dims[0],
        report.dims[1],
        report.dims[2],
        report.resolution_um
    );
    println!(
        "  porosity {:.4}, solid fraction {:.4}, w/c {:.3}",
        report.porosity, report.solid_fraction, report.wc_ratio
    );
    for p in &report.phases {
        println!(
            "  phase {:>2} {:<10} {:>10} voxels  {:.4}",
            p.id, p.name, p.voxels, p.volume_fraction
        );
    }
    if let (Some(c), Some(m), Some(h)) = (
        report.particles,
        report.max_particle_id,
        &report.size_histogram,
    ) {
        println!(
            "  {c} particles, largest id {m}, {} solid voxels outside any particle",
            report.solid_voxels_without_particle.unwrap_or(0)
        );
        println!("  equivalent diameter (voxels): particles, voxels");
        for b in h {
            println!(
                "    {:>4}: {:>8} {:>10}",
                b.diameter_voxels, b.particles, b.voxels
            );
        }
    }
    if let Some(w) = &report.wall_effect {
        let t = |v: Option<usize>| {
            v.map(|t| format!("{:.1} um", t as f64 * w.resolution_um))
                .unwrap_or_else(|| "not reached".into())
        };
        println!(
            "  wall effect along {}: bulk porosity {:.4}; thickness (porosity > bulk + {}) low end {}, high end {}",
            ["x", "y", "z"][w.axis], w.bulk_porosity, w.margin, t(w.thickness_low), t(w.thickness_high)
        );
    }
    if let Some(r) = &report.rev {
        println!("  REV (8 corner sub-cubes, chi^2 < {}):", r.criterion);
        for row in &r.rows {
            println!(
                "    L={:>4}: mean porosity {:.4}, chi^2 {:.2e}",
                row.size, row.mean, row.chi2
            );
        }
        match r.rev_size {
            Some(l) => println!("    REV size {l} voxels"),
            None => println!("    no size meets the criterion"),
        }
    }
    if let Some(t) = &report.two_point {
        println!(
            "  two-point correlation of phases {:?}: S(0) = {:.4}",
            t.phases,
            t.s.first().copied().unwrap_or(0.0)
        );
        for i in (0..t.s.len()).step_by(5) {
            println!(
                "    r = {:>5.1} um: S {:.4}, normalised {:.4}",
                t.r_um[i], t.s[i], t.normalised[i]
            );
        }
    }
    if let Some(rows) = &report.surface_fractions {
        println!("  surface-area fractions (faces shared with pore):");
        for r in rows {
            println!(
                "    phase {:>2} {:<10} {:.4}",
                r.id, r.name, r.surface_fraction
            );
        }
    }
    if let Some(c) = &report.coordination {
        println!(
            "  coordination of {} particles (>= {} voxels): Moore rule {:.2}, face contacts {:.2}, rattlers (< 4) {}, without rattlers {:.2}",
            c.particles, c.min_voxels, c.mean_moore, c.mean_face, c.rattlers, c.mean_moore_without_rattlers
        );
    }
}
