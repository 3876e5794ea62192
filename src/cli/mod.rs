//! Subcommands, one file each.

use clap::{Parser, Subcommand};

mod analyze;
mod batch;
mod calibrate;
mod convert;
mod distribute;
mod estimate;
mod generate;
mod heap;
mod pack;
pub mod progress;
pub mod psd_args;
mod render;
mod reproduce;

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
    Generate(Box<generate::GenerateArgs>),
    /// Run the packing engine over a grid of friction coefficients and seeds and write a calibration table.
    Calibrate(Box<calibrate::CalibrateArgs>),
    /// Run a parameter study from a plan (resumable; sliceable for SLURM arrays / GNU parallel).
    Batch(batch::BatchArgs),
    /// Print dimensions, phase fractions, porosity and particle statistics of an image.
    Analyze(analyze::AnalyzeArgs),
    /// Export an image for ParaView, Fiji, ITK, NumPy or LBM codes (.vti .vtk .raw/.mhd .npy .tif), or a particle list as .vtp.
    Convert(Box<convert::ConvertArgs>),
    /// Pack grains with the paper's discrete engine (RSA cloud, pseudo-contact mechanics, cof).
    Pack(Box<pack::PackArgs>),
    /// Distribute clinker phases (C3S, C2S, C3A, C4AF, alkali sulfates) over the cement
    /// of an image from measured phase fractions and correlation functions.
    Distribute(distribute::DistributeArgs),
    /// Draw PNG slices (xy, xz, yz) with a phase legend and SVG plots of an image.
    Render(render::RenderArgs),
    /// Rerun reduced (or with --full, the paper's) versions of the paper's studies and
    /// print a Markdown table of the results beside the paper's values.
    ReproducePaper(reproduce::ReproduceArgs),
}

/// Warn on stderr for each former flag name on the command line
/// ([`cempack::pipeline::RENAMED_KEYS`]); the former names still work.
pub fn warn_renamed_flags(args: impl IntoIterator<Item = std::ffi::OsString>) {
    for a in args {
        let a = a.to_string_lossy();
        for (old, new) in cempack::pipeline::RENAMED_KEYS {
            let old = format!("--{old}");
            if a == old || a.starts_with(&format!("{old}=")) {
                eprintln!("warning: {old} is now --{new} (the former name still works)");
            }
        }
    }
}

/// Run the command of the parsed arguments.
pub fn run(matches: &clap::ArgMatches) -> anyhow::Result<()> {
    use clap::FromArgMatches;
    let cli = match Cli::from_arg_matches(matches) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    let sub = matches.subcommand().map(|(_, m)| m).unwrap_or(matches);
    // The heap in huge pages for the commands that run the engine (see `heap`); a
    // config file may still pick RSA, which then only costs a little memory.
    let engine = match &cli.command {
        Command::Generate(a) => a.options.method != cempack::generate::Method::Rsa && !a.dry_run,
        Command::Pack(_) | Command::Calibrate(_) | Command::Batch(_) => true,
        Command::ReproducePaper(_) => true,
        _ => false,
    };
    if engine {
        heap::huge_pages_for_the_engine();
    }
    match cli.command {
        Command::Generate(a) => generate::run(*a, sub),
        Command::Analyze(a) => analyze::run(a),
        Command::Batch(a) => batch::run(a),
        Command::Calibrate(a) => calibrate::run(*a),
        Command::Convert(a) => convert::run(*a),
        Command::Pack(a) => pack::run(*a),
        Command::Distribute(a) => distribute::run(a),
        Command::Render(a) => render::run(a),
        Command::ReproducePaper(a) => reproduce::run(a),
    }
}
