//! VCCTL / CEMHYD3D phase images (`.img`) and particle images (`.pimg`).
//!
//! Specification: `formats/vcctl-img.md`. A VCCTL 7.0 file is five ASCII header lines
//!
//! ```text
//! Version: 7.0
//! X_Size: 2
//! Y_Size: 2
//! Z_Size: 2
//! Image_Resolution: 1.00
//! ```
//!
//! then `X_Size*Y_Size*Z_Size` decimal integers, one per line, x outermost and z fastest
//! (or x fastest for older tools). A `.pimg` has the same layout with particle ids.
//!
//! Readers accept every header variant VCCTL and THAMES have written ([`HeaderKind`]):
//! the 7.0 header, the older `Version:` + `Image_Size:` cube, headerless 100^3 files and
//! the `#THAMES:`-prefixed header. Writers emit the 7.0 header, or the headerless
//! CEMHYD3D 3.0 form ([`IdScheme::Cemhyd3d`]).

use crate::error::{Error, Result};
use crate::image::{ParticleImage, PhaseImage};
use crate::lattice::Lattice;
use crate::phase;
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::path::Path;

/// Order of the voxel values in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum VoxelOrder {
    /// x outermost, then y, z fastest (VCCTL 7.0 since 2025-08, current disrealnew).
    #[default]
    ZFastest,
    /// z outermost, then y, x fastest (older VCCTL, CEMHYD3D 3.0, THAMES).
    XFastest,
}

impl VoxelOrder {
    /// Parse `z-fastest` or `x-fastest`.
    ///
    /// ```
    /// use cempack::io::vcctl::VoxelOrder;
    /// assert_eq!(VoxelOrder::parse("x-fastest"), Some(VoxelOrder::XFastest));
    /// ```
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "z-fastest" | "z" => Some(VoxelOrder::ZFastest),
            "x-fastest" | "x" => Some(VoxelOrder::XFastest),
            _ => None,
        }
    }
}

/// Which phase and particle numbering a file uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum IdScheme {
    /// VCCTL 7.0 phase ids, particle ids from 2.
    #[default]
    Vcctl,
    /// CEMHYD3D 3.0: its own phase ids, no header, 100^3 only; particle ids 0 for
    /// one-voxel fines, multi-voxel particles from 100 (see `cemhyd3d_particle_ids`).
    Cemhyd3d,
}

/// The header variants the readers accept.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HeaderKind {
    /// `Version:`, `X_Size:`, `Y_Size:`, `Z_Size:`, `Image_Resolution:`.
    V7,
    /// `Version:` then `Image_Size: N` (a cube of edge N at 1.0 um unless an
    /// `Image_Resolution:` line follows).
    ImageSize,
    /// No header: 100^3 at 1.0 um.
    Headerless,
    /// The five 7.0 keywords each prefixed with `#THAMES:`.
    Thames,
}

/// What a header said.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImgHeader {
    /// Which variant the file used.
    pub kind: HeaderKind,
    /// The version string (`2.0` for headerless files).
    pub version: String,
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// Micrometres per voxel.
    pub resolution_um: f64,
}

impl ImgHeader {
    /// The voxel order a file of this header is read in when none is given: z fastest
    /// for the 7.0 header, x fastest for the older `Image_Size:`, headerless and THAMES
    /// files.
    ///
    /// ```
    /// use cempack::io::vcctl::{HeaderKind, ImgHeader, VoxelOrder};
    /// let h = ImgHeader { kind: HeaderKind::Thames, version: "5.2".into(), dims: [1, 1, 1], resolution_um: 1.0 };
    /// assert_eq!(h.default_order(), VoxelOrder::XFastest);
    /// ```
    pub fn default_order(&self) -> VoxelOrder {
        match self.kind {
            HeaderKind::V7 => VoxelOrder::ZFastest,
            HeaderKind::ImageSize | HeaderKind::Headerless | HeaderKind::Thames => {
                VoxelOrder::XFastest
            }
        }
    }
}

/// How to write an image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct WriteOptions {
    /// Voxel order.
    pub order: VoxelOrder,
    /// Numbering and header form.
    pub ids: IdScheme,
}

/// The 7.0 header text for a lattice.
///
/// ```
/// let h = cempack::io::vcctl::header_text(&cempack::Lattice::periodic([3, 4, 5], 1.0));
/// assert_eq!(h, "Version: 7.0\nX_Size: 3\nY_Size: 4\nZ_Size: 5\nImage_Resolution: 1.00\n");
/// ```
pub fn header_text(lattice: &Lattice) -> String {
    format!(
        "Version: 7.0\nX_Size: {}\nY_Size: {}\nZ_Size: {}\nImage_Resolution: {:4.2}\n",
        lattice.dims[0], lattice.dims[1], lattice.dims[2], lattice.resolution_um
    )
}

