//! `cempack generate`.
use clap::Args;

/// Options of `cempack generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {}

pub fn run(_a: GenerateArgs) -> anyhow::Result<()> {
    anyhow::bail!("generate: not yet implemented")
}
