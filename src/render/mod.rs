//! Pictures of microstructures: PNG slices with a phase colour legend, and SVG plots.
//!
//! - [`colours`]: the fixed phase colour table (`formats/colours.md`);
//! - [`slice`]: xy / xz / yz slices as RGB rasters and PNG files (`png` crate);
//! - [`svg`]: line plots written as plain SVG text (no fonts needed to write them):
//!   requested vs achieved PSD, solid fraction along an axis, target vs measured S(r).

pub mod colours;
mod font;
pub mod slice;
pub mod svg;
