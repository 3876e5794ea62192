//! The `cempack` command: a thin layer over the library. Parses arguments, sets up
//! threads and the progress bar, calls the library, prints errors and sets the exit code.

mod cli;

use clap::Parser;

fn main() {
    let args = cli::Cli::parse();
    if let Err(e) = cli::run(args) {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}
