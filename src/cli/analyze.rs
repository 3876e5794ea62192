//! `cempack analyze`.
use clap::Args;

/// Options of `cempack analyze`.
#[derive(Debug, Args)]
pub struct AnalyzeArgs {}

pub fn run(_a: AnalyzeArgs) -> anyhow::Result<()> {
    anyhow::bail!("analyze: not yet implemented")
}
