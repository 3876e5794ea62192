//! The `cempack` command: a thin layer over the library. Parses arguments, sets up
//! threads and the progress bar, calls the library, prints errors and sets the exit code.
#![deny(unsafe_code)]

mod cli;

use clap::CommandFactory;

/// The error and its causes, each cause once (an I/O error's text is already in the
/// message that names its file).
fn message(e: &anyhow::Error) -> String {
    let mut m = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !m.contains(&c) {
            m.push_str(": ");
            m.push_str(&c);
        }
    }
    m
}

fn main() {
    // Negative numbers reach every option's range check ("invalid --cofs -1,0.5: ...")
    // instead of being read as flags.
    let command = cli::Cli::command().mut_subcommands(|s| s.allow_negative_numbers(true));
    let matches = match command.try_get_matches() {
        Ok(m) => m,
        // Usage errors echo the token given: cut long ones (help and version go to stdout).
        Err(e) if e.use_stderr() => {
            eprint!(
                "{}",
                cempack::error::shorten_quoted(&e.render().to_string())
            );
            std::process::exit(2);
        }
        Err(e) => e.exit(),
    };
    cli::warn_renamed_flags(std::env::args_os().skip(1));
    if let Err(e) = cli::run(&matches) {
        eprintln!("error: {}", cempack::error::shorten_quoted(&message(&e)));
        std::process::exit(2);
    }
}
