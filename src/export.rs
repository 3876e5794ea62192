//! Exports for lattice-Boltzmann codes and viewers (ParaView, Fiji/ImageJ, ITK/3D Slicer,
//! NumPy): format selection, the solid/pore mask, output checks and slab streaming.
//!
//! One writer module per format lives in [`crate::io`]; this module picks one
//! ([`Format`]), checks the outputs before a long run ([`check_output`]) and writes them
//! atomically ([`write()`], [`write_particles`]); [`Conversion`] is `cempack convert`.
//!
//! | format | extension | module | spec |
//! |---|---|---|---|
//! | VTK XML ImageData | `.vti` | [`crate::io::vti`] | `formats/vti.md` |
//! | legacy VTK `STRUCTURED_POINTS` | `.vtk` | [`crate::io::legacy_vtk`] | `formats/legacy-vtk.md` |
//! | raw `u8` + MetaImage + JSON | `.raw`, `.raw.gz`, `.mhd` | [`crate::io::raw_mhd`] | `formats/raw-mhd.md` |
//! | NumPy | `.npy` | [`crate::io::npy`] | `formats/npy.md` |
//! | multi-page TIFF | `.tif`, `.tiff` | [`crate::io::tiff`] | `formats/tiff.md` |
//! | VTK XML PolyData (particles) | `.vtp` | [`crate::io::vtp`] | `formats/vtp.md` |
//!
//! Geometry shared by all: voxel `(x, y, z)` is the cube `[x r, (x+1) r) x ...` in
//! micrometres (`r` = resolution), so its centre is at `(x + 1/2) r`.
//!
//! ```
//! use cempack::export::{self, ExportOptions, Format};
//! let dir = std::env::temp_dir().join(format!("cempack-doc-export-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let img = cempack::PhaseImage::pore(cempack::Lattice::periodic([4, 3, 2], 1.0));
//! let out = dir.join("paste.vti");
//! let format = Format::from_extension(&out).unwrap();
//! export::check_output(format, &out, true).unwrap(); // before the long run
//! let written = export::write(format, &out, &img, None, &ExportOptions::default()).unwrap();
//! assert_eq!(written, vec![out]);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

mod convert;
mod ids;

pub use convert::{is_csv, Conversion};
pub use ids::{IdConversion, IdConversionReport};

use crate::error::{Error, Result};
use crate::image::{ParticleImage, PhaseImage};
use crate::io;
use crate::lattice::Lattice;
use crate::particle::Particle;
use crate::phase::{self, PhaseId};
use std::path::{Path, PathBuf};

/// An export format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    /// VTK XML ImageData (`.vti`), zlib-compressed appended data.
    Vti,
    /// Legacy VTK `STRUCTURED_POINTS`, big-endian binary (`.vtk`).
    LegacyVtk,
    /// Raw `u8` voxels (`.raw`, `.raw.gz`) with a MetaImage `.mhd` header and a JSON sidecar.
    RawMhd,
    /// NumPy `.npy` version 1.0, shape `(nx, ny, nz)`, C order.
    Npy,
    /// Multi-page TIFF, one Gray8 page per z slice (`.tif`, `.tiff`).
    Tiff,
    /// The particle list as VTK XML PolyData points (`.vtp`).
    Vtp,
}

/// Every format, in the order of the table above.
pub const ALL: [Format; 6] = [
    Format::Vti,
    Format::LegacyVtk,
    Format::RawMhd,
    Format::Npy,
    Format::Tiff,
    Format::Vtp,
];

impl Format {
    /// Parse a format name: `vti`, `vtk`, `raw` (or `mhd`), `npy`, `tiff` (or `tif`), `vtp`.
    ///
    /// ```
    /// use cempack::export::Format;
    /// assert_eq!(Format::parse("VTI").unwrap(), Format::Vti);
    /// assert_eq!(Format::parse("mhd").unwrap(), Format::RawMhd);
    /// assert!(Format::parse("png").is_err());
    /// ```
    pub fn parse(name: &str) -> Result<Format> {
        match name.trim().to_ascii_lowercase().as_str() {
            "vti" => Ok(Format::Vti),
            "vtk" => Ok(Format::LegacyVtk),
            "raw" | "mhd" | "raw.gz" => Ok(Format::RawMhd),
            "npy" => Ok(Format::Npy),
            "tif" | "tiff" => Ok(Format::Tiff),
            "vtp" => Ok(Format::Vtp),
            other => Err(Error::invalid(
                "format",
                format!("unknown export format `{other}`; expected one of vti, vtk, raw, mhd, npy, tiff, vtp"),
            )),
        }
    }

