//! NumPy `.npy` (format version 1.0) for `numpy.load`. Specification: `formats/npy.md`.
//!
//! Magic `\x93NUMPY`, version bytes `1 0`, a little-endian `u16` header length, then the
//! header dictionary, padded with spaces and ended by `\n` so that the data starts at a
//! multiple of 64 bytes:
//!
//! ```text
//! {'descr': '|u1', 'fortran_order': False, 'shape': (4, 3, 2), }
//! ```
//!
//! The data are the `u8` voxels in C order of shape `(nx, ny, nz)`: the last index (z)
//! varies fastest, which is exactly cempack's in-memory order, so `a[x, y, z]` is voxel
//! `(x, y, z)` and the data are a straight (mapped) copy of the image.

use crate::error::{Error, Result};
use crate::export::{for_each_chunk, VoxelValues};
use crate::image::PhaseImage;
use std::io::Write;

/// The full header (magic, version, length, padded dictionary) for a `u8` array of
/// `shape`.
///
/// ```
/// let h = cempack::io::npy::header([4, 3, 2]).unwrap();
/// assert_eq!(h.len() % 64, 0);
/// assert!(h.starts_with(b"\x93NUMPY\x01\x00"));
/// assert!(String::from_utf8_lossy(&h).contains("'shape': (4, 3, 2), }"));
/// ```
pub fn header(shape: [usize; 3]) -> Result<Vec<u8>> {
    let dict = format!(
        "{{'descr': '|u1', 'fortran_order': False, 'shape': ({}, {}, {}), }}",
        shape[0], shape[1], shape[2]
    );
    // 10 bytes of preamble + dict + padding + '\n' = multiple of 64
    let total = (10 + dict.len() + 1).div_ceil(64) * 64;
    let hlen = total - 10;
    if hlen > u16::MAX as usize {
        return Err(Error::invalid(
            "npy header",
            "header longer than 65535 bytes",
        ));
    }
    let mut h = Vec::with_capacity(total);
    h.extend_from_slice(b"\x93NUMPY\x01\x00");
    h.extend_from_slice(&(hlen as u16).to_le_bytes());
    h.extend_from_slice(dict.as_bytes());
    h.resize(total - 1, b' ');
    h.push(b'\n');
    Ok(h)
}

/// Write a `.npy` file of the phase ids (or the mask).
///
/// ```
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([1, 1, 2], 1.0));
/// img.voxels[1] = 7;
/// let mut out = Vec::new();
/// cempack::io::npy::write(&mut out, &img, &cempack::export::VoxelValues::Phase).unwrap();
/// assert_eq!(out.len(), 128 + 2);
/// assert_eq!(&out[128..], &[0, 7]);
/// ```
pub fn write<W: Write>(w: &mut W, img: &PhaseImage, values: &VoxelValues) -> Result<()> {
    w.write_all(&header(img.lattice.dims)?)?;
    let lut = values.lut();
    for_each_chunk(
        &img.voxels,
        |v| lut[v as usize],
        |c| {
            w.write_all(c)?;
            Ok(())
        },
    )
}
