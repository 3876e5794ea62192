//! What an image holds: dimensions, phase fractions, porosity, particle statistics and
//! the optional analyses of `cempack analyze`, as one serialisable [`Report`], its text
//! form ([`Report::to_text`]) and its CSV tables ([`Report::write_csvs`]).

use crate::analysis::coordination::{self, Coordination};
use crate::analysis::profile::{self, WallEffect};
use crate::analysis::rev::{self, Rev};
use crate::error::{Error, Result};
use crate::io::vcctl::{self, ImgHeader, VoxelOrder};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// `writeln!` into a `String` (which cannot fail).
macro_rules! wln {
    ($s:expr, $($t:tt)*) => {{
        let _ = writeln!($s, $($t)*);
    }};
}

/// What to analyse besides the phase fractions. The text fields are the command line's
/// spelling and are checked against the image.
#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// Voxel order of the files (`None`: from the header).
    pub order: Option<VoxelOrder>,
    /// Particle image of the same size: particle count and size histogram.
    pub pimg: Option<PathBuf>,
    /// Porosity profile along x, y and z.
    pub profile: bool,
    /// Wall-effect (ITZ) thickness at both ends of this axis (`x`, `y` or `z`).
    pub itz: Option<char>,
    /// Porosity margin above the bulk that counts as wall effect.
    pub itz_margin: f64,
    /// Smoothing window (slices) of the wall-effect profile.
    pub itz_window: usize,
    /// REV analysis (the paper's Eq. 9).
    pub rev: bool,
    /// Cube edges of the REV analysis, comma separated (`None`: 10, 20, ... up to the region).
    pub rev_sizes: Option<String>,
    /// The band of z slices of the REV analysis, `Z0:Z1` (`None`: the whole box).
    pub z_range: Option<String>,
    /// Coordination numbers from the particle image.
    pub coordination: bool,
    /// Smallest particle (voxels) whose coordination is counted.
    pub min_voxels: u32,
    /// Treat z as walled instead of periodic for the coordination numbers.
    pub walled_z: bool,
    /// Two-point correlation of this set of phases (names or ids, comma separated).
    pub two_point: Option<String>,
    /// Largest distance (voxels) of the two-point correlation.
    pub r_max: usize,
    /// Surface-area fraction of each solid phase.
    pub surface: bool,
    /// Shape statistics of the grains of at least `min_voxels` voxels, from the particle
    /// image ([`crate::analysis::grains`]).
    pub grains: bool,
}

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions {
            order: None,
            pimg: None,
            profile: false,
            itz: None,
            itz_margin: 0.02,
            itz_window: 3,
            rev: false,
            rev_sizes: None,
            z_range: None,
            coordination: false,
            min_voxels: 2,
            walled_z: false,
            two_point: None,
            r_max: 30,
            surface: false,
            grains: false,
        }
    }
}

/// One phase present in the image.
#[derive(Debug, Clone, Serialize)]
pub struct PhaseRow {
    /// Phase id.
    pub id: u8,
    /// VCCTL name.
    pub name: String,
    /// Voxels of the phase.
    pub voxels: u64,
    /// Their fraction of the box.
    pub volume_fraction: f64,
}

/// One class of the particle size histogram.
#[derive(Debug, Clone, Serialize)]
pub struct SizeBin {
    /// Equivalent diameter class (voxels): the cube root of 6V/pi rounded.
    pub diameter_voxels: u32,
    /// Particles in the class.
    pub particles: u64,
    /// Their voxels.
    pub voxels: u64,
}

/// The two-point correlation of a set of phases.
#[derive(Debug, Clone, Serialize)]
pub struct TwoPointReport {
    /// The phases.
    pub phases: Vec<u8>,
    /// Distances (micrometres).
    pub r_um: Vec<f64>,
    /// S(r).
    pub s: Vec<f64>,
    /// Normalised S(r), 1 at r = 0 and 0 for no correlation.
    pub normalised: Vec<f64>,
}

/// The surface-area fraction of one solid phase.
#[derive(Debug, Clone, Serialize)]
pub struct SurfaceRow {
    /// Phase id.
    pub id: u8,
    /// VCCTL name.
    pub name: String,
    /// Its share of the voxel faces shared with pore.
    pub surface_fraction: f64,
    /// Its specific surface: faces shared with pore per voxel of the phase.
    pub specific_surface: f64,
}

