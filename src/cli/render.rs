//! `cempack render`: PNG slices and SVG plots of an image.

use super::psd_args::PsdArgs;
use anyhow::Context;
use cempack::io::vcctl;
use cempack::render::{slice, svg};
use clap::Args;
use std::path::{Path, PathBuf};

/// Options of `cempack render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The phase image (.img).
    pub image: PathBuf,
    /// A slice to draw, `xy:K`, `xz:K` or `yz:K` (K a voxel index; the plane alone
    /// means its centre). Repeatable. Default: xy, xz and yz through the centre.
    #[arg(long, value_name = "PLANE:K")]
    pub slice: Vec<String>,
    /// Output folder (created if missing).
    #[arg(long, short, default_value = ".", value_name = "DIR")]
    pub out: PathBuf,
    /// Pixels per voxel edge.
    #[arg(long, default_value_t = 4)]
    pub scale: usize,
    /// Particle image: with a PSD (--psd ...), also plot requested vs achieved PSD.
    #[arg(long, value_name = "FILE")]
    pub pimg: Option<PathBuf>,
    #[command(flatten)]
    pub psd: PsdArgs,
    /// Print the image size and the estimated memory and time; do nothing else.
    #[arg(long)]
    pub dry_run: bool,
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "image".into())
}

/// Achieved PSD of a particle image: `(volume-equivalent diameter um, volume fraction)`
/// per particle, summed per 1-voxel diameter class.
pub fn achieved_psd(pimg: &cempack::ParticleImage) -> Vec<(f64, f64)> {
    let max = pimg.max_id() as usize;
    let mut size = vec![0u64; max + 1];
    for &id in &pimg.ids {
        if id != 0 {
            size[id as usize] += 1;
        }
    }
    let res = pimg.lattice.resolution_um;
    let mut classes: std::collections::BTreeMap<u64, f64> = Default::default();
    for &v in size.iter().filter(|&&v| v > 0) {
        let d = (6.0 * v as f64 / std::f64::consts::PI).cbrt() * res;
        *classes.entry(d.round().max(1.0) as u64).or_default() += v as f64;
    }
    classes.into_iter().map(|(d, v)| (d as f64, v)).collect()
}

pub fn run(a: RenderArgs) -> anyhow::Result<()> {
    if a.dry_run {
        return super::estimate::image_dry_run(&a.image, "render", 4.0, 25.0);
    }
    let (_, img) = vcctl::read_img_file(&a.image, None)?;
    let dims = img.lattice.dims;
    let slices = if a.slice.is_empty() {
        slice::Slice::centres(dims)
    } else {
        a.slice
            .iter()
            .map(|s| slice::Slice::parse(s, dims))
            .collect::<Result<Vec<_>, _>>()?
    };
    if a.scale == 0 || a.scale > 64 {
        anyhow::bail!("invalid --scale {}: use 1 to 64 pixels per voxel", a.scale);
    }
    let pimg = match &a.pimg {
        Some(p) => {
            let (_, pi) = vcctl::read_pimg_file(p, None)?;
            vcctl::check_pair(p, &img.lattice, &pi.lattice)?;
            Some(pi)
        }
        None => None,
    };
    let psd = if a.psd.is_empty() {
        None
    } else {
        Some(a.psd.resolve(0.5, 100.0, None)?)
    };
    if psd.is_some() && pimg.is_none() {
        anyhow::bail!("a PSD plot needs the particle image: add --pimg FILE");
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("create {}", a.out.display()))?;
    let name = stem(&a.image);
    let mut written = cempack::render::write_pictures(&img, &a.out, &name, &slices, a.scale)?;
    if let (Some(psd), Some(pi)) = (psd, pimg) {
        let p = a.out.join(format!("{name}-psd.svg"));
        cempack::render::write_svg(&p, &svg::psd_plot(&psd.points, &achieved_psd(&pi)))?;
        written.push(p);
    }
    for p in written {
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
