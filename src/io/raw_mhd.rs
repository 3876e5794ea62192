//! Raw `u8` voxels (`.raw`, optionally gzipped `.raw.gz`) with a MetaImage `.mhd` header
//! (ITK, 3D Slicer, Fiji) and a JSON sidecar. Specification: `formats/raw-mhd.md`.
//!
//! The data file holds `nx*ny*nz` bytes in **x-fastest** order (z outermost, then y,
//! then x), the MetaImage/VTK order, so `DimSize = nx ny nz` and viewers show the box
//! the right way round. In NumPy: `np.fromfile(f, np.uint8).reshape(nz, ny, nx)` gives
//! `a[z, y, x]`. The header for a 4x3x2 image at 0.5 um:
//!
//! ```text
//! ObjectType = Image
//! NDims = 3
//! BinaryData = True
//! BinaryDataByteOrderMSB = False
//! CompressedData = False
//! TransformMatrix = 1 0 0 0 1 0 0 0 1
//! Offset = 0.25 0.25 0.25
//! CenterOfRotation = 0 0 0
//! ElementSpacing = 0.5 0.5 0.5
//! DimSize = 4 3 2
//! ElementType = MET_UCHAR
//! ElementDataFile = paste.raw
//! ```
//!
//! `Offset` is the centre of the first voxel (MetaImage samples at voxel centres), so the
//! volume covers the same `[0, n r]` box as the `.vti`. With gzip, `CompressedData = True`,
//! `CompressedDataSize` = the `.raw.gz` size and `ElementDataFile` names it (MetaIO
//! inflates gzip and zlib streams alike).

use crate::error::{Error, Result};
use crate::export::{write_xfast_bytes, VoxelValues};
use crate::image::PhaseImage;
use crate::lattice::Lattice;
use crate::phase;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The three files of one raw export.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawPaths {
    /// `<stem>.raw` or `<stem>.raw.gz`.
    pub data: PathBuf,
    /// `<stem>.mhd`.
    pub header: PathBuf,
    /// `<stem>.raw.json`.
    pub sidecar: PathBuf,
}

impl RawPaths {
    /// The files for an output named `path` (`x.raw`, `x.raw.gz`, `x.mhd` or `x`).
    ///
    /// ```
    /// let p = cempack::io::raw_mhd::RawPaths::new("out/x.mhd".as_ref(), true);
    /// assert_eq!(p.data, std::path::PathBuf::from("out/x.raw.gz"));
    /// assert_eq!(p.sidecar, std::path::PathBuf::from("out/x.raw.json"));
    /// ```
    pub fn new(path: &Path, gzip: bool) -> RawPaths {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let lower = name.to_ascii_lowercase();
        let stem = [".raw.gz", ".raw", ".mhd"]
            .iter()
            .find(|e| lower.ends_with(*e))
            .map(|e| &name[..name.len() - e.len()])
            .unwrap_or(&name)
            .to_string();
        let with = |ext: &str| path.with_file_name(format!("{stem}{ext}"));
        RawPaths {
            data: with(if gzip { ".raw.gz" } else { ".raw" }),
            header: with(".mhd"),
            sidecar: with(".raw.json"),
        }
    }
}

/// Write the voxels, x fastest, one byte each (wrap `w` in a gzip encoder for `.raw.gz`).
///
/// ```
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([2, 1, 2], 1.0));
/// img.voxels = vec![1, 2, 3, 4]; // (x0,z0) (x0,z1) (x1,z0) (x1,z1)
/// let mut out = Vec::new();
/// cempack::io::raw_mhd::write_raw(&mut out, &img, &cempack::export::VoxelValues::Phase).unwrap();
/// assert_eq!(out, [1, 3, 2, 4]);
/// ```
pub fn write_raw<W: Write>(w: &mut W, img: &PhaseImage, values: &VoxelValues) -> Result<()> {
    write_xfast_bytes(w, img, values)
}

/// The `.mhd` header text; `compressed_size` is the gzip file size when compressed.
///
/// ```
/// let l = cempack::Lattice::periodic([4, 3, 2], 0.5);
/// let h = cempack::io::raw_mhd::mhd_header(&l, "a.raw", None);
/// assert!(h.contains("DimSize = 4 3 2\n"));
/// assert!(h.ends_with("ElementDataFile = a.raw\n"));
/// ```
pub fn mhd_header(lattice: &Lattice, data_file: &str, compressed_size: Option<u64>) -> String {
    let [nx, ny, nz] = lattice.dims;
    let r = lattice.resolution_um;
    let c = r / 2.0;
    let compressed = match compressed_size {
        Some(n) => format!("CompressedData = True\nCompressedDataSize = {n}\n"),
        None => "CompressedData = False\n".to_string(),
    };
    format!(
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n\
         {compressed}TransformMatrix = 1 0 0 0 1 0 0 0 1\nOffset = {c} {c} {c}\n\
         CenterOfRotation = 0 0 0\nElementSpacing = {r} {r} {r}\n\
         DimSize = {nx} {ny} {nz}\nElementType = MET_UCHAR\nElementDataFile = {data_file}\n"
    )
}