/// What an image holds (`cempack analyze`, and its `--json` form).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The image file, as given.
    pub image: String,
    /// Its header.
    pub header: ImgHeader,
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// Micrometres per voxel.
    pub resolution_um: f64,
    /// Pore fraction.
    pub porosity: f64,
    /// 1 - porosity.
    pub solid_fraction: f64,
    /// w/c ratio from the phase counts.
    pub wc_ratio: f64,
    /// Every phase present.
    pub phases: Vec<PhaseRow>,
    /// Particles of the particle image.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub particles: Option<u64>,
    /// Largest particle id.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_particle_id: Option<u32>,
    /// Solid voxels with particle id 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solid_voxels_without_particle: Option<u64>,
    /// Particle size histogram.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub size_histogram: Option<Vec<SizeBin>>,
    /// Porosity profile along x, y and z.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub porosity_profile: Option<[Vec<f64>; 3]>,
    /// The wall effect along one axis.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wall_effect: Option<WallEffect>,
    /// The REV analysis.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rev: Option<Rev>,
    /// Coordination numbers.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coordination: Option<Coordination>,
    /// Two-point correlation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub two_point: Option<TwoPointReport>,
    /// Surface-area fractions of the solid phases.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub surface_fractions: Option<Vec<SurfaceRow>>,
    /// Shape statistics of the grains.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grains: Option<GrainsReport>,
}

/// Shape statistics of the grains (`--grains`): their means, and every grain for
/// `grains.csv`.
#[derive(Debug, Clone, Serialize)]
pub struct GrainsReport {
    /// Smallest grain counted (voxels).
    pub min_voxels: u32,
    /// Means over the grains counted.
    pub means: crate::analysis::grains::GrainMeans,
    /// Every grain counted (written to `grains.csv`, not to the JSON report).
    #[serde(skip)]
    pub rows: Vec<crate::analysis::grains::GrainStats>,
}

/// The size histogram of the particles of `pimg`, and the solid voxels of `img` outside
/// any particle.
fn size_histogram(
    img: &crate::PhaseImage,
    pimg: &crate::ParticleImage,
) -> (u64, Vec<SizeBin>, u64) {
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
    (count, bins, orphans)
}

/// The region and cube edges of the REV analysis.
fn rev_region(dims: [usize; 3], o: &ReportOptions) -> Result<([[usize; 2]; 3], Vec<usize>)> {
    let d = dims;
    let mut region = [[0, d[0]], [0, d[1]], [0, d[2]]];
    if let Some(r) = &o.z_range {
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
                Error::invalid(
                    format!("--z-range `{r}`"),
                    format!("expected Z0:Z1 with Z0 < Z1 <= {}", d[2]),
                )
            })?;
        region[2] = [z0, z1];
    }
    let extent = (0..3)
        .map(|k| region[k][1] - region[k][0])
        .min()
        .unwrap_or(0);
    let sizes: Vec<usize> = match &o.rev_sizes {
        Some(list) => list
            .split(',')
            .map(|t| {
                let bad = || {
                    Error::invalid(
                        format!("--rev-sizes `{list}`"),
                        format!("`{t}` is not a positive integer"),
                    )
                };
                let l = t.trim().parse::<usize>().map_err(|_| bad())?;
                if l == 0 {
                    return Err(bad());
                }
                if l > extent {
                    return Err(Error::invalid(
                        format!("--rev-sizes `{list}`"),
                        format!("a cube of {l} voxels does not fit in the {extent}-voxel region"),
                    ));
                }
                Ok(l)
            })
            .collect::<Result<_>>()?,
        None => (1..).map(|k| 10 * k).take_while(|&l| l <= extent).collect(),
    };
    Ok((region, sizes))
}

