//! # cempack
//!
//! Initial 3D microstructures of fresh cement paste on a voxel lattice, ready for
//! NIST's VCCTL/CEMHYD3D hydration codes, THAMES and lattice-Boltzmann solvers.
//!
//! Modules:
//!
//! - [`lattice`]: the box, its resolution and boundaries;
//! - [`grain`]: digitised spheres and their precomputed tables;
//! - [`psd`]: size distributions and voxel size classes;
//! - [`mix`]: solid phases, densities and w/c conversion;
//! - [`cement`]: the built-in cements as a whole (specific gravity, the calcium
//!   sulfates VCCTL adds to each);
//! - [`phase`]: phase ids (VCCTL 7.0 and CEMHYD3D 3.0 numbering), names and densities;
//! - [`particle`]: a placed particle, as recorded in the particle list;
//! - [`image`]: in-memory phase and particle-id images;
//! - [`rng`]: the one portable seeded generator (xoshiro256++ seeded by SplitMix64);
//! - [`rsa`]: random sequential addition (RSA), as VCCTL genmic places grains;
//! - [`shape`]: real cement grain shapes (spherical-harmonic expansions), their voxel
//!   bodies and a cache of bodies;
//! - [`engine`]: the paper's discrete packing engine (RSA cloud, pseudo-contact mechanics);
//! - [`calibrate`]: calibration tables, packing fraction against the friction
//!   coefficient, and the lookup of `cof` from a target;
//! - [`pack_method`]: microstructures cut from a packed bed (`generate --method pack|auto`);
//! - [`generate`]: the whole job, PSD in, images out;
//! - [`pipeline`]: the typed job options and the one call that runs a job;
//! - [`study`]: batch studies over plans of jobs;
//! - [`summary`]: the run summary `<name>.json`;
//! - [`clinker`]: clinker phases from measured correlation functions;
//! - [`analysis`]: analyses of any image: porosity profiles, REV, coordination,
//!   two-point correlation (FFT) and surface-area fractions;
//! - [`render`]: PNG slices and SVG plots;
//! - [`export`]: exports for viewers and lattice-Boltzmann codes (format choice, the
//!   solid/pore mask, slab streaming);
//! - [`io`]: one module per file format (specs in `formats/`);
//! - [`progress`]: progress reporting from the library to whoever drives it;
//! - [`error`]: the one error type of the library.
//!
//! The library never prints and never exits; progress goes through callbacks.
#![warn(missing_docs)]
#![deny(unsafe_code)]

pub mod analysis;
pub mod calibrate;
pub mod cement;
pub mod clinker;
pub mod engine;
pub mod error;
pub mod export;
pub mod generate;
pub mod grain;
pub mod image;
pub mod io;
pub mod lattice;
pub mod mix;
pub mod pack_method;
pub mod particle;
pub mod phase;
pub mod pipeline;
pub mod progress;
pub mod psd;
pub mod render;
pub mod rng;
pub mod rsa;
pub mod shape;
pub mod study;
pub mod summary;

pub use error::{Error, Result};
pub use grain::{Digitisation, Grain, GrainLibrary};
pub use image::{ParticleImage, PhaseImage};
pub use lattice::Lattice;
pub use particle::Particle;
pub use psd::{Psd, PsdModel};

/// The cempack version recorded in every summary.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The engine's former name (`cempack::pack`): renamed [`engine`].
#[deprecated(since = "0.2.0", note = "renamed `cempack::engine`")]
#[doc(hidden)]
pub mod pack {
    pub use crate::engine::*;
}

/// The pack method's former name (`cempack::packed`): renamed [`pack_method`].
#[deprecated(since = "0.2.0", note = "renamed `cempack::pack_method`")]
#[doc(hidden)]
pub mod packed {
    pub use crate::pack_method::*;
}

/// RSA's former name (`cempack::place`): renamed [`rsa`].
#[deprecated(since = "0.2.0", note = "renamed `cempack::rsa`")]
#[doc(hidden)]
pub mod place {
    pub use crate::rsa::*;
}
