//! The particle list as VTK XML PolyData points (`.vtp`), so ParaView can draw the grains
//! as sphere glyphs. Specification: `formats/vtp.md`.
//!
//! One point (and one vertex cell) per particle at its centre in micrometres,
//! `(centre + 1/2) * resolution` (so it sits on the matching `.vti` cells), with point
//! data `id` (`UInt32`), `phase` (`UInt8`), `radius` (`Float64`, um, half the nominal
//! diameter), `diameter_voxels` and `voxels` (`UInt32`), and `solid` (`UInt8` 0/1) with a
//! mask. Appended data encoded as in [`super::vtk_xml`].
//!
//! In ParaView: Glyph filter, Glyph Type = Sphere, Scale Array = `radius`, Scale Factor = 2
//! (the sphere source has radius 0.5).

use super::vtk_xml::{data_array, vtk_file_tag, Appended, XmlOptions};
use crate::error::Result;
use crate::export::VoxelValues;
use crate::particle::Particle;
use std::io::{Seek, Write};

/// Write a `.vtp` file of the particles. `w` must be at the start of the output.
///
/// ```
/// use cempack::io::vtk_xml::XmlOptions;
/// let p = cempack::Particle { id: 2, phase: 1, centre: [1.0, 2.0, 3.0], diameter: 5, voxels: 81 };
/// let mut out = std::io::Cursor::new(Vec::new());
/// let values = cempack::export::VoxelValues::Phase;
/// cempack::io::vtp::write(&mut out, &[p], 0.5, &values, &XmlOptions::default()).unwrap();
/// let text = String::from_utf8_lossy(out.get_ref()).into_owned();
/// assert!(text.contains(r#"<Piece NumberOfPoints="1" NumberOfVerts="1""#));
/// ```
pub fn write<W: Write + Seek>(
    w: &mut W,
    particles: &[Particle],
    resolution_um: f64,
    values: &VoxelValues,
    opts: &XmlOptions,
) -> Result<()> {
    let n = particles.len();
    let solid = match values {
        VoxelValues::Solid(s) => Some(s),
        VoxelValues::Phase => None,
    };
    let mut s = String::from("<?xml version=\"1.0\"?>\n");
    s += &vtk_file_tag("PolyData", opts);
    s += "  <PolyData>\n";
    s += &format!(
        "    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n"
    );
    s += "      <PointData Scalars=\"phase\">\n";
    s += &data_array(8, "UInt32", "id", 1);
    s += &data_array(8, "UInt8", "phase", 1);
    s += &data_array(8, "Float64", "radius", 1);
    s += &data_array(8, "UInt32", "diameter_voxels", 1);
    s += &data_array(8, "UInt32", "voxels", 1);
    if solid.is_some() {
        s += &data_array(8, "UInt8", "solid", 1);
    }
    s += "      </PointData>\n      <Points>\n";
    s += &data_array(8, "Float64", "Points", 3);
    s += "      </Points>\n      <Verts>\n";
    s += &data_array(8, "Int64", "connectivity", 1);
    s += &data_array(8, "Int64", "offsets", 1);
    s += "      </Verts>\n    </Piece>\n  </PolyData>\n";

    let mut app = Appended::start(w, &s, *opts)?;
    let mut bytes = Vec::new();
    // One array: `width` bytes per particle, produced by `f`.
    let mut array = |app: &mut Appended<W>,
                     width: usize,
                     f: &dyn Fn(usize, &Particle, &mut Vec<u8>)|
     -> Result<()> {
        app.begin_array((width * n) as u64)?;
        for (k, chunk) in particles.chunks(1 << 16).enumerate() {
            bytes.clear();
            for (j, p) in chunk.iter().enumerate() {
                f(k * (1 << 16) + j, p, &mut bytes);
            }
            app.push(&bytes)?;
        }
        app.end_array()
    };
    let r = resolution_um;
    array(&mut app, 4, &|_, p, b| b.extend(p.id.to_le_bytes()))?;
    array(&mut app, 1, &|_, p, b| b.push(p.phase))?;
    array(&mut app, 8, &|_, p, b| {
        b.extend((p.diameter as f64 * r / 2.0).to_le_bytes())
    })?;
    array(&mut app, 4, &|_, p, b| b.extend(p.diameter.to_le_bytes()))?;
    array(&mut app, 4, &|_, p, b| b.extend(p.voxels.to_le_bytes()))?;
    if let Some(sp) = solid {
        array(&mut app, 1, &|_, p, b| b.push(sp.is_solid(p.phase) as u8))?;
    }
    array(&mut app, 24, &|_, p, b| {
        for c in p.centre {
            b.extend(((c + 0.5) * r).to_le_bytes());
        }
    })?;
    array(&mut app, 8, &|i, _, b| b.extend((i as i64).to_le_bytes()))?;
    array(&mut app, 8, &|i, _, b| {
        b.extend((i as i64 + 1).to_le_bytes())
    })?;
    app.finish()
}
