//! The particle list `<name>.particles.csv`. Specification: `formats/particles-csv.md`.
//!
//! ```text
//! id,phase,x,y,z,diameter_voxels,voxels
//! 2,1,10.0,4.0,7.0,9,389
//! ```
//!
//! One row per particle, one-voxel fines included; `x y z` is the sphere centre in voxel
//! coordinates (`.5` for even genmic diameters).

use crate::error::{Error, Result};
use crate::particle::Particle;
use std::io::{BufRead, Write};

/// The header line.
pub const HEADER: &str = "id,phase,x,y,z,diameter_voxels,voxels";

/// Write the list.
///
/// ```
/// let p = cempack::Particle { id: 2, phase: 1, centre: [1.0, 2.5, 3.0], diameter: 4, voxels: 56 };
/// let mut out = Vec::new();
/// cempack::io::particles::write(&mut out, &[p]).unwrap();
/// assert_eq!(String::from_utf8(out).unwrap(), "id,phase,x,y,z,diameter_voxels,voxels\n2,1,1.0,2.5,3.0,4,56\n");
/// ```
pub fn write<W: Write>(w: &mut W, particles: &[Particle]) -> Result<()> {
    writeln!(w, "{HEADER}")?;
    for p in particles {
        writeln!(
            w,
            "{},{},{:.1},{:.1},{:.1},{},{}",
            p.id, p.phase, p.centre[0], p.centre[1], p.centre[2], p.diameter, p.voxels
        )?;
    }
    Ok(())
}

/// Read a list written by [`write`].
///
/// ```
/// let text = "id,phase,x,y,z,diameter_voxels,voxels\n2,1,1.0,2.5,3.0,4,56\n";
/// let ps = cempack::io::particles::read(text.as_bytes()).unwrap();
/// assert_eq!(ps[0].diameter, 4);
/// ```
pub fn read<R: BufRead>(r: R) -> Result<Vec<Particle>> {
    let mut out = Vec::new();
    for (i, line) in r.lines().enumerate() {
        let line = line?;
        let n = i + 1;
        if n == 1 {
            if line.trim() != HEADER {
                return Err(Error::parse(1, "header", format!("expected `{HEADER}`")));
            }
            continue;
        }
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 7 {
            return Err(Error::parse(
                n,
                "row",
                format!("expected 7 fields, found {}", f.len()),
            ));
        }
        let num = |k: usize, name: &str| -> Result<f64> {
            f[k].trim()
                .parse::<f64>()
                .map_err(|_| Error::parse(n, name, format!("`{}` is not a number", f[k])))
        };
        out.push(Particle {
            id: num(0, "id")? as u32,
            phase: num(1, "phase")? as u8,
            centre: [num(2, "x")?, num(3, "y")?, num(4, "z")?],
            diameter: num(5, "diameter_voxels")? as u32,
            voxels: num(6, "voxels")? as u32,
        });
    }
    Ok(out)
}
