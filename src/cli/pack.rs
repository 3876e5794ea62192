//! `cempack pack`: the paper's packing engine from an RSA cloud to a settled bed.

use crate::cli::progress::Bar;
use cempack::pipeline::{self, PackOptions};
use clap::Args;

/// Options of `cempack pack`.
#[derive(Debug, Clone, Args)]
#[command(allow_negative_numbers = true)]
pub struct PackArgs {
    #[command(flatten)]
    pub options: PackOptions,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// Print the bed (grains per class, box) and estimated memory and time; run nothing.
    #[arg(long)]
    pub dry_run: bool,
}

pub fn run(a: PackArgs) -> anyhow::Result<()> {
    let o = &a.options;
    if a.dry_run {
        print!("{}", o.dry_run()?);
        return Ok(());
    }
    let bar = Bar::new(a.quiet);
    let record = pipeline::pack(o, &bar);
    bar.finish();
    let r = record?;
    if !a.quiet {
        let m = &r.measures;
        eprintln!(
            "pack: {} grains, {} iterations ({:?}), bulk phi {:.4} (deep {:.4}), Z {:.2}, {:.1} s",
            r.particles,
            r.iterations,
            r.stop_reason,
            m.packing_fraction_bulk,
            m.packing_fraction_deep,
            m.coordination_mean,
            r.wall_seconds
        );
    }
    Ok(())
}
