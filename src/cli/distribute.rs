//! `cempack distribute`: clinker phases for an existing image. The JSON summary is
//! specified in `formats/clinker-summary.md`.

use super::progress::Bar;
use anyhow::Context;
use cempack::clinker::{self, ClinkerData, ClinkerReport};
use cempack::io::{atomic, vcctl};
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
    match (name, pfc, root) {
        (Some(n), _, _) => Ok(ClinkerData::builtin(n)?),
        (None, Some(p), Some(r)) => Ok(ClinkerData::from_files(p, r)?),
        _ => anyhow::bail!("give --clinker NAME, or --pfc FILE --correlation ROOT"),
    }
}

fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!("{stem}{suffix}"))
}

/// The JSON summary of a distribution.
#[derive(serde::Serialize)]
struct Summary<'a> {
    cempack: &'a str,
    input: String,
    output: String,
    pimg: Option<String>,
    surface_tolerance: f64,
    error_range_um: f64,
    clinker: &'a ClinkerReport,
}

/// Write `<stem>.clinker.json` and, with `plots`, one S(r) SVG per split next to `out`.
pub fn write_outputs(
    out: &Path,
    input: &Path,
    pimg: Option<&Path>,
    report: &ClinkerReport,
    plots: bool,
) -> anyhow::Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let json = with_suffix(out, ".clinker.json");
    let summary = Summary {
        cempack: cempack::VERSION,
        input: input.display().to_string(),
        output: out.display().to_string(),
        pimg: pimg.map(|p| p.display().to_string()),
        surface_tolerance: clinker::SURFACE_TOLERANCE,
        error_range_um: clinker::ERROR_RANGE_UM,
        clinker: report,
    };
    atomic::write_file(&json, |w| {
        serde_json::to_writer_pretty(&mut *w, &summary)
            .map_err(|e| cempack::Error::invalid("summary", e.to_string()))?;
        use std::io::Write;
        writeln!(w)?;
        Ok(())
    })?;
    written.push(json);
    if plots {
        for s in report.splits.iter().filter(|s| !s.r_um.is_empty()) {
            let p = with_suffix(out, &format!("-sr-{}.svg", s.name));
            let svg = cempack::render::svg::correlation_plot(
                &s.name,
                &s.r_um,
                &s.target_s,
                &s.measured_s,
            );
            cempack::render::write_svg(&p, &svg)?;
            written.push(p);
        }
    }
    Ok(written)
}

pub fn run(a: DistributeArgs) -> anyhow::Result<()> {
    if a.dry_run {
        // reports/clinker-bench.md: 81 MB and ~1.9 s CPU at 100^3, 634 MB at 200^3.
        return super::estimate::image_dry_run(&a.image, "distribute", 80.0, 2000.0);
    }
    let data = clinker_data(
        a.clinker.as_deref(),
        a.pfc.as_deref(),
        a.correlation.as_deref(),
    )?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| with_suffix(&a.image, "-clinker.img"));
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("create {}", dir.display()))?;
    }
    let (_, mut img) = vcctl::read_img_file(&a.image, None)?;
    let bar = Bar::new(a.quiet);
    let report = match &a.pimg {
        Some(p) => {
            let (_, pimg) = vcctl::read_pimg_file(p, None)?;
            vcctl::check_pair(p, &img.lattice, &pimg.lattice)?;
            clinker::distribute_with_particles(&mut img, &pimg, &data, a.seed, &bar)?
        }
        None => clinker::distribute(&mut img, &data, a.seed, &bar)?,
    };
    bar.finish();
    atomic::write_file(&out, |w| {
        vcctl::write_img(w, &img, vcctl::WriteOptions::default())
    })?;
    let written = write_outputs(&out, &a.image, a.pimg.as_deref(), &report, a.plots)?;
    if !a.quiet {
        eprintln!("wrote {}", out.display());
        for p in written {
            eprintln!("wrote {}", p.display());
        }
        for p in &report.phases {
            eprintln!(
                "{:>7}: volume {:.4} (target {:.4}), surface {:.4} (target {:.4})",
                p.phase, p.volume, p.target_volume, p.surface, p.target_surface
            );
        }
        for s in &report.splits {
            eprintln!(
                "{:>10}: S(r) max error r<=10um {:.4} normalised, {:.4} raw",
                s.name, s.max_error_10um, s.max_raw_error_10um
            );
        }
    }
    Ok(())
}
