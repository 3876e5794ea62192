//! Progress reporting from the library to whoever drives it.
//!
//! Long-running steps take a `&dyn Progress`; the binary turns the calls into a
//! progress bar on stderr, tests pass [`Silent`]. The library itself never prints.

/// Receives progress from long-running steps.
pub trait Progress: Sync {
    /// A step `stage` has done `done` of `total` units; `message` is a short status.
    fn update(&self, stage: &str, done: u64, total: u64, message: &str);

    /// A one-off note for the user (e.g. that a calibration starts now); ignored unless
    /// the receiver shows it.
    fn note(&self, _message: &str) {}
}

/// Ignores all progress.
///
/// ```
/// use cempack::progress::{Progress, Silent};
/// Silent.update("rsa", 1, 2, "");
/// ```
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Progress for Silent {
    fn update(&self, _stage: &str, _done: u64, _total: u64, _message: &str) {}
}