impl Report {
    /// Read the image at `image` (and the options' particle image) and analyse it.
    pub fn from_files(image: &Path, o: &ReportOptions) -> Result<Report> {
        if o.itz_window == 0 {
            return Err(Error::invalid("--itz-window 0", "must be at least 1 slice"));
        }
        let (header, img) = vcctl::read_img_file(image, o.order)?;
        let counts = img.counts();
        let n = img.voxels.len() as f64;
        let phases: Vec<PhaseRow> = counts
            .iter()
            .enumerate()
            .filter(|(_, &c)| c > 0)
            .map(|(id, &c)| PhaseRow {
                id: id as u8,
                name: crate::phase::name(id as u8),
                voxels: c,
                volume_fraction: c as f64 / n,
            })
            .collect();
        let mut report = Report {
            image: image.display().to_string(),
            dims: img.lattice.dims,
            resolution_um: img.lattice.resolution_um,
            header,
            porosity: counts[0] as f64 / n,
            solid_fraction: 1.0 - counts[0] as f64 / n,
            wc_ratio: crate::mix::wc_from_counts(&counts),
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
            grains: None,
        };
        let mut pimg_loaded = None;
        if let Some(pp) = &o.pimg {
            let (_, pimg) = vcctl::read_pimg_file(pp, o.order)?;
            vcctl::check_pair(pp, &img.lattice, &pimg.lattice)?;
            let (count, bins, orphans) = size_histogram(&img, &pimg);
            report.particles = Some(count);
            report.max_particle_id = Some(pimg.max_id());
            report.solid_voxels_without_particle = Some(orphans);
            report.size_histogram = Some(bins);
            pimg_loaded = Some(pimg);
        }
        if o.profile || o.itz.is_some() {
            report.porosity_profile = Some([0, 1, 2].map(|ax| profile::porosity_profile(&img, ax)));
        }
        if let Some(c) = o.itz {
            let axis = match c {
                'x' => 0,
                'y' => 1,
                'z' => 2,
                _ => return Err(Error::invalid(format!("--itz `{c}`"), "expected x, y or z")),
            };
            let prof = &report.porosity_profile.as_ref().expect("profile")[axis];
            report.wall_effect = Some(profile::wall_effect(
                prof,
                axis,
                o.itz_margin,
                o.itz_window,
                img.lattice.resolution_um,
            ));
        }
        if o.rev {
            let (region, sizes) = rev_region(img.lattice.dims, o)?;
            report.rev = Some(rev::rev(&img, &sizes, region, rev::PAPER_CRITERION));
        }
        if o.grains {
            let p = pimg_loaded
                .as_ref()
                .ok_or_else(|| Error::invalid("grains", "needs the particle image (--pimg)"))?;
            let rows = crate::analysis::grains::grain_stats(p, o.min_voxels as u64);
            report.grains = Some(GrainsReport {
                min_voxels: o.min_voxels,
                means: crate::analysis::grains::means(&rows),
                rows,
            });
        }
        if o.coordination {
            let mut p = pimg_loaded.take().ok_or_else(|| {
                Error::invalid("coordination", "needs the particle image (--pimg)")
            })?;
            if o.walled_z {
                p.lattice = crate::Lattice::walled_z(p.lattice.dims, p.lattice.resolution_um);
            }
            report.coordination = Some(coordination::coordination(&p, o.min_voxels));
        }
        if let Some(list) = &o.two_point {
            let mut ids = Vec::new();
            for t in list.split(',') {
                let p = crate::phase::by_name(t.trim()).ok_or_else(|| {
                    Error::invalid(
                        format!("--two-point `{list}`"),
                        format!("`{t}` is not a phase name or id"),
                    )
                })?;
                ids.push(p.id);
            }
            let tp = crate::analysis::correlation::two_point(&img, &ids, o.r_max);
            report.two_point = Some(TwoPointReport {
                normalised: tp.normalised(),
                phases: ids,
                r_um: tp.r_um.clone(),
                s: tp.s.clone(),
            });
        }
        if o.surface {
            let solid: Vec<u8> = report
                .phases
                .iter()
                .map(|p| p.id)
                .filter(|&id| id != 0)
                .collect();
            let faces = crate::analysis::surface::phase_faces(&img);
            let counts = img.counts();
            report.surface_fractions = Some(
                crate::analysis::surface::surface_fractions(&img, &solid)
                    .into_iter()
                    .map(|(id, f)| SurfaceRow {
                        id,
                        name: crate::phase::name(id),
                        surface_fraction: f,
                        specific_surface: faces[id as usize] as f64
                            / counts[id as usize].max(1) as f64,
                    })
                    .collect(),
            );
        }
        Ok(report)
    }

