//! Slices of a phase image as RGB rasters with a legend strip, and PNG files (spec:
//! `formats/colours.md`).
//!
//! A slice `xy:K` is the plane z = K drawn with x to the right and y **upward**; `xz:K`
//! is y = K with x to the right and z upward; `yz:K` is x = K with y to the right and
//! z upward (so z = 0, the bottom wall of a packing domain, is at the bottom). Each
//! voxel becomes `scale x scale` pixels coloured by [`super::colours`]. Below the
//! slice a legend strip lists every phase present in the **whole image** (ascending
//! id): a swatch and the VCCTL name in a built-in 5x7 font. PNG files are 8-bit RGB,
//! written with the `png` crate (default compression), so the same image gives the
//! same bytes.

use super::colours::colour;
use super::font;
use crate::error::{Error, Result};
use crate::image::PhaseImage;
use std::io::Write;

/// The three slice orientations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plane {
    /// Normal to z.
    Xy,
    /// Normal to y.
    Xz,
    /// Normal to x.
    Yz,
}

impl Plane {
    /// The axis normal to the plane (0 = x, 1 = y, 2 = z).
    ///
    /// ```
    /// assert_eq!(cempack::render::slice::Plane::Xz.normal(), 1);
    /// ```
    pub fn normal(self) -> usize {
        match self {
            Plane::Xy => 2,
            Plane::Xz => 1,
            Plane::Yz => 0,
        }
    }

    /// `xy`, `xz` or `yz`.
    ///
    /// ```
    /// assert_eq!(cempack::render::slice::Plane::Yz.name(), "yz");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Plane::Xy => "xy",
            Plane::Xz => "xz",
            Plane::Yz => "yz",
        }
    }

    /// (horizontal axis, vertical axis).
    fn axes(self) -> (usize, usize) {
        match self {
            Plane::Xy => (0, 1),
            Plane::Xz => (0, 2),
            Plane::Yz => (1, 2),
        }
    }
}

/// One slice: a plane and the index along its normal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slice {
    /// Orientation.
    pub plane: Plane,
    /// Voxel index along the normal axis.
    pub index: usize,
}

impl Slice {
    /// The slice through the centre of the box (index `n / 2`).
    ///
    /// ```
    /// use cempack::render::slice::{Plane, Slice};
    /// assert_eq!(Slice::centre(Plane::Xy, [10, 10, 7]).index, 3);
    /// ```
    pub fn centre(plane: Plane, dims: [usize; 3]) -> Self {
        Slice {
            plane,
            index: dims[plane.normal()] / 2,
        }
    }

    /// The three centre slices xy, xz, yz.
    ///
    /// ```
    /// assert_eq!(cempack::render::slice::Slice::centres([4, 4, 4]).len(), 3);
    /// ```
    pub fn centres(dims: [usize; 3]) -> Vec<Self> {
        [Plane::Xy, Plane::Xz, Plane::Yz]
            .into_iter()
            .map(|p| Slice::centre(p, dims))
            .collect()
    }

    /// Parse `xy:50`, `xz:0`, `yz` (centre) for a box of `dims`.
    ///
    /// ```
    /// use cempack::render::slice::{Plane, Slice};
    /// assert_eq!(Slice::parse("xz:5", [10, 10, 10]).unwrap(), Slice { plane: Plane::Xz, index: 5 });
    /// assert_eq!(Slice::parse("yz", [10, 10, 10]).unwrap().index, 5);
    /// assert!(Slice::parse("xy:10", [10, 10, 10]).is_err());
    /// ```
    pub fn parse(s: &str, dims: [usize; 3]) -> Result<Self> {
        let (p, k) = match s.split_once(':') {
            Some((p, k)) => (p, Some(k)),
            None => (s, None),
        };
        let plane = match p.trim().to_ascii_lowercase().as_str() {
            "xy" => Plane::Xy,
            "xz" => Plane::Xz,
            "yz" => Plane::Yz,
            other => {
                return Err(Error::invalid(
                    "slice",
                    format!("`{other}` is not xy, xz or yz (expected e.g. xy:50)"),
                ))
            }
        };
        let n = dims[plane.normal()];
        let index = match k {
            None => n / 2,
            Some(k) => k.trim().parse::<usize>().map_err(|_| {
                Error::invalid("slice", format!("`{k}` in `{s}` is not a voxel index"))
            })?,
        };
        if index >= n {
            return Err(Error::invalid(
                "slice",
                format!("index {index} in `{s}` is outside 0..{n}"),
            ));
        }
        Ok(Slice { plane, index })
    }

    /// A file-name tag such as `xy-50`.
    ///
    /// ```
    /// use cempack::render::slice::{Plane, Slice};
    /// assert_eq!(Slice { plane: Plane::Xy, index: 50 }.tag(), "xy-50");
    /// ```
    pub fn tag(&self) -> String {
        format!("{}-{}", self.plane.name(), self.index)
    }
}