/// One row of the sidecar's phase table: a phase present in the image.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PhaseRow {
    /// The byte stored in the file for this phase (the id, or 0/1 for a mask).
    pub value: u8,
    /// VCCTL phase id.
    pub phase_id: u8,
    /// VCCTL phase name (`POROSITY`, `C3S`, ...; `phase<id>` when unknown).
    pub name: String,
    /// cempack's key (`pore`, `cement`, ...), when known.
    pub key: Option<String>,
    /// Voxels of this phase.
    pub voxels: u64,
}

/// The JSON sidecar.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sidecar {
    /// Always `cempack-raw`.
    pub format: &'static str,
    /// The data file name (beside the sidecar).
    pub data_file: String,
    /// `none` or `gzip`.
    pub compression: &'static str,
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// Always `x-fastest`: byte `x + nx*(y + ny*z)` is voxel `(x, y, z)`.
    pub order: &'static str,
    /// Always `uint8`.
    pub element_type: &'static str,
    /// Micrometres per voxel edge along x, y, z.
    pub spacing_um: [f64; 3],
    /// The corner of the box (voxel `(0,0,0)` spans `[0, r)`), micrometres.
    pub origin_um: [f64; 3],
    /// `phase` (VCCTL ids) or `solid` (1 = solid, 0 = pore).
    pub values: &'static str,
    /// With a mask: which phases count as solid.
    pub solid_rule: Option<String>,
    /// The phases present in the image and the byte each is stored as.
    pub phases: Vec<PhaseRow>,
    /// The generator seed, when known.
    pub seed: Option<u64>,
    /// The cempack version that wrote the file.
    pub cempack_version: &'static str,
}

/// Build the sidecar for an image.
///
/// ```
/// let img = cempack::PhaseImage::pore(cempack::Lattice::periodic([2, 2, 2], 1.0));
/// let s = cempack::io::raw_mhd::sidecar(&img, &cempack::export::VoxelValues::Phase, "a.raw", false, Some(7));
/// assert_eq!(s.phases[0].name, "POROSITY");
/// assert_eq!(s.phases[0].voxels, 8);
/// ```
pub fn sidecar(
    img: &PhaseImage,
    values: &VoxelValues,
    data_file: &str,
    gzip: bool,
    seed: Option<u64>,
) -> Sidecar {
    let counts = img.counts();
    let r = img.lattice.resolution_um;
    let lut = values.lut();
    let phases = (0..256usize)
        .filter(|&i| counts[i] > 0)
        .map(|i| PhaseRow {
            value: lut[i],
            phase_id: i as u8,
            name: phase::name(i as u8),
            key: phase::info(i as u8).map(|p| p.key.to_string()),
            voxels: counts[i],
        })
        .collect();
    Sidecar {
        format: "cempack-raw",
        data_file: data_file.to_string(),
        compression: if gzip { "gzip" } else { "none" },
        dims: img.lattice.dims,
        order: "x-fastest",
        element_type: "uint8",
        spacing_um: [r; 3],
        origin_um: [0.0; 3],
        values: values.name(),
        solid_rule: match values {
            VoxelValues::Solid(s) => Some(s.describe()),
            VoxelValues::Phase => None,
        },
        phases,
        seed,
        cempack_version: crate::VERSION,
    }
}

/// Write the data file, the `.mhd` header and the sidecar for the output name `path`,
/// each atomically; `gzip` = `Some(level)` gzips the data file. Returns the three paths
/// (data, header, sidecar).
///
/// ```
/// let dir = std::env::temp_dir().join(format!("cempack-doc-raw-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let img = cempack::PhaseImage::pore(cempack::Lattice::periodic([2, 2, 2], 1.0));
/// let v = cempack::export::VoxelValues::Phase;
/// let files = cempack::io::raw_mhd::write_files(&dir.join("a.raw"), &img, &v, None, None).unwrap();
/// assert_eq!(std::fs::read(&files[0]).unwrap(), vec![0; 8]);
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn write_files(
    path: &Path,
    img: &PhaseImage,
    values: &VoxelValues,
    gzip: Option<u32>,
    seed: Option<u64>,
) -> Result<Vec<PathBuf>> {
    let level = gzip;
    let gzip = level.is_some();
    let p = RawPaths::new(path, gzip);
    let data_name = p
        .data
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    super::atomic::write_file(&p.data, |w| {
        if let Some(level) = level {
            let mut gz = flate2::write::GzEncoder::new(w, flate2::Compression::new(level));
            write_raw(&mut gz, img, values)?;
            gz.finish()?;
            Ok(())
        } else {
            write_raw(w, img, values)
        }
    })?;
    let compressed = if gzip {
        Some(
            std::fs::metadata(&p.data)
                .map_err(|e| Error::io(&p.data, e))?
                .len(),
        )
    } else {
        None
    };
    let header = mhd_header(&img.lattice, &data_name, compressed);
    super::atomic::write_file(&p.header, |w| {
        w.write_all(header.as_bytes())?;
        Ok(())
    })?;
    let side = sidecar(img, values, &data_name, gzip, seed);
    super::atomic::write_file(&p.sidecar, |w| {
        serde_json::to_writer_pretty(&mut *w, &side)
            .map_err(|e| Error::invalid("sidecar", e.to_string()))?;
        w.write_all(b"\n")?;
        Ok(())
    })?;
    Ok(vec![p.data, p.header, p.sidecar])
}
