//! `--dry-run` of the commands that work on an existing image: print the library's
//! [`cempack::analysis::estimate::ImageEstimate`] of the command.

use cempack::analysis::estimate::ImageEstimate;

/// Print `estimate` (the image's size and the command's memory and time).
pub fn image_dry_run(estimate: cempack::Result<ImageEstimate>) -> anyhow::Result<()> {
    println!("{}", estimate?);
    Ok(())
}
