//! Measurements on voxel images: two-point correlation functions by FFT and
//! surface-area fractions per phase.
//!
//! - [`fft`]: a 3D FFT over the periodic box (rustfft, scalar planner);
//! - [`correlation`]: two-point correlation S(r) of any set of phases, radially
//!   averaged, and the solid fraction along an axis;
//! - [`surface`]: voxel faces shared with pore, per phase, and surface-area fractions.

pub mod correlation;
pub mod fft;
pub mod surface;