    /// Parse a comma-separated list (`vti,npy`), as taken by `generate --export`.
    ///
    /// ```
    /// use cempack::export::Format;
    /// assert_eq!(Format::parse_list("vti, npy").unwrap(), vec![Format::Vti, Format::Npy]);
    /// ```
    pub fn parse_list(list: &str) -> Result<Vec<Format>> {
        let mut out = Vec::new();
        for name in list.split(',').filter(|s| !s.trim().is_empty()) {
            let f = Format::parse(name)?;
            if !out.contains(&f) {
                out.push(f);
            }
        }
        Ok(out)
    }

    /// The format a file name asks for, from its extension (case-insensitive).
    ///
    /// ```
    /// use cempack::export::Format;
    /// assert_eq!(Format::from_extension("a/b.TIF".as_ref()).unwrap(), Format::Tiff);
    /// assert_eq!(Format::from_extension("b.raw.gz".as_ref()).unwrap(), Format::RawMhd);
    /// assert!(Format::from_extension("b.img".as_ref()).is_err());
    /// ```
    pub fn from_extension(path: &Path) -> Result<Format> {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if name.ends_with(".raw.gz") {
            return Ok(Format::RawMhd);
        }
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().into_owned())
            .unwrap_or_default();
        Format::parse(&ext).map_err(|_| {
            Error::invalid(
                "format",
                format!(
                    "cannot tell the format of `{}` from its extension; use .vti, .vtk, .raw, .raw.gz, .mhd, .npy, .tif, .tiff or .vtp, or pass --format",
                    path.display()
                ),
            )
        })
    }

    /// The usual extension (without dot).
    ///
    /// ```
    /// assert_eq!(cempack::export::Format::Tiff.extension(), "tif");
    /// ```
    pub fn extension(self) -> &'static str {
        match self {
            Format::Vti => "vti",
            Format::LegacyVtk => "vtk",
            Format::RawMhd => "raw",
            Format::Npy => "npy",
            Format::Tiff => "tif",
            Format::Vtp => "vtp",
        }
    }

    /// True for the formats that hold the voxel image (all but [`Format::Vtp`]).
    ///
    /// ```
    /// assert!(!cempack::export::Format::Vtp.is_image());
    /// ```
    pub fn is_image(self) -> bool {
        self != Format::Vtp
    }
}

/// The phases counted as solid in a binary mask.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SolidPhases {
    /// Bit `id` set when phase `id` is solid.
    bits: [u64; 4],
}

impl Default for SolidPhases {
    /// Every phase except pore (id 0).
    fn default() -> Self {
        let mut s = SolidPhases {
            bits: [u64::MAX; 4],
        };
        s.set(phase::POROSITY, false);
        s
    }
}