/// An RGB raster.
#[derive(Debug, Clone, PartialEq)]
pub struct Raster {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height * 3` bytes, rows top to bottom.
    pub rgb: Vec<u8>,
}

const LEGEND_BG: [u8; 3] = [255, 255, 255];
const LEGEND_FG: [u8; 3] = [0, 0, 0];

/// Draw a slice with its legend strip.
///
/// ```
/// use cempack::render::slice::{render, Slice};
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([4, 4, 4], 1.0));
/// img.voxels[img.lattice.index(0, 0, 2)] = 1;
/// let r = render(&img, Slice::parse("xy:2", [4, 4, 4]).unwrap(), 2);
/// assert!(r.width >= 8 && r.height > 8); // the legend strip is below the slice
/// // voxel (0,0) is the bottom-left 2x2 block of the slice: C3S brown
/// let row = 7; // last row of the slice area
/// assert_eq!(&r.rgb[3 * (row * r.width)..3 * (row * r.width) + 3], &[178, 86, 46]);
/// ```
pub fn render(img: &PhaseImage, slice: Slice, scale: usize) -> Raster {
    let scale = scale.max(1);
    let dims = img.lattice.dims;
    let (ha, va) = slice.plane.axes();
    let (sw, sh) = (dims[ha] * scale, dims[va] * scale);
    let counts = img.counts();
    let present: Vec<u8> = (0..=255u8).filter(|&p| counts[p as usize] > 0).collect();
    // Legend layout: entries of swatch + name, wrapped to the slice width (at least
    // wide enough for the longest entry).
    let ts = if sw >= 200 { 2 } else { 1 };
    let line_h = (font::HEIGHT + 3) * ts;
    let entries: Vec<(u8, String)> = present
        .iter()
        .map(|&p| (p, crate::phase::name(p)))
        .collect();
    let entry_w = |name: &str| (font::HEIGHT + 2 + name.len() * font::ADVANCE + 4) * ts;
    let width = sw.max(entries.iter().map(|e| entry_w(&e.1)).max().unwrap_or(0) + 2 * ts);
    let mut lines = 1;
    let mut x = ts;
    for e in &entries {
        let w = entry_w(&e.1);
        if x + w > width && x > ts {
            lines += 1;
            x = ts;
        }
        x += w;
    }
    let legend_h = lines * line_h + 2 * ts;
    let height = sh + legend_h;
    let mut rgb = vec![0u8; width * height * 3];
    for px in rgb.chunks_exact_mut(3) {
        px.copy_from_slice(&LEGEND_BG);
    }
    for v in 0..dims[va] {
        for h in 0..dims[ha] {
            let mut c = [0usize; 3];
            c[ha] = h;
            c[va] = v;
            c[slice.plane.normal()] = slice.index;
            let col = colour(img.voxels[img.lattice.index(c[0], c[1], c[2])]);
            let top = (dims[va] - 1 - v) * scale;
            for dy in 0..scale {
                let row = top + dy;
                for dx in 0..scale {
                    let o = 3 * (row * width + h * scale + dx);
                    rgb[o..o + 3].copy_from_slice(&col);
                }
            }
        }
    }
    let mut x = ts;
    let mut y = sh + ts;
    for (p, name) in &entries {
        let w = entry_w(name);
        if x + w > width && x > ts {
            x = ts;
            y += line_h;
        }
        let sq = font::HEIGHT * ts;
        let col = colour(*p);
        for dy in 0..sq {
            for dx in 0..sq {
                let (px, py) = (x + dx, y + ts + dy);
                let o = 3 * (py * width + px);
                // a black frame around the swatch
                let edge = dx == 0 || dy == 0 || dx == sq - 1 || dy == sq - 1;
                rgb[o..o + 3].copy_from_slice(if edge { &LEGEND_FG } else { &col });
            }
        }
        font::draw(
            &mut rgb,
            width,
            x + sq + 2 * ts,
            y + ts,
            name,
            ts,
            LEGEND_FG,
        );
        x += w;
    }
    Raster { width, height, rgb }
}

/// Encode a raster as an 8-bit RGB PNG.
///
/// ```
/// let r = cempack::render::slice::Raster { width: 1, height: 1, rgb: vec![255, 0, 0] };
/// let mut out = Vec::new();
/// cempack::render::slice::write_png(&mut out, &r).unwrap();
/// assert_eq!(&out[1..4], b"PNG");
/// ```
pub fn write_png<W: Write>(w: W, r: &Raster) -> Result<()> {
    let mut enc = png::Encoder::new(w, r.width as u32, r.height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc
        .write_header()
        .map_err(|e| Error::invalid("png", e.to_string()))?;
    wr.write_image_data(&r.rgb)
        .map_err(|e| Error::invalid("png", e.to_string()))?;
    wr.finish()
        .map_err(|e| Error::invalid("png", e.to_string()))?;
    Ok(())
}
