//! `cempack generate`: PSD and w/c in, `.img`, `.pimg`, particle list and summary out.

use super::progress::Bar;
use cempack::pipeline::{self, config, Context, GenerateOptions};
use clap::{ArgMatches, Args};
use std::path::{Path, PathBuf};

/// Options of `cempack generate`.
#[derive(Debug, Clone, Args)]
#[command(args_override_self = true, allow_negative_numbers = true)]
pub struct GenerateArgs {
    #[command(flatten)]
    pub options: GenerateOptions,
    /// TOML file setting any of these options (keys are the flags without dashes);
    /// flags on the command line override it.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Print the plan (voxel targets, particle counts, memory) and write nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Print the summary JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Whether the flag of option key `key` (`solid-fraction`) was given on the command
/// line (or by its environment variable).
pub fn given(m: &ArgMatches, key: &str) -> bool {
    use clap::parser::ValueSource;
    let id = key.replace('-', "_");
    matches!(
        m.try_contains_id(&id)
            .ok()
            .and_then(|_| m.value_source(&id)),
        Some(ValueSource::CommandLine | ValueSource::EnvVariable)
    )
}

/// The options with `--config` merged under the flags given, and the config's folder
/// (relative PSD files are resolved against it).
pub fn resolve(
    a: &GenerateArgs,
    m: &ArgMatches,
) -> anyhow::Result<(GenerateOptions, Option<PathBuf>)> {
    let Some(path) = &a.config else {
        return Ok((a.options.clone(), None));
    };
    let (file, text): (GenerateOptions, String) = config::read_file(path)?;
    file.validate()
        .map_err(|e| config::locate(e, &text, path))?;
    let merged = file.overridden_by(&a.options, |k| given(m, k))?;
    Ok((merged, path.parent().map(Path::to_path_buf)))
}

pub fn run(a: GenerateArgs, m: &ArgMatches) -> anyhow::Result<()> {
    let (o, base) = resolve(&a, m)?;
    if a.dry_run {
        print!("{}", pipeline::dry_run(&o, base.as_deref())?);
        return Ok(());
    }
    let bar = Bar::new(a.quiet || a.json).with_notes(!a.quiet);
    let ctx = Context {
        base,
        ..Context::new(&bar)
    };
    let outcome = pipeline::generate(&o, &ctx);
    bar.finish();
    let summary = outcome?.summary;
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else if !a.quiet {
        eprintln!(
            "wrote {} ({}x{}x{}, solid fraction {:.4}, w/c {:.3}, {} particles, seed {}) in {:.2} s",
            o.out.join(&o.name).display(),
            summary.dims[0],
            summary.dims[1],
            summary.dims[2],
            summary.solid_fraction,
            summary.wc_ratio,
            summary.particles,
            summary.seed,
            summary.wall_seconds
        );
    }
    Ok(())
}
