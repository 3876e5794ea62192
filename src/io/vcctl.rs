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
    /// one-voxel fines, multi-voxel particles from 100 (see `cemhyd3d_particle_ids`); a
    /// phase with no CEMHYD3D 3.0 id (fly ash, K2SO4, Na2SO4, free lime) is an error.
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
/// phase with no native CEMHYD3D 3.0 id is an error naming the phase
/// ([`phase::cemhyd3d_refusal`]).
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
        check_cemhyd3d_phases(img)?;
        let mut map = [0u8; 256];
        for (id, slot) in map.iter_mut().enumerate() {
            *slot = phase::to_cemhyd3d(id as u8).unwrap_or(0);
        }
        return write_values(w, &img.lattice, opts, |i| {
            map[img.voxels[i] as usize] as u32
        });
    }
    write_values(w, &img.lattice, opts, |i| img.voxels[i] as u32)
}

/// Check that every phase of `img` has a CEMHYD3D 3.0 id: the error names the first
/// phase that has none, its voxel count, and the phases CEMHYD3D 3.0 accepts.
///
/// ```
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([1, 1, 2], 1.0));
/// img.voxels[1] = cempack::phase::FLYASH;
/// let e = cempack::io::vcctl::check_cemhyd3d_phases(&img).unwrap_err();
/// assert!(e.to_string().contains("fly-ash (FLYASH, VCCTL id 18; 1 voxels in the image)"));
/// ```
pub fn check_cemhyd3d_phases(img: &PhaseImage) -> Result<()> {
    for (id, &n) in img.counts().iter().enumerate() {
        if n == 0 {
            continue;
        }
        if let Some(why) = phase::cemhyd3d_refusal(id as u8, Some(n)) {
            return Err(Error::invalid("ids", why));
        }
    }
    Ok(())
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
/// The largest id may exceed 32,767: [`particle_id_warning`] says what that does.
///
/// ```
/// let mut p = cempack::ParticleImage::empty(cempack::Lattice::periodic([1, 1, 3], 1.0));
/// p.ids = vec![2, 3, 0];
/// let q = cempack::io::vcctl::cemhyd3d_particle_ids(&p, |id| id == 3);
/// assert_eq!(q.ids, vec![100, 0, 0]);
/// ```
pub fn cemhyd3d_particle_ids(pimg: &ParticleImage, is_fine: impl Fn(u32) -> bool) -> ParticleImage {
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
    ParticleImage {
        lattice: pimg.lattice,
        ids: pimg.ids.iter().map(|&id| map[id as usize]).collect(),
    }
}

/// Flags by particle id: `true` for the ids that hold exactly one voxel (the one-voxel
/// fines of a particle image that has no particle list beside it).
///
/// ```
/// let mut p = cempack::ParticleImage::empty(cempack::Lattice::periodic([1, 1, 4], 1.0));
/// p.ids = vec![2, 2, 3, 0];
/// assert_eq!(cempack::io::vcctl::one_voxel_ids(&p), vec![false, false, false, true]);
/// ```
pub fn one_voxel_ids(pimg: &ParticleImage) -> Vec<bool> {
    let mut n = vec![0u32; pimg.max_id() as usize + 1];
    for &id in &pimg.ids {
        n[id as usize] = n[id as usize].saturating_add(1);
    }
    let mut flags: Vec<bool> = n.iter().map(|&c| c == 1).collect();
    flags[0] = false;
    flags
}

/// The largest particle id both `disrealnew`s hold.
pub const MAX_SHORT_ID: u32 = 32_767;

/// The warning for a particle file whose largest id, as written, is `max_written_id`:
/// `None` up to 32,767.
///
/// ```
/// use cempack::io::vcctl::particle_id_warning;
/// assert!(particle_id_warning(32_767).is_none());
/// assert!(particle_id_warning(32_768).unwrap().contains("16-bit `short`"));
/// ```
pub fn particle_id_warning(max_written_id: u32) -> Option<String> {
    (max_written_id > MAX_SHORT_ID).then(|| {
        format!(
            "the largest particle id written is {max_written_id}, above 32,767: CEMHYD3D's \
             `disrealnew` and VCCTL's own `disrealnew` read particle ids into a 16-bit \
             `short`; ids above 32,767 wrap to negative values, which keeps dissolution and \
             the set point intact but drops those particles from the per-particle hydration \
             report"
        )
    })
}

/// The warning for an image written in CEMHYD3D 3.0 form whose cement has no clinker
/// phases: voxel counts by VCCTL id (as [`PhaseImage::counts`]) with cement (id 1) and
/// no C2S, C3A or C4AF. `None` otherwise.
///
/// ```
/// let mut counts = vec![0u64; 256];
/// counts[1] = 10;
/// assert!(cempack::io::vcctl::all_c3s_warning(&counts).unwrap().contains("as C3S"));
/// counts[2] = 3;
/// assert!(cempack::io::vcctl::all_c3s_warning(&counts).is_none());
/// ```
pub fn all_c3s_warning(counts: &[u64]) -> Option<String> {
    let n = |id: phase::PhaseId| counts.get(id as usize).copied().unwrap_or(0);
    let clinker = n(phase::C2S) + n(phase::C3A) + n(phase::C4AF);
    (n(phase::C3S) > 0 && clinker == 0).then(|| {
        format!(
            "all cement is written as C3S: the image holds {} cement voxels (id 1) and no \
             C2S, C3A or C4AF, so CEMHYD3D 3.0 reads all of its cement as C3S",
            n(phase::C3S)
        )
    })
}

/// The warning for a CEMHYD3D 3.0 form written at `resolution_um` other than 1.0: the
/// headerless form does not record it.
///
/// ```
/// assert!(cempack::io::vcctl::cemhyd3d_resolution_warning(1.0).is_none());
/// assert!(cempack::io::vcctl::cemhyd3d_resolution_warning(0.5).unwrap().contains("0.50 um"));
/// ```
pub fn cemhyd3d_resolution_warning(resolution_um: f64) -> Option<String> {
    (format!("{resolution_um:4.2}") != "1.00").then(|| {
        format!(
            "the image is at {resolution_um:.2} um per voxel, but the CEMHYD3D 3.0 form has no \
             header to record it (cempack reads a headerless file as 1.00 um per voxel)"
        )
    })
}

/// A CEMHYD3D 3.0 image and particle file (phase ids as read, headerless) in VCCTL 7.0
/// form: phase ids mapped back ([`phase::from_cemhyd3d`]), particles renumbered from 2
/// in the order of their CEMHYD3D ids, then every solid voxel of id 0 (a one-voxel fine
/// in CEMHYD3D form) its own id, in the order of the voxels' linear index (z fastest).
/// An id with no VCCTL phase is an error (`Error::Parse` on line 0; name the file with
/// [`Error::in_file`]).
///
/// ```
/// let l = cempack::Lattice::periodic([1, 1, 4], 1.0);
/// let img = cempack::PhaseImage { lattice: l, voxels: vec![5, 1, 1, 0] };
/// let pimg = cempack::ParticleImage { lattice: l, ids: vec![0, 100, 100, 0] };
/// let (v, p) = cempack::io::vcctl::from_cemhyd3d_form(&img, &pimg).unwrap();
/// assert_eq!(v.voxels, vec![7, 1, 1, 0]);
/// assert_eq!(p.ids, vec![3, 2, 2, 0]);
/// ```
pub fn from_cemhyd3d_form(
    img: &PhaseImage,
    pimg: &ParticleImage,
) -> Result<(PhaseImage, ParticleImage)> {
    let counts = img.counts();
    let mut map = [0u8; 256];
    for (id, &n) in counts.iter().enumerate() {
        if n == 0 {
            continue;
        }
        map[id] = phase::from_cemhyd3d(id as u8).ok_or_else(|| {
            Error::parse(
                0,
                "phase id",
                format!(
                    "{id} is not a CEMHYD3D 3.0 id cempack maps to a VCCTL phase ({n} voxels hold it); \
                     the ids it maps are those of {}",
                    phase::cemhyd3d_accepted()
                ),
            )
        })?;
    }
    let voxels: Vec<u8> = img.voxels.iter().map(|&v| map[v as usize]).collect();
    let max = pimg.max_id() as usize;
    let mut present = vec![false; max + 1];
    for &id in &pimg.ids {
        present[id as usize] = true;
    }
    let mut renumber = vec![0u32; max + 1];
    let mut next = 2u32;
    for id in 1..=max {
        if present[id] {
            renumber[id] = next;
            next += 1;
        }
    }
    let ids = pimg
        .ids
        .iter()
        .zip(&voxels)
        .map(|(&id, &v)| {
            if id != 0 {
                renumber[id as usize]
            } else if v != phase::POROSITY {
                next += 1;
                next - 1
            } else {
                0
            }
        })
        .collect();
    Ok((
        PhaseImage {
            lattice: img.lattice,
            voxels,
        },
        ParticleImage {
            lattice: pimg.lattice,
            ids,
        },
    ))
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
    super::text::check_text(&bytes, true)?;
    let mut t = Tokens::new(&bytes);
    if t.peek().is_none() {
        return Err(Error::parse(0, "header", "the file is empty"));
    }
    let header = parse_header(&mut t)?;
    let n = checked_header_voxels(&header, t.line)?;
    // Every value takes at least one digit and one separator: a header that announces
    // more voxels than the rest of the file can hold is refused before allocating.
    let room = (bytes.len() - t.pos).div_ceil(2);
    if header.kind == HeaderKind::Headerless {
        let found = count_tokens(&bytes[t.pos..]);
        if found != n {
            return Err(Error::parse(
                0,
                what,
                format!(
                    "the file has no header (no `Version:` line) and holds {found} values; a \
                     headerless CEMHYD3D image holds 100x100x100 = {n}: add a VCCTL 7.0 header \
                     (formats/vcctl-img.md) for any other size"
                ),
            ));
        }
    } else if n > room {
        return Err(Error::parse(
            t.line,
            what,
            format!(
                "the header says {}x{}x{} = {n} voxels but the {} bytes after it hold at most \
                 {room} values",
                header.dims[0],
                header.dims[1],
                header.dims[2],
                bytes.len() - t.pos
            ),
        ));
    }
    let lattice = Lattice::periodic(header.dims, header.resolution_um);
    let max = max.min(max_value(what, n));
    let order = order.unwrap_or(header.default_order());
    let mut values = vec![T::default(); n];
    let mut k = 0usize;
    let mut err = None;
    let _ = for_each_index(&lattice, order, |i| {
        match t.next_u32() {
            Some(Ok(v)) if v <= max => values[i] = cast(v),
            Some(Ok(v)) => {
                let message = if what == "particle id" {
                    format!(
                        "{v} is above the largest id {max} that a {}x{}x{} image may hold (its \
                         voxel count or 2^24, whichever is larger, plus 100): renumber the \
                         particles from 2",
                        header.dims[0], header.dims[1], header.dims[2]
                    )
                } else {
                    format!("value {v} is out of range 0..={max}")
                };
                err = Some(Error::parse(t.line, what, message));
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

/// The voxel count a header announces, checked against [`crate::lattice::MAX_VOXELS`].
fn checked_header_voxels(header: &ImgHeader, line: usize) -> Result<usize> {
    crate::lattice::checked_voxels(header.dims, "header").map_err(|e| {
        let message = match e {
            Error::Invalid { message, .. } => message,
            other => other.to_string(),
        };
        Error::parse(
            line.saturating_sub(1).max(1),
            "X_Size/Y_Size/Z_Size",
            message,
        )
    })
}

/// The largest particle id a `.pimg` of `voxels` voxels may hold: the voxel count or
/// 2^24 (16,777,216), whichever is larger, plus 100 (CEMHYD3D numbers particles from
/// 100; a cropped image keeps its ids). Ids index per-particle tables, so they are
/// bounded by the image, not by `u32`.
///
/// ```
/// assert_eq!(cempack::io::vcctl::max_particle_id(1000), 16_777_316);
/// assert_eq!(cempack::io::vcctl::max_particle_id(100_000_000), 100_000_100);
/// ```
pub fn max_particle_id(voxels: usize) -> u32 {
    (voxels.max(1 << 24) + 100).min(u32::MAX as usize) as u32
}

fn max_value(what: &str, voxels: usize) -> u32 {
    if what == "particle id" {
        max_particle_id(voxels)
    } else {
        u32::MAX
    }
}

/// Whitespace-separated tokens in `bytes`.
fn count_tokens(bytes: &[u8]) -> usize {
    bytes
        .split(|b| b.is_ascii_whitespace())
        .filter(|t| !t.is_empty())
        .count()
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
    super::text::check_text(&head, true).map_err(|e| e.in_file(path))?;
    let h = parse_header(&mut t).map_err(|e| e.in_file(path))?;
    checked_header_voxels(&h, t.line).map_err(|e| e.in_file(path))?;
    Ok(h)
}

/// Read a phase image file; errors name the file.
///
/// ```no_run
/// let (_h, img) = cempack::io::vcctl::read_img_file("paste.img".as_ref(), None).unwrap();
/// ```
pub fn read_img_file(path: &Path, order: Option<VoxelOrder>) -> Result<(ImgHeader, PhaseImage)> {
    crate::io::output_set::check_not_pending(path)?;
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
    crate::io::output_set::check_not_pending(path)?;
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
