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
    pub order: Option<super::generate::OrderArg>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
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
}

pub fn run(a: AnalyzeArgs) -> anyhow::Result<()> {
    use cempack::io::vcctl::{self, VoxelOrder};
    let order = a.order.map(|o| match o {
        super::generate::OrderArg::ZFastest => VoxelOrder::ZFastest,
        super::generate::OrderArg::XFastest => VoxelOrder::XFastest,
    });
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
    };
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
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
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
    Ok(())
}
