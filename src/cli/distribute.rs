//! `cempack distribute`: clinker phases for an existing image ([`cempack::clinker`]).
//! The JSON summary is specified in `formats/clinker-summary.md`.

use super::progress::Bar;
use anyhow::Context;
use cempack::analysis::estimate::ImageEstimate;
use cempack::clinker::{self, ClinkerData};
use clap::Args;
use std::path::{Path, PathBuf};

/// Options of `cempack distribute`.
#[derive(Debug, Args)]
pub struct DistributeArgs {
    /// The phase image (.img) whose cement is all phase 1.
    pub image: PathBuf,
    /// Built-in clinker data: cement140.
    #[arg(long, value_name = "NAME", conflicts_with_all = ["pfc", "correlation"])]
    pub clinker: Option<String>,
    /// Phase-fraction file (.pfc, see formats/pfc.md) or a built-in name
    /// (cement140, cement141, cement152); needs --correlation.
    #[arg(long, value_name = "FILE|NAME", requires = "correlation")]
    pub pfc: Option<PathBuf>,
    /// Root of the correlation files: ROOT.sil, ROOT.c3s, ROOT.c3a or ROOT.c4f, and for
    /// alkali sulfates ROOT.alu and ROOT.k2o or ROOT.n2o (formats/correlation.md).
    #[arg(long, value_name = "ROOT", requires = "pfc")]
    pub correlation: Option<PathBuf>,
    /// The particle image (.pimg): one-voxel particles then get clinker phases in the
    /// exact target proportions, apart from the correlated fields.
    #[arg(long, value_name = "FILE")]
    pub pimg: Option<PathBuf>,
    /// Seed of the random fields.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output image (default: IMAGE with `-clinker` before `.img`). The summary goes
    /// beside it as `<stem>.clinker.json`.
    #[arg(long, short, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Replace existing outputs (never the input image or particle image).
    #[arg(long)]
    pub force: bool,
    /// Also write one SVG plot per split, `<stem>-sr-<split>.svg`: target vs measured S(r).
    #[arg(long)]
    pub plots: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// Print the image size and the estimated memory and time; do nothing else.
    #[arg(long)]
    pub dry_run: bool,
}

/// Load clinker data from `--clinker NAME` or `--pfc FILE --correlation ROOT`.
pub fn clinker_data(
    name: Option<&str>,
    pfc: Option<&Path>,
    root: Option<&Path>,
) -> anyhow::Result<ClinkerData> {
    ClinkerData::select(name, pfc, root)?
        .context("give --clinker NAME, or --pfc FILE --correlation ROOT")
}

pub fn run(a: DistributeArgs) -> anyhow::Result<()> {
    if a.dry_run {
        return super::estimate::image_dry_run(ImageEstimate::distribute(&a.image));
    }
    let (pfc, root) = (a.pfc.as_deref(), a.correlation.as_deref());
    let data = clinker_data(a.clinker.as_deref(), pfc, root)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| clinker::default_output(&a.image));
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("create {}", dir.display()))?;
    }
    // Before the run: no existing output replaced without --force, never an input.
    let mut inputs = vec![a.image.as_path()];
    inputs.extend(a.pimg.as_deref());
    let json = clinker::summary_path(&out);
    for p in [&out, &json] {
        cempack::io::output_set::check_target(p, &inputs, a.force, "--out")?;
    }
    let bar = Bar::new(a.quiet);
    let pimg = a.pimg.as_deref();
    let report = clinker::distribute_file(&a.image, pimg, &data, a.seed, &out, &bar)?;
    bar.finish();
    let written = clinker::write_outputs(&out, &a.image, pimg, &report, a.plots)?;
    if !a.quiet {
        eprintln!("wrote {}", out.display());
        for p in written {
            eprintln!("wrote {}", p.display());
        }
        eprint!("{}", report.to_text());
    }
    Ok(())
}