/// Visit the linear indices (z fastest, as stored) in the order of `order`.
fn for_each_index(
    lattice: &Lattice,
    order: VoxelOrder,
    mut f: impl FnMut(usize) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let [nx, ny, nz] = lattice.dims;
    match order {
        VoxelOrder::ZFastest => {
            for i in 0..lattice.len() {
                f(i)?;
            }
        }
        VoxelOrder::XFastest => {
            for z in 0..nz {
                for y in 0..ny {
                    for x in 0..nx {
                        f(lattice.index(x, y, z))?;
                    }
                }
            }
        }
    }
    Ok(())
}

/// Append the decimal form of `v` and a newline.
#[inline]
fn push_line(buf: &mut Vec<u8>, fmt: &mut itoa::Buffer, v: u32) {
    if v < 10 {
        buf.extend_from_slice(&[b'0' + v as u8, b'\n']);
    } else {
        buf.extend_from_slice(fmt.format(v).as_bytes());
        buf.push(b'\n');
    }
}

fn write_values<W: Write>(
    w: &mut W,
    lattice: &Lattice,
    opts: WriteOptions,
    value: impl Fn(usize) -> u32,
) -> Result<()> {
    if opts.ids == IdScheme::Vcctl {
        w.write_all(header_text(lattice).as_bytes())?;
    } else if lattice.dims != [100, 100, 100] {
        return Err(Error::invalid(
            "ids",
            format!(
                "CEMHYD3D 3.0 reads only 100x100x100 images (its size is fixed at compile time); this image is {}x{}x{}",
                lattice.dims[0], lattice.dims[1], lattice.dims[2]
            ),
        ));
    }
    let mut buf = Vec::with_capacity(1 << 16);
    let mut fmt = itoa::Buffer::new();
    for_each_index(lattice, opts.order, |i| {
        push_line(&mut buf, &mut fmt, value(i));
        if buf.len() >= (1 << 16) - 16 {
            w.write_all(&buf)?;
            buf.clear();
        }
        Ok(())
    })?;
    w.write_all(&buf)?;
    Ok(())
}

/// Write a phase image.
///
/// With [`IdScheme::Cemhyd3d`] phase ids are mapped to CEMHYD3D 3.0's numbering and a
/// phase CEMHYD3D does not know is an error.
///
/// ```
/// use cempack::io::vcctl::{write_img, WriteOptions};
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([2, 2, 2], 1.0));
/// for i in 0..4 { img.voxels[i] = 1; }
/// img.voxels[7] = 7;
/// let mut out = Vec::new();
/// write_img(&mut out, &img, WriteOptions::default()).unwrap();
/// assert!(String::from_utf8(out).unwrap().ends_with("1.00\n1\n1\n1\n1\n0\n0\n0\n7\n"));
/// ```
pub fn write_img<W: Write>(w: &mut W, img: &PhaseImage, opts: WriteOptions) -> Result<()> {
    if opts.ids == IdScheme::Cemhyd3d {
        let mut map = [None; 256];
        for (id, slot) in map.iter_mut().enumerate() {
            *slot = phase::to_cemhyd3d(id as u8);
        }
        let counts = img.counts();
        for (id, &n) in counts.iter().enumerate() {
            if n > 0 && map[id].is_none() {
                return Err(Error::invalid(
                    "ids",
                    format!(
                        "phase {} ({}) has no CEMHYD3D 3.0 id; {n} voxels hold it",
                        id,
                        phase::name(id as u8)
                    ),
                ));
            }
        }
        return write_values(w, &img.lattice, opts, |i| {
            map[img.voxels[i] as usize].unwrap_or(0) as u32
        });
    }
    write_values(w, &img.lattice, opts, |i| img.voxels[i] as u32)
}

/// Write a particle image (ids as stored; for CEMHYD3D renumber first with
/// [`cemhyd3d_particle_ids`]).
///
/// ```
/// use cempack::io::vcctl::{write_pimg, WriteOptions};
/// let mut p = cempack::ParticleImage::empty(cempack::Lattice::periodic([1, 1, 2], 1.0));
/// p.ids[1] = 2;
/// let mut out = Vec::new();
/// write_pimg(&mut out, &p, WriteOptions::default()).unwrap();
/// assert!(String::from_utf8(out).unwrap().ends_with("Image_Resolution: 1.00\n0\n2\n"));
/// ```
pub fn write_pimg<W: Write>(w: &mut W, pimg: &ParticleImage, opts: WriteOptions) -> Result<()> {
    write_values(w, &pimg.lattice, opts, |i| pimg.ids[i])
}

