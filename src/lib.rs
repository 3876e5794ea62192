//! # cempack
//!
//! Initial 3D microstructures of fresh cement paste on a voxel lattice, ready for
//! NIST's VCCTL/CEMHYD3D hydration codes, THAMES and lattice-Boltzmann solvers.
//!
//! - [`lattice`]: the box, its resolution and boundaries;
//! - [`grain`]: digitised spheres and their precomputed tables;
//! - [`psd`]: size distributions and voxel size classes;
//! - [`mix`]: solid phases, densities and w/c conversion;
//! - [`place`]: random sequential addition (RSA);
//! - [`pack`]: the paper's discrete packing engine (RSA cloud, pseudo-contact mechanics);
//! - [`generate`]: the whole job, PSD in, images out;
//! - [`clinker`]: clinker phases from measured correlation functions;
//! - [`analysis`]: two-point correlation (FFT) and surface-area fractions;
//! - [`render`]: PNG slices and SVG plots;
//! - [`io`]: one module per file format (specs in `formats/`).
//!
//! The library never prints and never exits; progress goes through callbacks.
#![warn(missing_docs)]
#![deny(unsafe_code)]

pub mod analysis;
pub mod calibrate;
pub mod clinker;
pub mod error;
pub mod export;
pub mod generate;
pub mod grain;
pub mod image;
pub mod io;
pub mod lattice;
pub mod mix;
pub mod pack;
pub mod packed;
pub mod particle;
pub mod phase;
pub mod place;
pub mod progress;
pub mod psd;
pub mod render;
pub mod rng;
pub mod summary;

pub use error::{Error, Result};
pub use grain::{Digitisation, Grain, GrainLibrary};
pub use image::{ParticleImage, PhaseImage};
pub use lattice::Lattice;
pub use particle::Particle;
pub use psd::{Psd, PsdModel};

/// The cempack version recorded in every summary.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
