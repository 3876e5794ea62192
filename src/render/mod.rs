//! Pictures of microstructures: PNG slices with a phase colour legend, and SVG plots.
//!
//! - [`colours`]: the fixed phase colour table (`formats/colours.md`);
//! - [`mod@slice`]: xy / xz / yz slices as RGB rasters and PNG files (`png` crate);
//! - [`svg`]: line plots written as plain SVG text (no fonts needed to write them):
//!   requested vs achieved PSD, solid fraction along an axis, target vs measured S(r);
//! - [`Pictures`]: the pictures of an image file (`cempack render`).

pub mod colours;
mod files;
mod font;
pub mod slice;
pub mod svg;

use crate::error::Result;
use crate::image::PhaseImage;
use std::path::{Path, PathBuf};

pub use files::{achieved_psd, Pictures};

/// Write `<dir>/<stem>-<plane>-<k>.png` for each slice (the three centre slices when
/// `slices` is empty) and `<dir>/<stem>-profile-z.svg` (solid fraction along z), all
/// atomically; returns the paths written. `dir` must exist. This is what
/// `cempack render` and `generate --render` write.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("cempack-doc-render-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let img = cempack::PhaseImage::pore(cempack::Lattice::periodic([4, 4, 4], 1.0));
/// let files = cempack::render::write_pictures(&img, &dir, "paste", &[], 2).unwrap();
/// assert_eq!(files.len(), 4);
/// assert!(files[0].ends_with("paste-xy-2.png"));
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn write_pictures(
    img: &PhaseImage,
    dir: &Path,
    stem: &str,
    slices: &[slice::Slice],
    scale: usize,
) -> Result<Vec<PathBuf>> {
    let slices = if slices.is_empty() {
        slice::Slice::centres(img.lattice.dims)
    } else {
        slices.to_vec()
    };
    let mut written = Vec::new();
    for s in &slices {
        let r = slice::render(img, *s, scale);
        let p = dir.join(format!("{stem}-{}.png", s.tag()));
        crate::io::atomic::write_file(&p, |w| slice::write_png(w, &r))?;
        written.push(p);
    }
    let prof = crate::analysis::correlation::solid_fraction_profile(img, 2);
    let p = dir.join(format!("{stem}-profile-z.svg"));
    write_svg(
        &p,
        &svg::profile_plot(&prof, img.lattice.resolution_um, "z"),
    )?;
    written.push(p);
    Ok(written)
}

/// Write an SVG document atomically.
///
/// ```
/// let p = std::env::temp_dir().join(format!("cempack-doc-svg-{}.svg", std::process::id()));
/// cempack::render::write_svg(&p, "<svg/>").unwrap();
/// assert_eq!(std::fs::read_to_string(&p).unwrap(), "<svg/>");
/// # std::fs::remove_file(&p).unwrap();
/// ```
pub fn write_svg(path: &Path, svg: &str) -> Result<()> {
    crate::io::atomic::write_file(path, |w| {
        use std::io::Write;
        w.write_all(svg.as_bytes())?;
        Ok(())
    })
}