/// Renumber a particle image for CEMHYD3D 3.0: one-voxel fines (where `is_fine(id)`)
/// become 0, multi-voxel particles are numbered from 100 in order of their current id.
/// Fails when the largest id would exceed 32,767 (CEMHYD3D keeps ids in 16 bits).
///
/// ```
/// let mut p = cempack::ParticleImage::empty(cempack::Lattice::periodic([1, 1, 3], 1.0));
/// p.ids = vec![2, 3, 0];
/// let q = cempack::io::vcctl::cemhyd3d_particle_ids(&p, |id| id == 3).unwrap();
/// assert_eq!(q.ids, vec![100, 0, 0]);
/// ```
pub fn cemhyd3d_particle_ids(
    pimg: &ParticleImage,
    is_fine: impl Fn(u32) -> bool,
) -> Result<ParticleImage> {
    let max = pimg.max_id() as usize;
    let mut map = vec![0u32; max + 1];
    let mut next = 100u32;
    let mut present = vec![false; max + 1];
    for &id in &pimg.ids {
        present[id as usize] = true;
    }
    for id in 1..=max {
        if present[id] && !is_fine(id as u32) {
            map[id] = next;
            next += 1;
        }
    }
    if next - 1 > 32_767 {
        return Err(Error::invalid(
            "ids",
            format!(
                "{} multi-voxel particles need ids up to {}; CEMHYD3D 3.0 keeps particle ids in 16 bits (at most 32,767)",
                next - 100,
                next - 1
            ),
        ));
    }
    Ok(ParticleImage {
        lattice: pimg.lattice,
        ids: pimg.ids.iter().map(|&id| map[id as usize]).collect(),
    })
}

/// A whitespace tokenizer over bytes that tracks 1-based line numbers.
struct Tokens<'a> {
    bytes: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> Tokens<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        Tokens {
            bytes,
            pos: 0,
            line: 1,
        }
    }

    fn skip_ws(&mut self) {
        while let Some(&b) = self.bytes.get(self.pos) {
            match b {
                b'\n' => self.line += 1,
                b' ' | b'\t' | b'\r' => {}
                _ => break,
            }
            self.pos += 1;
        }
    }

    fn next(&mut self) -> Option<(&'a str, usize)> {
        self.skip_ws();
        let start = self.pos;
        while let Some(&b) = self.bytes.get(self.pos) {
            if b.is_ascii_whitespace() {
                break;
            }
            self.pos += 1;
        }
        if start == self.pos {
            return None;
        }
        Some((
            std::str::from_utf8(&self.bytes[start..self.pos]).unwrap_or("\u{fffd}"),
            self.line,
        ))
    }

    fn peek(&mut self) -> Option<&'a str> {
        let (pos, line) = (self.pos, self.line);
        let t = self.next().map(|t| t.0);
        self.pos = pos;
        self.line = line;
        t
    }

    /// Next unsigned integer: fast path without building a str.
    #[inline]
    fn next_u32(&mut self) -> Option<std::result::Result<u32, (usize, String)>> {
        self.skip_ws();
        let start = self.pos;
        let mut v: u64 = 0;
        while let Some(&b) = self.bytes.get(self.pos) {
            if b.is_ascii_digit() {
                v = v * 10 + (b - b'0') as u64;
                if v > u32::MAX as u64 {
                    v = u64::MAX / 20;
                }
                self.pos += 1;
            } else {
                break;
            }
        }
        let bad = self
            .bytes
            .get(self.pos)
            .is_some_and(|b| !b.is_ascii_whitespace());
        if start == self.pos && !bad {
            return None;
        }
        if bad || v > u32::MAX as u64 {
            let mut end = self.pos;
            while self
                .bytes
                .get(end)
                .is_some_and(|b| !b.is_ascii_whitespace())
            {
                end += 1;
            }
            let tok = String::from_utf8_lossy(&self.bytes[start..end]).into_owned();
            self.pos = end;
            return Some(Err((self.line, tok)));
        }
        Some(Ok(v as u32))
    }
}

