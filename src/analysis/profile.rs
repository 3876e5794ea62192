//! Porosity along an axis and the wall-effect (ITZ) thickness.
//!
//! The profile is the pore fraction of each slice normal to the axis. The bulk porosity
//! is the mean over the central half of the axis (slices from 1/4 to 3/4). The
//! wall-effect thickness at a wall is the distance from the wall, in voxels, to the
//! first slice whose porosity, averaged over a window of `window` slices centred on it,
//! lies within `margin` of the bulk value: the layer over which the porosity exceeds the
//! bulk by more than the margin.

use crate::image::PhaseImage;
use serde::{Deserialize, Serialize};

/// The porosity of every slice normal to `axis` (0 = x, 1 = y, 2 = z).
///
/// ```
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([2, 2, 4], 1.0));
/// for x in 0..2 { for y in 0..2 { img.voxels[img.lattice.index(x, y, 0)] = 1; } }
/// assert_eq!(cempack::analysis::profile::porosity_profile(&img, 2), vec![0.0, 1.0, 1.0, 1.0]);
/// ```
pub fn porosity_profile(img: &PhaseImage, axis: usize) -> Vec<f64> {
    let d = img.lattice.dims;
    let mut pore = vec![0u64; d[axis]];
    for (i, &v) in img.voxels.iter().enumerate() {
        if v == 0 {
            pore[img.lattice.coords(i)[axis]] += 1;
        }
    }
    let per_slice = (img.lattice.len() / d[axis].max(1)) as f64;
    pore.into_iter().map(|p| p as f64 / per_slice).collect()
}

/// The wall effect at both ends of one axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WallEffect {
    /// Axis (0 = x, 1 = y, 2 = z).
    pub axis: usize,
    /// Mean porosity of the central half.
    pub bulk_porosity: f64,
    /// Margin above the bulk porosity that counts as wall effect.
    pub margin: f64,
    /// Smoothing window in slices.
    pub window: usize,
    /// Thickness at the low end (slice 0), in voxels; `None` when the porosity never
    /// comes within the margin before the middle.
    pub thickness_low: Option<usize>,
    /// Thickness at the high end, in voxels.
    pub thickness_high: Option<usize>,
    /// Micrometres per voxel, to convert.
    pub resolution_um: f64,
}

/// Wall-effect thickness from a porosity profile.
///
/// ```
/// let mut p = vec![0.9, 0.7, 0.5];
/// p.extend(std::iter::repeat(0.4).take(20));
/// let w = cempack::analysis::profile::wall_effect(&p, 2, 0.02, 1, 1.0);
/// assert_eq!(w.thickness_low, Some(3));
/// assert_eq!(w.thickness_high, Some(0));
/// ```
pub fn wall_effect(
    profile: &[f64],
    axis: usize,
    margin: f64,
    window: usize,
    resolution_um: f64,
) -> WallEffect {
    let n = profile.len();
    let (a, b) = (n / 4, (3 * n / 4).max(n / 4 + 1).min(n));
    let bulk = if b > a {
        profile[a..b].iter().sum::<f64>() / (b - a) as f64
    } else {
        f64::NAN
    };
    let w = window.max(1);
    let smooth = |i: usize| {
        let lo = i.saturating_sub(w / 2);
        let hi = (i + w - w / 2).min(n);
        profile[lo..hi].iter().sum::<f64>() / (hi - lo) as f64
    };
    let low = (0..n / 2).find(|&i| smooth(i) <= bulk + margin);
    let high = (0..n / 2).find(|&k| smooth(n - 1 - k) <= bulk + margin);
    WallEffect {
        axis,
        bulk_porosity: bulk,
        margin,
        window: w,
        thickness_low: low,
        thickness_high: high,
        resolution_um,
    }
}
