//! Analyses that work on any image, ours or VCCTL's: porosity profiles and the
//! wall-effect thickness, the paper's REV analysis (Eq. 9), coordination numbers.

pub mod coordination;
pub mod profile;
pub mod rev;
