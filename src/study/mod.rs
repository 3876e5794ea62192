//! Studies: sets of independent, seeded runs whose results make one report.
//!
//! - [`batch`]: a plan of generation or packing jobs (resumable, sliceable for job
//!   arrays) and its manifest (`cempack batch`, `formats/batch-plan.md`);
//! - [`reproduce`]: reduced (or full-size) versions of the paper's studies, one
//!   Markdown table beside the paper's values and the same rows as JSON
//!   (`cempack reproduce-paper`, `formats/reproduce-paper.md`).

pub mod batch;
pub mod reproduce;
