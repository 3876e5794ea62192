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
    let mut line: Vec<u8> = Vec::with_capacity(1 << 16);
    let mut num = itoa::Buffer::new();
    for p in particles {
        line.extend_from_slice(num.format(p.id).as_bytes());
        line.push(b',');
        line.extend_from_slice(num.format(p.phase).as_bytes());
        for c in p.centre {
            // Centres are whole or half voxels: print them exactly without float formatting.
            let twice = c * 2.0;
            if twice == twice.round() && twice.abs() < 1e15 {
                let t = twice as i64;
                line.push(b',');
                if t < 0 {
                    line.push(b'-');
                }
                line.extend_from_slice(num.format(t.abs() / 2).as_bytes());
                line.extend_from_slice(if t % 2 == 0 { b".0" } else { b".5" });
            } else {
                line.extend_from_slice(format!(",{c:.1}").as_bytes());
            }
        }
        line.push(b',');
        line.extend_from_slice(num.format(p.diameter).as_bytes());
        line.push(b',');
        line.extend_from_slice(num.format(p.voxels).as_bytes());
        line.push(b'\n');
        if line.len() > (1 << 16) - 128 {
            w.write_all(&line)?;
            line.clear();
        }
    }
    w.write_all(&line)?;
    Ok(())
}

/// Read a list written by [`write()`].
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
