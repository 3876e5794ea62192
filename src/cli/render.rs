//! `cempack render`: PNG slices and SVG plots of an image ([`cempack::render`]).

use super::psd_args::PsdArgs;
use anyhow::Context;
use cempack::analysis::estimate::ImageEstimate;
use cempack::render::Pictures;
use clap::Args;
use std::path::PathBuf;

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

pub fn run(a: RenderArgs) -> anyhow::Result<()> {
    if a.dry_run {
        return super::estimate::image_dry_run(ImageEstimate::render(&a.image));
    }
    let pictures = Pictures::load(&a.image, &a.slice, a.scale, a.pimg.as_deref())?;
    let psd = if a.psd.is_empty() {
        None
    } else {
        Some(a.psd.resolve(0.5, 100.0, None)?)
    };
    if psd.is_some() && pictures.pimg.is_none() {
        anyhow::bail!("a PSD plot needs the particle image: add --pimg FILE");
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("create {}", a.out.display()))?;
    for p in pictures.write(&a.out, psd.as_ref())? {
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
