//! VTK XML ImageData (`.vti`) for ParaView and VTK-based codes. Specification:
//! `formats/vti.md`.
//!
//! The voxels are **cells** of an image of `(nx+1) x (ny+1) x (nz+1)` points, origin
//! `0 0 0`, spacing = the resolution in micrometres. Cell data: `phase` (`UInt8`, or
//! `solid` 0/1 for a mask) and, when a particle image is given, `particle` (`UInt32`),
//! both in VTK order (x fastest, then y, then z). Raw appended data, `header_type="UInt64"`,
//! zlib-compressed blocks by default (see [`super::vtk_xml`]).
//!
//! ```text
//! <?xml version="1.0"?>
//! <VTKFile type="ImageData" version="1.0" byte_order="LittleEndian" header_type="UInt64" compressor="vtkZLibDataCompressor">
//!   <ImageData WholeExtent="0 4 0 3 0 2" Origin="0 0 0" Spacing="1 1 1">
//!     <Piece Extent="0 4 0 3 0 2">
//!       <CellData Scalars="phase">
//!         <DataArray type="UInt8" Name="phase" format="appended" offset="0"                      />
//!       </CellData>
//!     </Piece>
//!   </ImageData>
//!   <AppendedData encoding="raw">
//!    _...binary...
//!   </AppendedData>
//! </VTKFile>
//! ```

use super::vtk_xml::{data_array, vtk_file_tag, Appended, XmlOptions};
use crate::error::Result;
use crate::export::{for_each_xfast_slab, VoxelValues};
use crate::image::{ParticleImage, PhaseImage};
use std::io::{Seek, Write};

/// The XML text before the appended data, with offset markers (see [`super::vtk_xml`]).
fn head(img: &PhaseImage, values: &VoxelValues, ids: bool, opts: &XmlOptions) -> String {
    let [nx, ny, nz] = img.lattice.dims;
    let r = img.lattice.resolution_um;
    let ext = format!("0 {nx} 0 {ny} 0 {nz}");
    let mut s = String::from("<?xml version=\"1.0\"?>\n");
    s += &vtk_file_tag("ImageData", opts);
    s += &format!("  <ImageData WholeExtent=\"{ext}\" Origin=\"0 0 0\" Spacing=\"{r} {r} {r}\">\n");
    s += &format!("    <Piece Extent=\"{ext}\">\n");
    s += &format!("      <CellData Scalars=\"{}\">\n", values.name());
    s += &data_array(8, "UInt8", values.name(), 1);
    if ids {
        s += &data_array(8, "UInt32", "particle", 1);
    }
    s += "      </CellData>\n    </Piece>\n  </ImageData>\n";
    s
}

/// Write a `.vti` file. `w` must be at the start of the output (the writer seeks back
/// to fill in block sizes and offsets); a `BufWriter<File>` or a `Cursor<Vec<u8>>` works.
///
/// ```
/// use cempack::export::VoxelValues;
/// use cempack::io::vtk_xml::XmlOptions;
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([2, 1, 1], 1.0));
/// img.voxels[1] = 7;
/// let mut out = std::io::Cursor::new(Vec::new());
/// let opts = XmlOptions { compress: false, ..Default::default() };
/// cempack::io::vti::write(&mut out, &img, &VoxelValues::Phase, None, &opts).unwrap();
/// let bytes = out.into_inner();
/// let text = String::from_utf8_lossy(&bytes);
/// assert!(text.contains(r#"WholeExtent="0 2 0 1 0 1""#));
/// // after `_`: u64 byte count 2, then the two voxels
/// let data = &bytes[text.find("encoding=\"raw\">\n   _").unwrap() + 20..];
/// assert_eq!(&data[..10], &[2, 0, 0, 0, 0, 0, 0, 0, 0, 7]);
/// ```
pub fn write<W: Write + Seek>(
    w: &mut W,
    img: &PhaseImage,
    values: &VoxelValues,
    particle_ids: Option<&ParticleImage>,
    opts: &XmlOptions,
) -> Result<()> {
    let l = &img.lattice;
    let n = l.len() as u64;
    let mut app = Appended::start(w, &head(img, values, particle_ids.is_some(), opts), *opts)?;
    let lut = values.lut();
    app.begin_array(n)?;
    for_each_xfast_slab(l, &img.voxels, |v| lut[v as usize], |_, s| app.push(s))?;
    app.end_array()?;
    if let Some(p) = particle_ids {
        app.begin_array(4 * n)?;
        let mut bytes = Vec::new();
        for_each_xfast_slab(
            l,
            &p.ids,
            |v| v,
            |_, s| {
                bytes.clear();
                bytes.extend(s.iter().flat_map(|v| v.to_le_bytes()));
                app.push(&bytes)
            },
        )?;
        app.end_array()?;
    }
    app.finish()
}
