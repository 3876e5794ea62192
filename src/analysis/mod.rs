//! Analyses that work on any image, ours or VCCTL's.
//!
//! - [`profile`]: porosity profiles and the wall-effect (ITZ) thickness;
//! - [`rev`]: the paper's REV analysis (Eq. 9);
//! - [`coordination`]: coordination numbers by the paper's Moore rule and face contacts;
//! - [`fft`]: a 3D FFT over the periodic box (rustfft, scalar planner);
//! - [`correlation`]: two-point correlation S(r) of any set of phases, radially
//!   averaged, and the solid fraction along an axis;
//! - [`grains`]: shape statistics of the grains (volume, surface, length, width,
//!   thickness), as the real-shape geometry tables give them;
//! - [`surface`]: voxel faces shared with pore, per phase, and surface-area fractions;
//! - [`periodicity`]: is the box seam-free? Grains crossing the wrap planes (wrap ratio)
//!   and the solid fraction across them (seam statistic), per axis;
//! - [`report`]: what an image holds, with the optional analyses (`cempack analyze`);
//! - [`estimate`]: memory and time of a command on an image, from its header.

pub mod coordination;
pub mod correlation;
pub mod estimate;
pub mod fft;
pub mod grains;
pub mod periodicity;
pub mod profile;
pub mod report;
pub mod rev;
pub mod surface;
