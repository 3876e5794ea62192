//! Multi-page TIFF stack, one 8-bit grey page per z slice, for Fiji/ImageJ. Written
//! directly from the TIFF 6.0 specification (baseline, uncompressed). Specification:
//! `formats/tiff.md`.
//!
//! Little-endian (`II`, 42). Page `z` is an `nx` (width) by `ny` (height) image: row `y`,
//! column `x` holds voxel `(x, y, z)`. All pixel data come first and contiguously
//! (page after page, from byte 8), then the image file directories (IFDs), one per
//! page, each with its out-of-line values; this is also the layout ImageJ expects when
//! its `ImageDescription` (`ImageJ=...`, `images=nz`, `unit=micron`, `spacing=r`) is
//! present. `XResolution`/`YResolution` = 1/r pixels per micrometre with
//! `ResolutionUnit` 1 (no absolute unit), as ImageJ writes micrometre images.
//! Classic TIFF offsets are 32-bit: images over 4 GiB are refused (use `.vti` or `.raw`).

use crate::error::{Error, Result};
use crate::export::{write_xfast_bytes, VoxelValues};
use crate::image::PhaseImage;
use std::io::Write;

/// TIFF field types used here.
const SHORT: u16 = 3;
const LONG: u16 = 4;
const RATIONAL: u16 = 5;
const ASCII: u16 = 2;

/// The ImageJ description stored in the first page (NUL-terminated in the file).
///
/// ```
/// let d = cempack::io::tiff::imagej_description(3, 0.5);
/// assert_eq!(d, "ImageJ=1.11a\nimages=3\nslices=3\nunit=micron\nspacing=0.5\nloop=false\n");
/// ```
pub fn imagej_description(nz: usize, resolution_um: f64) -> String {
    format!("ImageJ=1.11a\nimages={nz}\nslices={nz}\nunit=micron\nspacing={resolution_um}\nloop=false\n")
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// `1/r` as a TIFF RATIONAL (numerator, denominator), to 1e-6.
fn pixels_per_um(r: f64) -> (u32, u32) {
    let den = 1_000_000u64;
    let num = ((den as f64) / r).round().clamp(1.0, u32::MAX as f64) as u64;
    let g = gcd(num, den);
    ((num / g) as u32, (den / g) as u32)
}

/// Write the TIFF stack.
///
/// ```
/// let img = cempack::PhaseImage::pore(cempack::Lattice::periodic([3, 2, 4], 1.0));
/// let mut out = Vec::new();
/// cempack::io::tiff::write(&mut out, &img, &cempack::export::VoxelValues::Phase).unwrap();
/// assert_eq!(&out[..4], b"II*\0");
/// ```
pub fn write<W: Write>(w: &mut W, img: &PhaseImage, values: &VoxelValues) -> Result<()> {
    let [nx, ny, nz] = img.lattice.dims;
    if img.lattice.is_empty() {
        return Err(Error::invalid(
            "tiff",
            "a TIFF stack needs at least one voxel",
        ));
    }
    let plane = (nx * ny) as u64;
    let desc = imagej_description(nz, img.lattice.resolution_um);
    let desc_len = desc.len() as u64 + 1; // with the NUL
    let even = |v: u64| v + (v & 1);
    let data_end = 8 + plane * nz as u64;
    let entries = |z: usize| if z == 0 { 13u64 } else { 12 };
    let ifd_len = |z: usize| 2 + 12 * entries(z) + 4;
    let extra_len = |z: usize| 16 + if z == 0 { even(desc_len) } else { 0 };
    let total = even(data_end) + (0..nz).map(|z| ifd_len(z) + extra_len(z)).sum::<u64>();
    if total > u32::MAX as u64 {
        return Err(Error::invalid(
            "tiff",
            format!("the stack would be {total} bytes; classic TIFF stops at 4 GiB: export .vti, .raw or .npy instead"),
        ));
    }
    let first_ifd = even(data_end);
    // Header.
    w.write_all(b"II")?;
    w.write_all(&42u16.to_le_bytes())?;
    w.write_all(&(first_ifd as u32).to_le_bytes())?;
    // Pixel data, z slice after z slice.
    write_xfast_bytes(w, img, values)?;
    if data_end & 1 == 1 {
        w.write_all(&[0])?;
    }
    // IFDs.
    let (rn, rd) = pixels_per_um(img.lattice.resolution_um);
    let mut at = first_ifd;
    for z in 0..nz {
        let extra = at + ifd_len(z);
        let next = if z + 1 < nz { extra + extra_len(z) } else { 0 };
        let mut ifd = Vec::with_capacity(ifd_len(z) as usize);
        let mut entry = |tag: u16, typ: u16, count: u32, value: u32| {
            ifd.extend(tag.to_le_bytes());
            ifd.extend(typ.to_le_bytes());
            ifd.extend(count.to_le_bytes());
            if typ == SHORT && count == 1 {
                ifd.extend((value as u16).to_le_bytes());
                ifd.extend([0, 0]);
            } else {
                ifd.extend(value.to_le_bytes());
            }
        };
        let desc_at = extra + 16;
        let ifd_entries = entries(z) as u16;
        entry(256, LONG, 1, nx as u32);
        entry(257, LONG, 1, ny as u32);
        entry(258, SHORT, 1, 8);
        entry(259, SHORT, 1, 1);
        entry(262, SHORT, 1, 1);
        if z == 0 {
            entry(270, ASCII, desc_len as u32, desc_at as u32);
        }
        entry(273, LONG, 1, (8 + plane * z as u64) as u32);
        entry(277, SHORT, 1, 1);
        entry(278, LONG, 1, ny as u32);
        entry(279, LONG, 1, plane as u32);
        entry(282, RATIONAL, 1, extra as u32);
        entry(283, RATIONAL, 1, (extra + 8) as u32);
        entry(296, SHORT, 1, 1);
        w.write_all(&ifd_entries.to_le_bytes())?;
        w.write_all(&ifd)?;
        w.write_all(&(next as u32).to_le_bytes())?;
        for _ in 0..2 {
            w.write_all(&rn.to_le_bytes())?;
            w.write_all(&rd.to_le_bytes())?;
        }
        if z == 0 {
            w.write_all(desc.as_bytes())?;
            w.write_all(&[0])?;
            if desc_len & 1 == 1 {
                w.write_all(&[0])?;
            }
        }
        at = next;
    }
    Ok(())
}