impl SolidPhases {
    /// Parse a comma-separated list of phase names or ids (`cement,gypsum,13`), see
    /// [`phase::by_name`]; unknown ids are accepted as numbers 0..=255.
    ///
    /// ```
    /// let s = cempack::export::SolidPhases::parse("cement, gypsum, 200").unwrap();
    /// assert!(s.is_solid(1) && s.is_solid(7) && s.is_solid(200) && !s.is_solid(2));
    /// assert!(cempack::export::SolidPhases::parse("cement,unobtainium").is_err());
    /// ```
    pub fn parse(list: &str) -> Result<SolidPhases> {
        let mut solid = SolidPhases { bits: [0; 4] };
        let mut any = false;
        for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let id = match phase::by_name(name) {
                Some(p) => p.id,
                None => name.parse::<u8>().map_err(|_| {
                    Error::invalid(
                        "solid",
                        format!("`{name}` is neither a phase name (cement, gypsum, slag, ...) nor a phase id 0..=255"),
                    )
                })?,
            };
            solid.set(id, true);
            any = true;
        }
        if !any {
            return Err(Error::invalid("solid", "the list of solid phases is empty"));
        }
        Ok(solid)
    }

    fn set(&mut self, id: PhaseId, solid: bool) {
        let (w, b) = (id as usize / 64, id as usize % 64);
        if solid {
            self.bits[w] |= 1 << b;
        } else {
            self.bits[w] &= !(1 << b);
        }
    }

    /// True when `id` counts as solid.
    ///
    /// ```
    /// assert!(!cempack::export::SolidPhases::default().is_solid(0));
    /// ```
    pub fn is_solid(&self, id: PhaseId) -> bool {
        self.bits[id as usize / 64] >> (id as usize % 64) & 1 == 1
    }

    /// A one-line description: `every phase but pore (0)` or `phases 1, 7`.
    ///
    /// ```
    /// use cempack::export::SolidPhases;
    /// assert_eq!(SolidPhases::default().describe(), "every phase but pore (0)");
    /// assert_eq!(SolidPhases::parse("7,cement").unwrap().describe(), "phases 1, 7");
    /// ```
    pub fn describe(&self) -> String {
        if *self == SolidPhases::default() {
            return "every phase but pore (0)".into();
        }
        let ids: Vec<String> = self.ids().iter().map(|i| i.to_string()).collect();
        format!("phases {}", ids.join(", "))
    }

    /// The solid ids in increasing order.
    ///
    /// ```
    /// assert_eq!(cempack::export::SolidPhases::parse("gypsum,cement").unwrap().ids(), vec![1, 7]);
    /// ```
    pub fn ids(&self) -> Vec<PhaseId> {
        (0..=255u8).filter(|&i| self.is_solid(i)).collect()
    }
}

/// What a voxel format stores per voxel: the phase id, or the binary mask.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum VoxelValues {
    /// The VCCTL phase id.
    #[default]
    Phase,
    /// 1 for a voxel of a solid phase, 0 for pore.
    Solid(SolidPhases),
}

impl VoxelValues {
    /// The lookup table phase id -> stored byte.
    ///
    /// ```
    /// use cempack::export::{SolidPhases, VoxelValues};
    /// assert_eq!(VoxelValues::Phase.lut()[7], 7);
    /// assert_eq!(VoxelValues::Solid(SolidPhases::default()).lut()[7], 1);
    /// ```
    pub fn lut(&self) -> [u8; 256] {
        let mut t = [0u8; 256];
        for (i, v) in t.iter_mut().enumerate() {
            *v = match self {
                VoxelValues::Phase => i as u8,
                VoxelValues::Solid(s) => s.is_solid(i as u8) as u8,
            };
        }
        t
    }

    /// The array name in VTK files: `phase` or `solid`.
    ///
    /// ```
    /// assert_eq!(cempack::export::VoxelValues::Phase.name(), "phase");
    /// ```
    pub fn name(&self) -> &'static str {
        match self {
            VoxelValues::Phase => "phase",
            VoxelValues::Solid(_) => "solid",
        }
    }
}

/// How to export.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExportOptions {
    /// zlib-compress the appended data of `.vti` and `.vtp` (default true).
    pub compress: bool,
    /// gzip the `.raw` data file (default false; a `.raw.gz` output name turns it on).
    pub gzip: bool,
    /// zlib/gzip level 0..=9 for `.vti`, `.vtp` and `.raw.gz` (default 6; 1 is about 6x
    /// faster and about twice as large, see `reports/export-bench.md`).
    pub level: u32,
    /// Phase ids or the binary mask.
    pub values: VoxelValues,
    /// The generator seed, recorded in the raw format's JSON sidecar when known.
    pub seed: Option<u64>,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions {
            compress: true,
            gzip: false,
            level: 6,
            values: VoxelValues::Phase,
            seed: None,
        }
    }
}

