//! `cempack batch PLAN.toml`: a parameter study (the library's [`cempack::study::batch`]).

use super::progress::Bar;
use cempack::study::batch::{self, BatchOptions};
use clap::Args;

/// Options of `cempack batch`.
#[derive(Debug, Args)]
pub struct BatchArgs {
    #[command(flatten)]
    pub options: BatchOptions,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: BatchArgs) -> anyhow::Result<()> {
    let bar = Bar::new(a.quiet);
    let out = batch::run(&a.options, &bar);
    bar.finish();
    print!("{}", out?);
    Ok(())
}