    /// Write `profile.csv`, `rev.csv`, `two-point.csv`, `coordination.csv` and `grains.csv`
    /// (those the report holds) into the folder `dir`, which must exist.
    pub fn write_csvs(&self, dir: &Path) -> Result<()> {
        use std::io::Write;
        let r = self;
        if let Some(p) = &r.porosity_profile {
            crate::io::atomic::write_file(&dir.join("profile.csv"), |w| {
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
            crate::io::atomic::write_file(&dir.join("rev.csv"), |w| {
                writeln!(w, "size,mean_porosity,chi2,p1,p2,p3,p4,p5,p6,p7,p8")?;
                for row in &rev.rows {
                    let ps: Vec<String> = row.porosities.iter().map(|p| p.to_string()).collect();
                    writeln!(w, "{},{},{},{}", row.size, row.mean, row.chi2, ps.join(","))?;
                }
                Ok(())
            })?;
        }
        if let Some(t) = &r.two_point {
            crate::io::atomic::write_file(&dir.join("two-point.csv"), |w| {
                writeln!(w, "r_um,s,normalised")?;
                for i in 0..t.s.len() {
                    writeln!(w, "{},{},{}", t.r_um[i], t.s[i], t.normalised[i])?;
                }
                Ok(())
            })?;
        }
        if let Some(g) = &r.grains {
            crate::io::atomic::write_file(&dir.join("grains.csv"), |w| {
                writeln!(
                    w,
                    "id,voxels,volume_um3,faces,nfaces,length_um,width_um,thickness_um,nlength,nwidth"
                )?;
                for s in &g.rows {
                    writeln!(
                        w,
                        "{},{},{},{},{},{},{},{},{},{}",
                        s.id,
                        s.voxels,
                        s.volume_um3,
                        s.faces,
                        s.nfaces,
                        s.length_um,
                        s.width_um,
                        s.thickness_um,
                        s.nlength(),
                        s.nwidth()
                    )?;
                }
                Ok(())
            })?;
        }
        if let Some(c) = &r.coordination {
            crate::io::atomic::write_file(&dir.join("coordination.csv"), |w| {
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

    /// The text form of the report that `cempack analyze` prints, one line per fact.
    pub fn to_text(&self) -> String {
        let report = self;
        let mut s = String::new();

        wln!(s, "{}", report.image);
        wln!(
            s,
            "  header {:?} (version {}), {}x{}x{} voxels at {} um/voxel",
            report.header.kind,
            report.header.version,
            report.dims[0],
            report.dims[1],
            report.dims[2],
            report.resolution_um
        );
        wln!(
            s,
            "  porosity {:.4}, solid fraction {:.4}, w/c {:.3}",
            report.porosity,
            report.solid_fraction,
            report.wc_ratio
        );
        for p in &report.phases {
            wln!(
                s,
                "  phase {:>2} {:<10} {:>10} voxels  {:.4}",
                p.id,
                p.name,
                p.voxels,
                p.volume_fraction
            );
        }
        if let (Some(c), Some(m), Some(h)) = (
            report.particles,
            report.max_particle_id,
            &report.size_histogram,
        ) {
            wln!(
                s,
                "  {c} particles, largest id {m}, {} solid voxels outside any particle",
                report.solid_voxels_without_particle.unwrap_or(0)
            );
            wln!(s, "  equivalent diameter (voxels): particles, voxels");
            for b in h {
                wln!(
                    s,
                    "    {:>4}: {:>8} {:>10}",
                    b.diameter_voxels,
                    b.particles,
                    b.voxels
                );
            }
        }
        if let Some(w) = &report.wall_effect {
            let t = |v: Option<usize>| {
                v.map(|t| format!("{:.1} um", t as f64 * w.resolution_um))
                    .unwrap_or_else(|| "not reached".into())
            };
            wln!(s,
            "  wall effect along {}: bulk porosity {:.4}; thickness (porosity > bulk + {}) low end {}, high end {}",
            ["x", "y", "z"][w.axis], w.bulk_porosity, w.margin, t(w.thickness_low), t(w.thickness_high)
        );
        }
        if let Some(r) = &report.rev {
            wln!(s, "  REV (8 corner sub-cubes, chi^2 < {}):", r.criterion);
            for row in &r.rows {
                wln!(
                    s,
                    "    L={:>4}: mean porosity {:.4}, chi^2 {:.2e}",
                    row.size,
                    row.mean,
                    row.chi2
                );
            }
            match r.rev_size {
                Some(l) => wln!(s, "    REV size {l} voxels"),
                None => wln!(s, "    no size meets the criterion"),
            }
        }
        if let Some(t) = &report.two_point {
            wln!(
                s,
                "  two-point correlation of phases {:?}: S(0) = {:.4}",
                t.phases,
                t.s.first().copied().unwrap_or(0.0)
            );
            for i in (0..t.s.len()).step_by(5) {
                wln!(
                    s,
                    "    r = {:>5.1} um: S {:.4}, normalised {:.4}",
                    t.r_um[i],
                    t.s[i],
                    t.normalised[i]
                );
            }
        }
        if let Some(rows) = &report.surface_fractions {
            wln!(
                s,
                "  surface (faces shared with pore): share of all, and per voxel of the phase:"
            );
            for r in rows {
                wln!(
                    s,
                    "    phase {:>2} {:<10} {:.4}  {:.4}",
                    r.id,
                    r.name,
                    r.surface_fraction,
                    r.specific_surface
                );
            }
        }
        if let Some(g) = &report.grains {
            let m = &g.means;
            wln!(
                s,
                "  grain shapes ({} grains of >= {} voxels): mean volume {:.1} um^3, surface over the equal-volume sphere's {:.3}, length/thickness {:.3}, width/thickness {:.3}",
                m.grains, g.min_voxels, m.volume_um3, m.nsurface, m.nlength, m.nwidth
            );
        }
        if let Some(c) = &report.coordination {
            wln!(s,
            "  coordination of {} particles (>= {} voxels): Moore rule {:.2}, face contacts {:.2}, rattlers (< 4) {}, without rattlers {:.2}",
            c.particles, c.min_voxels, c.mean_moore, c.mean_face, c.rattlers, c.mean_moore_without_rattlers
        );
        }
        s
    }
}