fn parse_header(t: &mut Tokens) -> Result<ImgHeader> {
    let first = t.peek();
    let thames = first == Some("#THAMES:");
    if first != Some("Version:") && !thames {
        return Ok(ImgHeader {
            kind: HeaderKind::Headerless,
            version: "2.0".into(),
            dims: [100, 100, 100],
            resolution_um: 1.0,
        });
    }
    let keyword = |t: &mut Tokens, want: &[&str]| -> Result<(String, String, usize)> {
        let (mut k, mut line) = t.next().ok_or_else(|| {
            Error::parse(
                t.line,
                "header",
                format!("expected {} but the file ended", want[0]),
            )
        })?;
        if thames {
            if k != "#THAMES:" {
                return Err(Error::parse(
                    line,
                    "header",
                    format!("expected `#THAMES:` but found `{k}`"),
                ));
            }
            (k, line) = t.next().ok_or_else(|| {
                Error::parse(t.line, "header", "the file ended inside the header")
            })?;
        }
        if !want.contains(&k) {
            return Err(Error::parse(
                line,
                "header",
                format!("expected `{}` but found `{k}`", want.join("` or `")),
            ));
        }
        let (v, vline) = t
            .next()
            .ok_or_else(|| Error::parse(line, k.trim_end_matches(':'), "missing value"))?;
        Ok((k.to_string(), v.to_string(), vline))
    };
    let size = |name: &str, v: &str, line: usize| -> Result<usize> {
        match v.parse::<usize>() {
            Ok(n) if n > 0 => Ok(n),
            _ => Err(Error::parse(
                line,
                name,
                format!("`{v}` is not a positive integer"),
            )),
        }
    };
    let res = |v: &str, line: usize| -> Result<f64> {
        match v.parse::<f64>() {
            Ok(r) if r.is_finite() && r > 0.0 => Ok(r),
            _ => Err(Error::parse(
                line,
                "Image_Resolution",
                format!("`{v}` is not a positive number"),
            )),
        }
    };
    let (_, version, _) = keyword(t, &["Version:"])?;
    let (k, v, line) = keyword(t, &["X_Size:", "Image_Size:"])?;
    if k == "Image_Size:" {
        let n = size("Image_Size", &v, line)?;
        let mut resolution_um = 1.0;
        if t.peek() == Some("Image_Resolution:") {
            let (_, v, line) = keyword(t, &["Image_Resolution:"])?;
            resolution_um = res(&v, line)?;
        }
        return Ok(ImgHeader {
            kind: HeaderKind::ImageSize,
            version,
            dims: [n; 3],
            resolution_um,
        });
    }
    let nx = size("X_Size", &v, line)?;
    let (_, v, line) = keyword(t, &["Y_Size:"])?;
    let ny = size("Y_Size", &v, line)?;
    let (_, v, line) = keyword(t, &["Z_Size:"])?;
    let nz = size("Z_Size", &v, line)?;
    let (_, v, line) = keyword(t, &["Image_Resolution:"])?;
    let resolution_um = res(&v, line)?;
    Ok(ImgHeader {
        kind: if thames {
            HeaderKind::Thames
        } else {
            HeaderKind::V7
        },
        version,
        dims: [nx, ny, nz],
        resolution_um,
    })
}

fn read_values<R: Read, T: Copy + Default>(
    mut r: R,
    order: Option<VoxelOrder>,
    max: u32,
    what: &str,
    cast: impl Fn(u32) -> T,
) -> Result<(ImgHeader, Lattice, Vec<T>)> {
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes)?;
    let mut t = Tokens::new(&bytes);
    if t.peek().is_none() {
        return Err(Error::parse(0, "header", "the file is empty"));
    }
    let header = parse_header(&mut t)?;
    let lattice = Lattice::periodic(header.dims, header.resolution_um);
    let n = lattice.len();
    let order = order.unwrap_or(header.default_order());
    let mut values = vec![T::default(); n];
    let mut k = 0usize;
    let mut err = None;
    let _ = for_each_index(&lattice, order, |i| {
        match t.next_u32() {
            Some(Ok(v)) if v <= max => values[i] = cast(v),
            Some(Ok(v)) => {
                err = Some(Error::parse(
                    t.line,
                    what,
                    format!("value {v} is out of range 0..={max}"),
                ));
                return Err(std::io::Error::other("stop"));
            }
            Some(Err((line, tok))) => {
                err = Some(Error::parse(
                    line,
                    what,
                    format!("`{tok}` is not a non-negative integer"),
                ));
                return Err(std::io::Error::other("stop"));
            }
            None => {
                let last_line = if bytes.last() == Some(&b'\n') {
                    t.line - 1
                } else {
                    t.line
                };
                err = Some(Error::parse(
                    last_line,
                    what,
                    format!(
                        "the header says {}x{}x{} = {n} voxels but the file ends after {k} values",
                        header.dims[0], header.dims[1], header.dims[2]
                    ),
                ));
                return Err(std::io::Error::other("stop"));
            }
        }
        k += 1;
        Ok(())
    });
    if let Some(e) = err {
        return Err(e);
    }
    if let Some((tok, line)) = t.next() {
        return Err(Error::parse(
            line,
            what,
            format!("unexpected `{tok}` after the {n} voxel values the header announces"),
        ));
    }
    Ok((header, lattice, values))
}

