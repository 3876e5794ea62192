//! Legacy VTK `STRUCTURED_POINTS`, binary (big-endian), for older VTK readers and LBM
//! codes that parse the legacy format. Specification: `formats/legacy-vtk.md`.
//!
//! ```text
//! # vtk DataFile Version 3.0
//! cempack phase image, 4x3x2 voxels of 1 um
//! BINARY
//! DATASET STRUCTURED_POINTS
//! DIMENSIONS 5 4 3
//! ORIGIN 0 0 0
//! SPACING 1 1 1
//! CELL_DATA 24
//! SCALARS phase unsigned_char 1
//! LOOKUP_TABLE default
//! ```
//!
//! then `nx*ny*nz` bytes in VTK order (x fastest, then y, then z) and a newline; with a
//! particle image, `SCALARS particle unsigned_int 1`, `LOOKUP_TABLE default` and the ids
//! as big-endian `u32`, then a newline. The voxels are cells, as in [`super::vti`].

use crate::error::Result;
use crate::export::{for_each_xfast_slab, write_xfast_bytes, VoxelValues};
use crate::image::{ParticleImage, PhaseImage};
use byteorder::{BigEndian, ByteOrder};
use std::io::Write;

/// The text header up to and including the first `LOOKUP_TABLE default` line.
///
/// ```
/// let img = cempack::PhaseImage::pore(cempack::Lattice::periodic([4, 3, 2], 0.5));
/// let h = cempack::io::legacy_vtk::header(&img, &cempack::export::VoxelValues::Phase);
/// assert!(h.contains("DIMENSIONS 5 4 3\nORIGIN 0 0 0\nSPACING 0.5 0.5 0.5\nCELL_DATA 24\n"));
/// ```
pub fn header(img: &PhaseImage, values: &VoxelValues) -> String {
    let [nx, ny, nz] = img.lattice.dims;
    let r = img.lattice.resolution_um;
    let what = match values {
        VoxelValues::Phase => "phase image",
        VoxelValues::Solid(_) => "solid/pore mask (1 = solid)",
    };
    format!(
        "# vtk DataFile Version 3.0\ncempack {what}, {nx}x{ny}x{nz} voxels of {r} um\nBINARY\n\
         DATASET STRUCTURED_POINTS\nDIMENSIONS {} {} {}\nORIGIN 0 0 0\nSPACING {r} {r} {r}\n\
         CELL_DATA {}\nSCALARS {} unsigned_char 1\nLOOKUP_TABLE default\n",
        nx + 1,
        ny + 1,
        nz + 1,
        img.lattice.len(),
        values.name()
    )
}

/// The text between the phase bytes and the particle ids.
pub const PARTICLE_HEADER: &str = "SCALARS particle unsigned_int 1\nLOOKUP_TABLE default\n";

/// Write a legacy `.vtk` file.
///
/// ```
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([2, 1, 1], 1.0));
/// img.voxels[1] = 7;
/// let mut out = Vec::new();
/// cempack::io::legacy_vtk::write(&mut out, &img, &cempack::export::VoxelValues::Phase, None).unwrap();
/// assert!(out.ends_with(b"LOOKUP_TABLE default\n\x00\x07\n"));
/// ```
pub fn write<W: Write>(
    w: &mut W,
    img: &PhaseImage,
    values: &VoxelValues,
    particle_ids: Option<&ParticleImage>,
) -> Result<()> {
    w.write_all(header(img, values).as_bytes())?;
    write_xfast_bytes(w, img, values)?;
    w.write_all(b"\n")?;
    if let Some(p) = particle_ids {
        w.write_all(PARTICLE_HEADER.as_bytes())?;
        let mut bytes = Vec::new();
        for_each_xfast_slab(
            &p.lattice,
            &p.ids,
            |v| v,
            |_, s| {
                bytes.resize(4 * s.len(), 0);
                BigEndian::write_u32_into(s, &mut bytes);
                w.write_all(&bytes)?;
                Ok(())
            },
        )?;
        w.write_all(b"\n")?;
    }
    Ok(())
}
