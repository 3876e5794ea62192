//! The `cempack` command: a thin layer over the library. Parses arguments, sets up
//! threads and the progress bar, calls the library, prints errors and sets the exit code.
#![deny(unsafe_code)]

mod cli;

use clap::CommandFactory;

fn main() {
    let matches = cli::Cli::command().get_matches();
    cli::warn_renamed_flags(std::env::args_os().skip(1));
    if let Err(e) = cli::run(&matches) {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}