/// The files a format writes for the output name `path`: the file itself, and for
/// [`Format::RawMhd`] the data file, the `.mhd` header and the `.json` sidecar.
///
/// ```
/// use cempack::export::{outputs, Format};
/// let o = outputs(Format::RawMhd, "d/paste.mhd".as_ref(), false);
/// let names: Vec<String> = o.iter().map(|p| p.display().to_string()).collect();
/// assert_eq!(names, ["d/paste.raw", "d/paste.mhd", "d/paste.raw.json"]);
/// assert_eq!(outputs(Format::RawMhd, "paste.raw".as_ref(), true)[0], std::path::PathBuf::from("paste.raw.gz"));
/// ```
pub fn outputs(format: Format, path: &Path, gzip: bool) -> Vec<PathBuf> {
    match format {
        Format::RawMhd => {
            let p = io::raw_mhd::RawPaths::new(path, gzip);
            vec![p.data, p.header, p.sidecar]
        }
        _ => vec![path.to_path_buf()],
    }
}

/// True when the options and the output name ask for a gzipped raw file.
fn wants_gzip(path: &Path, opts: &ExportOptions) -> bool {
    opts.gzip
        || path
            .to_string_lossy()
            .to_ascii_lowercase()
            .ends_with(".raw.gz")
}

/// Check, before a long run, that every file [`write()`] would create for `path` can be
/// written: its folder exists and accepts a new file, it is not a folder, and (unless
/// `overwrite`) it does not exist yet. Returns the files that will be written.
///
/// ```
/// use cempack::export::{check_output, Format};
/// assert!(check_output(Format::Npy, "/no/such/folder/a.npy".as_ref(), true).is_err());
/// ```
pub fn check_output(format: Format, path: &Path, overwrite: bool) -> Result<Vec<PathBuf>> {
    check_output_with(format, path, overwrite, &ExportOptions::default())
}

/// [`check_output`] for the files written with `opts` (a gzipped raw file is named
/// `.raw.gz`).
///
/// ```
/// use cempack::export::{check_output_with, ExportOptions, Format};
/// let o = ExportOptions { gzip: true, ..Default::default() };
/// let dir = std::env::temp_dir();
/// let files = check_output_with(Format::RawMhd, &dir.join("cempack-doc-check.raw"), true, &o).unwrap();
/// assert!(files[0].to_string_lossy().ends_with(".raw.gz"));
/// ```
pub fn check_output_with(
    format: Format,
    path: &Path,
    overwrite: bool,
    opts: &ExportOptions,
) -> Result<Vec<PathBuf>> {
    let files = outputs(format, path, wants_gzip(path, opts));
    for f in &files {
        check_writable(f, overwrite)?;
    }
    Ok(files)
}

/// Check that `path` can be created (or replaced, when `overwrite`): the folder exists,
/// a temporary file can be created in it, and `path` is not a folder.
///
/// ```
/// let dir = std::env::temp_dir();
/// cempack::export::check_writable(&dir.join("cempack-doc-writable.bin"), true).unwrap();
/// assert!(cempack::export::check_writable(&dir, true).is_err());
/// ```
pub fn check_writable(path: &Path, overwrite: bool) -> Result<()> {
    let fail = |msg: String| {
        Err(Error::invalid(
            "output",
            format!("`{}`: {msg}", path.display()),
        ))
    };
    if path.is_dir() {
        return fail("is a folder, not a file name".into());
    }
    if path.exists() && !overwrite {
        return fail("already exists; pass --force to replace it".into());
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !parent.is_dir() {
        return fail(format!("the folder `{}` does not exist", parent.display()));
    }
    let tmp = io::atomic::temp_path(path);
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&tmp);
            Ok(())
        }
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(()),
        Err(e) => fail(format!(
            "cannot create a file in `{}`: {e}",
            parent.display()
        )),
    }
}