/// Read a phase image from any reader. `order` overrides the header's default order.
///
/// ```
/// let text = "Version: 7.0\nX_Size: 1\nY_Size: 1\nZ_Size: 2\nImage_Resolution: 1.00\n1\n0\n";
/// let (h, img) = cempack::io::vcctl::read_img(text.as_bytes(), None).unwrap();
/// assert_eq!(h.dims, [1, 1, 2]);
/// assert_eq!(img.voxels, vec![1, 0]);
/// ```
pub fn read_img<R: Read>(r: R, order: Option<VoxelOrder>) -> Result<(ImgHeader, PhaseImage)> {
    let (h, lattice, voxels) = read_values(r, order, 255, "phase id", |v| v as u8)?;
    Ok((h, PhaseImage { lattice, voxels }))
}

/// Read a particle image from any reader.
///
/// ```
/// let text = "Version: 7.0\nX_Size: 1\nY_Size: 1\nZ_Size: 2\nImage_Resolution: 1.00\n2\n0\n";
/// let (_, p) = cempack::io::vcctl::read_pimg(text.as_bytes(), None).unwrap();
/// assert_eq!(p.ids, vec![2, 0]);
/// ```
pub fn read_pimg<R: Read>(r: R, order: Option<VoxelOrder>) -> Result<(ImgHeader, ParticleImage)> {
    let (h, lattice, ids) = read_values(r, order, u32::MAX, "particle id", |v| v)?;
    Ok((h, ParticleImage { lattice, ids }))
}

/// Read only the header of an image file (for estimates before a long run).
///
/// ```no_run
/// let h = cempack::io::vcctl::read_header_file("paste.img".as_ref()).unwrap();
/// println!("{:?}", h.dims);
/// ```
pub fn read_header_file(path: &Path) -> Result<ImgHeader> {
    use std::io::Read as _;
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut head = Vec::new();
    f.take(4096)
        .read_to_end(&mut head)
        .map_err(|e| Error::io(path, e))?;
    let mut t = Tokens::new(&head);
    if t.peek().is_none() {
        return Err(Error::parse(0, "header", "the file is empty").in_file(path));
    }
    parse_header(&mut t).map_err(|e| e.in_file(path))
}

/// Read a phase image file; errors name the file.
///
/// ```no_run
/// let (_h, img) = cempack::io::vcctl::read_img_file("paste.img".as_ref(), None).unwrap();
/// ```
pub fn read_img_file(path: &Path, order: Option<VoxelOrder>) -> Result<(ImgHeader, PhaseImage)> {
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    read_img(f, order).map_err(|e| e.in_file(path))
}

/// Read a particle image file and check it against its phase image's size.
///
/// ```no_run
/// let (_h, p) = cempack::io::vcctl::read_pimg_file("paste.pimg".as_ref(), None).unwrap();
/// ```
pub fn read_pimg_file(
    path: &Path,
    order: Option<VoxelOrder>,
) -> Result<(ImgHeader, ParticleImage)> {
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    read_pimg(f, order).map_err(|e| e.in_file(path))
}

/// Check that a `.pimg` has the same size as its `.img` (the one check disrealnew makes).
///
/// ```
/// let a = cempack::Lattice::periodic([2, 2, 2], 1.0);
/// let b = cempack::Lattice::periodic([2, 2, 3], 1.0);
/// assert!(cempack::io::vcctl::check_pair("a.pimg".as_ref(), &a, &b).is_err());
/// ```
pub fn check_pair(pimg_path: &Path, img: &Lattice, pimg: &Lattice) -> Result<()> {
    if img.dims != pimg.dims {
        return Err(Error::Parse {
            path: pimg_path.to_path_buf(),
            line: 2,
            field: "X_Size/Y_Size/Z_Size".into(),
            message: format!(
                "the particle image is {}x{}x{} but its phase image is {}x{}x{}",
                pimg.dims[0], pimg.dims[1], pimg.dims[2], img.dims[0], img.dims[1], img.dims[2]
            ),
        });
    }
    Ok(())
}
