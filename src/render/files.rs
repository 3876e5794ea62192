//! The pictures of an image file (`cempack render`): its slices, its solid-fraction
//! profile and, with a particle image and a PSD, requested vs achieved PSD.

use super::{slice, svg};
use crate::error::{Error, Result};
use crate::image::{ParticleImage, PhaseImage};
use crate::io::vcctl;
use crate::psd::Psd;
use std::path::{Path, PathBuf};

/// Achieved PSD of a particle image: `(volume-equivalent diameter um, volume fraction)`
/// per particle, summed per 1-voxel diameter class.
///
/// ```
/// let mut p = cempack::ParticleImage::empty(cempack::Lattice::periodic([4, 4, 4], 1.0));
/// p.ids[0] = 1;
/// assert_eq!(cempack::render::achieved_psd(&p), vec![(1.0, 1.0)]);
/// ```
pub fn achieved_psd(pimg: &ParticleImage) -> Vec<(f64, f64)> {
    let max = pimg.max_id() as usize;
    let mut size = vec![0u64; max + 1];
    for &id in &pimg.ids {
        if id != 0 {
            size[id as usize] += 1;
        }
    }
    let res = pimg.lattice.resolution_um;
    let mut classes: std::collections::BTreeMap<u64, f64> = Default::default();
    for &v in size.iter().filter(|&&v| v > 0) {
        let d = (6.0 * v as f64 / std::f64::consts::PI).cbrt() * res;
        *classes.entry(d.round().max(1.0) as u64).or_default() += v as f64;
    }
    classes.into_iter().map(|(d, v)| (d as f64, v)).collect()
}

/// An image read for drawing, with what to draw of it.
#[derive(Debug, Clone)]
pub struct Pictures {
    /// The file stem of the pictures (`image` for a path without one).
    pub name: String,
    /// The image.
    pub image: PhaseImage,
    /// The slices to draw.
    pub slices: Vec<slice::Slice>,
    /// Pixels per voxel edge.
    pub scale: usize,
    /// The particle image, if one was given.
    pub pimg: Option<ParticleImage>,
}

impl Pictures {
    /// Read the image at `image` and check what to draw: `slices` as `xy:K`, `xz:K` or
    /// `yz:K` (empty: the three centre slices), `scale` pixels per voxel (1 to 64), and
    /// the particle image `pimg`, which must match the image.
    pub fn load(
        image: &Path,
        slices: &[String],
        scale: usize,
        pimg: Option<&Path>,
    ) -> Result<Pictures> {
        let (_, img) = vcctl::read_img_file(image, None)?;
        let dims = img.lattice.dims;
        let slices = if slices.is_empty() {
            slice::Slice::centres(dims)
        } else {
            slices
                .iter()
                .map(|s| slice::Slice::parse(s, dims))
                .collect::<Result<Vec<_>>>()?
        };
        if scale == 0 || scale > 64 {
            return Err(Error::invalid(
                format!("--scale {scale}"),
                "use 1 to 64 pixels per voxel",
            ));
        }
        let pimg = match pimg {
            Some(p) => {
                let (_, pi) = vcctl::read_pimg_file(p, None)?;
                vcctl::check_pair(p, &img.lattice, &pi.lattice)?;
                Some(pi)
            }
            None => None,
        };
        let name = image
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "image".into());
        Ok(Pictures {
            name,
            image: img,
            slices,
            scale,
            pimg,
        })
    }

    /// Write the pictures into the folder `dir` (which must exist): see
    /// [`super::write_pictures`], and with `psd` and a particle image
    /// `<name>-psd.svg`, requested vs achieved PSD. Returns the files written.
    pub fn write(&self, dir: &Path, psd: Option<&Psd>) -> Result<Vec<PathBuf>> {
        let mut written =
            super::write_pictures(&self.image, dir, &self.name, &self.slices, self.scale)?;
        if let (Some(psd), Some(pi)) = (psd, &self.pimg) {
            let p = dir.join(format!("{}-psd.svg", self.name));
            super::write_svg(&p, &svg::psd_plot(&psd.points, &achieved_psd(pi)))?;
            written.push(p);
        }
        Ok(written)
    }
}
