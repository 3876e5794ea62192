//! The progress bar on stderr (hidden when stderr is not a terminal).

use indicatif::{ProgressBar, ProgressStyle};
use std::sync::Mutex;

/// A [`cempack::progress::Progress`] that draws an indicatif bar on stderr.
pub struct Bar {
    bar: Mutex<Option<(String, ProgressBar)>>,
    quiet: bool,
    notes: bool,
}

impl Bar {
    /// A bar, or nothing when `quiet`.
    pub fn new(quiet: bool) -> Self {
        Bar {
            bar: Mutex::new(None),
            quiet,
            notes: !quiet,
        }
    }

    /// Show (or hide) the library's notes on stderr, whatever the bar does.
    pub fn with_notes(mut self, notes: bool) -> Self {
        self.notes = notes;
        self
    }

    /// Remove the bar.
    pub fn finish(&self) {
        if let Some((_, b)) = self.bar.lock().unwrap().take() {
            b.finish_and_clear();
        }
    }
}

impl cempack::progress::Progress for Bar {
    fn note(&self, message: &str) {
        if self.notes {
            let g = self.bar.lock().unwrap();
            match g.as_ref() {
                Some((_, b)) => b.suspend(|| eprintln!("{message}")),
                None => eprintln!("{message}"),
            }
        }
    }

    fn update(&self, stage: &str, done: u64, total: u64, message: &str) {
        if self.quiet {
            return;
        }
        let mut g = self.bar.lock().unwrap();
        if g.as_ref().map(|(s, _)| s != stage).unwrap_or(true) {
            if let Some((_, b)) = g.take() {
                b.finish_and_clear();
            }
            let b = ProgressBar::new(total);
            b.set_style(
                ProgressStyle::with_template(
                    "{prefix:>10} [{bar:30}] {pos}/{len} {msg} ({elapsed})",
                )
                .unwrap()
                .progress_chars("=> "),
            );
            b.set_prefix(stage.to_string());
            *g = Some((stage.to_string(), b));
        }
        let (_, b) = g.as_ref().unwrap();
        b.set_length(total);
        b.set_position(done);
        b.set_message(message.to_string());
    }
}