/// Write the image in `format` to `path` (plus companions for [`Format::RawMhd`]),
/// each file atomically. `particle_ids` adds the particle-id array to `.vti` and `.vtk`
/// (the other formats hold one array and ignore it). Returns the files written.
///
/// [`Format::Vtp`] needs the particle list: use [`write_particles`].
///
/// ```
/// use cempack::export::{write, ExportOptions, Format, SolidPhases, VoxelValues};
/// let dir = std::env::temp_dir().join(format!("cempack-doc-write-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([2, 2, 2], 1.0));
/// img.voxels[1] = 7;
/// let opts = ExportOptions { values: VoxelValues::Solid(SolidPhases::default()), ..Default::default() };
/// write(Format::Npy, &dir.join("m.npy"), &img, None, &opts).unwrap();
/// let bytes = std::fs::read(dir.join("m.npy")).unwrap();
/// assert_eq!(&bytes[128..], &[0, 1, 0, 0, 0, 0, 0, 0]);
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn write(
    format: Format,
    path: &Path,
    phases: &PhaseImage,
    particle_ids: Option<&ParticleImage>,
    opts: &ExportOptions,
) -> Result<Vec<PathBuf>> {
    if let Some(p) = particle_ids {
        if p.lattice.dims != phases.lattice.dims {
            return Err(Error::invalid(
                "particle image",
                format!(
                    "the particle image is {:?} but the phase image is {:?}",
                    p.lattice.dims, phases.lattice.dims
                ),
            ));
        }
    }
    let values = &opts.values;
    match format {
        Format::Vti => {
            let o = io::vtk_xml::XmlOptions {
                compress: opts.compress,
                level: opts.level.min(9),
                ..Default::default()
            };
            io::atomic::write_file(path, |w| {
                io::vti::write(w, phases, values, particle_ids, &o)
            })?;
            Ok(vec![path.to_path_buf()])
        }
        Format::LegacyVtk => {
            io::atomic::write_file(path, |w| {
                io::legacy_vtk::write(w, phases, values, particle_ids)
            })?;
            Ok(vec![path.to_path_buf()])
        }
        Format::Npy => {
            io::atomic::write_file(path, |w| io::npy::write(w, phases, values))?;
            Ok(vec![path.to_path_buf()])
        }
        Format::Tiff => {
            io::atomic::write_file(path, |w| io::tiff::write(w, phases, values))?;
            Ok(vec![path.to_path_buf()])
        }
        Format::RawMhd => {
            let gzip = wants_gzip(path, opts);
            io::raw_mhd::write_files(path, phases, values, gzip.then_some(opts.level.min(9)), opts.seed)
        }
        Format::Vtp => Err(Error::invalid(
            "format",
            "vtp holds the particle list, not the voxel image: pass the particle list (convert IN.particles.csv OUT.vtp, or --particles)",
        )),
    }
}

/// Write the particle list as VTK PolyData points (`.vtp`) atomically; `resolution_um`
/// turns voxel coordinates into micrometres. With a [`VoxelValues::Solid`] mask each point
/// also gets a `solid` flag.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("cempack-doc-vtp-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let p = cempack::Particle { id: 2, phase: 1, centre: [1.0, 2.0, 3.0], diameter: 5, voxels: 81 };
/// let opts = cempack::export::ExportOptions::default();
/// cempack::export::write_particles(&dir.join("p.vtp"), &[p], 1.0, &opts).unwrap();
/// assert!(std::fs::read(dir.join("p.vtp")).unwrap().starts_with(b"<?xml"));
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn write_particles(
    path: &Path,
    particles: &[Particle],
    resolution_um: f64,
    opts: &ExportOptions,
) -> Result<Vec<PathBuf>> {
    let o = io::vtk_xml::XmlOptions {
        compress: opts.compress,
        level: opts.level.min(9),
        ..Default::default()
    };
    io::atomic::write_file(path, |w| {
        io::vtp::write(w, particles, resolution_um, &opts.values, &o)
    })?;
    Ok(vec![path.to_path_buf()])
}

/// Number of z slices per slab for an image of this size: about 4 MiB of `u8` slices,
/// at least one slice.
fn slab_depth(lattice: &Lattice, bytes_per_value: usize) -> usize {
    let plane = (lattice.dims[0] * lattice.dims[1] * bytes_per_value).max(1);
    ((4 << 20) / plane).clamp(1, lattice.dims[2].max(1))
}

