//! The library pipeline: one typed job description in, the written files and the
//! summary out. The `cempack` binary parses its flags into [`GenerateOptions`] (or reads
//! them from a TOML/JSON file with [`config`]) and calls [`generate`]; batch studies and
//! other programs call the same function.
//!
//! ```no_run
//! use cempack::pipeline::{generate, Context, GenerateOptions};
//! let o = GenerateOptions { wc: Some(0.35), size: "50".into(), out: "paste".into(), ..Default::default() };
//! let outcome = generate(&o, &Context::new(&cempack::progress::Silent)).unwrap();
//! println!("solid fraction {:.4}", outcome.summary.solid_fraction);
//! ```

mod bed;
mod calibration;
pub mod config;
mod options;
mod run;

pub use bed::{pack, BedGrains, BedRecord, PackOptions, PlannedBed};
pub use calibration::{calibrate, parse_cofs};
pub use options::{
    parse_memory, parse_size, GenerateOptions, PsdOptions, DEFAULT_PSD, RENAMED_KEYS,
};
pub use run::{
    available_memory, builtin_cement, cache_dir, dry_run, estimate, generate, generate_keeping,
    job_of, pack_method, Context, Outcome,
};
