//! Subcommands, one file each.

use clap::{Parser, Subcommand};

mod analyze;
mod generate;
mod pack;
pub mod progress;
pub mod psd_args;

/// cempack: initial microstructures of fresh cement paste for VCCTL/CEMHYD3D,
/// THAMES and lattice-Boltzmann codes.
#[derive(Debug, Parser)]
#[command(name = "cempack", version, about, long_about = None, max_term_width = 100)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Generate a microstructure (.img, .pimg, particle list and summary) from a PSD and a w/c ratio.
    Generate(generate::GenerateArgs),
    /// Print dimensions, phase fractions, porosity and particle statistics of an image.
    Analyze(analyze::AnalyzeArgs),
    /// Pack grains with the paper's discrete engine (RSA cloud, pseudo-contact mechanics, cof).
    Pack(Box<pack::PackArgs>),
}

/// Run the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Generate(a) => generate::run(a),
        Command::Analyze(a) => analyze::run(a),
        Command::Pack(a) => pack::run(*a),
    }
}
