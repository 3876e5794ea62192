//! `cempack reproduce-paper`: the paper's studies ([`cempack::study::reproduce`]), one
//! Markdown table beside the paper's values (and the same rows as JSON).

use anyhow::Context;
use cempack::study::reproduce::{Event, Options, Plan, Scale, Study};
use clap::Args;
use std::path::PathBuf;

/// Options of `cempack reproduce-paper`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Size of the studies.
    #[arg(long, value_enum, default_value = "reduced")]
    pub scale: Scale,
    /// The paper's sizes (the same as --scale full).
    #[arg(long)]
    pub full: bool,
    /// Output folder: reproduce-paper.md and reproduce-paper.json.
    #[arg(long, value_name = "DIR", default_value = "reproduce-paper")]
    pub out: PathBuf,
    /// Master seed (run k of a study uses seed + k).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The window whose phi the engine's stop rule watches in every run: the deep one
    /// (from 4 d above the floor) waits for the upper layers, which compact last; `bulk`
    /// is `cempack pack`'s default.
    #[arg(long, value_enum, default_value = "deep", value_name = "WINDOW")]
    pub stop_on: cempack::engine::StopMeasure,
    /// Iteration cap of every run [default: the scale's: 1500, 8000, 20000].
    #[arg(long, value_name = "N")]
    pub max_iterations: Option<u64>,
    /// Iterations per window of the stop rule [default: the scale's: 500, 500, 1000].
    #[arg(long, value_name = "N")]
    pub window: Option<u64>,
    /// Run only these studies (comma-separated) [default: all].
    #[arg(long, value_enum, value_delimiter = ',', value_name = "STUDY")]
    pub studies: Vec<Study>,
    /// Run only the runs whose case contains this text (the cases are the table's second
    /// column, e.g. `--case "n 1.5, cof 0.7"`); repeat it for several [default: every
    /// run of the studies].
    #[arg(long = "case", value_name = "TEXT")]
    pub cases: Vec<String>,
    /// Worker threads for the independent runs [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Reuse the runs an earlier invocation finished with the same settings and engine
    /// (DIR/runs/<key>.json, written as each run finishes), and go on with the runs it
    /// left unfinished from their checkpoints (DIR/runs/<key>.ckpt.json): an
    /// interrupted reproduction goes on where it stopped, with the same results.
    #[arg(long)]
    pub resume: bool,
    /// Wall seconds between two checkpoints of a run in progress.
    #[arg(long, value_name = "SECONDS", default_value_t = 300.0)]
    pub checkpoint_every: f64,
    /// No progress lines on stderr.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: ReproduceArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.window != Some(0), "--window must be at least 1");
    anyhow::ensure!(
        a.threads != Some(0),
        "invalid --threads 0: must be at least 1"
    );
    let scale = if a.full { Scale::Full } else { a.scale };
    let plan = Plan::new(Options {
        scale,
        seed: a.seed,
        stop_on: a.stop_on,
        max_iterations: a.max_iterations,
        window: a.window,
        studies: a.studies,
        cases: a.cases,
        threads: a.threads,
        resume: a.resume,
        checkpoint_every: a.checkpoint_every,
    })?;
    if let Some(c) = plan.unmatched_case() {
        anyhow::bail!(
            "--case: no run of these studies has \"{c}\" in its case; the cases are:\n{}",
            plan.case_list()
        );
    }
    std::fs::create_dir_all(a.out.join("runs"))
        .with_context(|| format!("cannot create the output folder {}", a.out.display()))?;
    let quiet = a.quiet;
    let report = plan.run(&a.out, &|e: Event| {
        if !quiet {
            eprintln!("reproduce-paper: {e}");
        }
    })?;
    report.write(&a.out)?;
    print!("{}", report.markdown);
    Ok(())
}
