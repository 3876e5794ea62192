//! `cempack calibrate`: the packing engine over a grid of friction coefficients and
//! seeds, written as a calibration table (formats/calibration.md).

use super::pack::PackArgs;
use super::progress::Bar;
use clap::Args;
use std::path::PathBuf;

/// Options of `cempack calibrate`: every option of `cempack pack` (its `--out` is the
/// folder that keeps one run per point; `--cof` and `--seed` are replaced by the grid).
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Friction coefficients to run, comma separated.
    #[arg(
        long,
        value_name = "C,C,...",
        default_value = "0,0.3,0.7,1,2",
        allow_hyphen_values = true
    )]
    pub cofs: String,
    /// Seeds per coefficient (--seed, --seed + 1, ...).
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// The table to write [default: OUT/calibration.json].
    #[arg(long, value_name = "FILE")]
    pub table: Option<PathBuf>,
    #[command(flatten)]
    pub pack: PackArgs,
}

pub fn run(a: CalibrateArgs) -> anyhow::Result<()> {
    let cofs = cempack::pipeline::parse_cofs(&a.cofs)?;
    let bed = &a.pack.options;
    let table_path = a
        .table
        .clone()
        .unwrap_or_else(|| bed.out.join("calibration.json"));
    cempack::export::check_writable(&table_path, true).or_else(|_| {
        std::fs::create_dir_all(&bed.out)?;
        cempack::export::check_writable(&table_path, true)
    })?;
    let bar = Bar::new(true).with_notes(!a.pack.quiet);
    let table = cempack::pipeline::calibrate(bed, &cofs, a.seeds, &bar)?;
    cempack::io::atomic::write_file(&table_path, |w| {
        serde_json::to_writer_pretty(&mut *w, &table)
            .map_err(|e| cempack::Error::invalid("calibration", e.to_string()))?;
        Ok(())
    })?;
    if !a.pack.quiet {
        for p in &table.points {
            eprintln!(
                "cof {:>5}: phi {:.4} +- {:.4}, Z {:.2}",
                p.cof, p.packing_fraction_mean, p.packing_fraction_std, p.coordination_mean
            );
        }
        eprintln!("wrote {}", table_path.display());
    }
    Ok(())
}