/// Write the phase image's voxels as one byte each, mapped by `values`, in x-fastest
/// order (z outermost): the pixel block of the `.raw`, TIFF and legacy VTK exports.
///
/// ```
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([2, 1, 2], 1.0));
/// img.voxels = vec![1, 2, 3, 4]; // (x0,z0) (x0,z1) (x1,z0) (x1,z1)
/// let mut out = Vec::new();
/// cempack::export::write_xfast_bytes(&mut out, &img, &cempack::export::VoxelValues::Phase).unwrap();
/// assert_eq!(out, [1, 3, 2, 4]);
/// ```
pub fn write_xfast_bytes<W: std::io::Write>(
    w: &mut W,
    img: &PhaseImage,
    values: &VoxelValues,
) -> Result<()> {
    let lut = values.lut();
    for_each_xfast_slab(
        &img.lattice,
        &img.voxels,
        |v| lut[v as usize],
        |_, s| {
            w.write_all(s)?;
            Ok(())
        },
    )
}

/// Stream `values` (stored z fastest, see [`Lattice::index`]) in **x-fastest** order
/// (z outermost, then y, then x: the order of VTK, MetaImage and TIFF stacks), one slab
/// of whole z slices at a time. `f` gets the first z of the slab and the mapped values
/// of the slab, `nx * ny * depth` of them. Memory: one slab (about 4 MiB), never a
/// second copy of the image.
///
/// ```
/// let l = cempack::Lattice::periodic([2, 1, 2], 1.0);
/// let v = [10u8, 11, 20, 21]; // (x0,z0) (x0,z1) (x1,z0) (x1,z1)
/// let mut out = Vec::new();
/// cempack::export::for_each_xfast_slab(&l, &v, |a| a, |_, s| { out.extend_from_slice(s); Ok(()) }).unwrap();
/// assert_eq!(out, [10, 20, 11, 21]);
/// ```
pub fn for_each_xfast_slab<T: Copy, U: Copy + Default>(
    lattice: &Lattice,
    values: &[T],
    map: impl Fn(T) -> U,
    mut f: impl FnMut(usize, &[U]) -> Result<()>,
) -> Result<()> {
    let [nx, ny, nz] = lattice.dims;
    assert_eq!(
        values.len(),
        lattice.len(),
        "image and lattice sizes differ"
    );
    if lattice.is_empty() {
        return Ok(());
    }
    let plane = nx * ny;
    let depth = slab_depth(lattice, std::mem::size_of::<U>());
    let mut buf = vec![U::default(); plane * depth];
    let mut z0 = 0;
    while z0 < nz {
        let d = depth.min(nz - z0);
        let out = &mut buf[..plane * d];
        for x in 0..nx {
            for y in 0..ny {
                let base = nz * (y + ny * x) + z0;
                let o = y * nx + x;
                for (k, &v) in values[base..base + d].iter().enumerate() {
                    out[k * plane + o] = map(v);
                }
            }
        }
        f(z0, out)?;
        z0 += d;
    }
    Ok(())
}

/// Stream `values` in their stored order (z fastest), mapped, in chunks of about 4 MiB.
///
/// ```
/// let mut out = Vec::new();
/// cempack::export::for_each_chunk(&[1u8, 2, 3], |a| a * 2, |c| { out.extend_from_slice(c); Ok(()) }).unwrap();
/// assert_eq!(out, [2, 4, 6]);
/// ```
pub fn for_each_chunk<T: Copy, U: Copy + Default>(
    values: &[T],
    map: impl Fn(T) -> U,
    mut f: impl FnMut(&[U]) -> Result<()>,
) -> Result<()> {
    let n = ((4 << 20) / std::mem::size_of::<U>().max(1)).max(1);
    let mut buf = Vec::with_capacity(n.min(values.len()));
    for chunk in values.chunks(n) {
        buf.clear();
        buf.extend(chunk.iter().map(|&v| map(v)));
        f(&buf)?;
    }
    Ok(())
}
