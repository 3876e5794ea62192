//! Representative elementary volume by the paper's chi-square criterion (Eq. 9).
//!
//! For each cube edge `L`, `n = 8` sub-samples are taken: the 8 cubes anchored at the
//! corners of the analysed region (offset 0 or `N - L` on each axis), so they are spread
//! over the whole region and need no randomness. With their porosities `p_i` and mean
//! `<p>`, `chi^2 = sum (p_i - <p>)^2 / <p>` (Eq. 9). The REV is the smallest `L` with
//! `chi^2` below the criterion (the paper's 0.03 % = 3e-4).

use crate::image::PhaseImage;
use serde::{Deserialize, Serialize};

/// The paper's criterion: chi^2 below 0.03 %.
pub const PAPER_CRITERION: f64 = 3e-4;

/// One sub-sample size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RevRow {
    /// Cube edge in voxels.
    pub size: usize,
    /// Porosities of the 8 sub-samples.
    pub porosities: Vec<f64>,
    /// Their mean.
    pub mean: f64,
    /// Eq. 9.
    pub chi2: f64,
}

/// The REV analysis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rev {
    /// One row per size, ascending.
    pub rows: Vec<RevRow>,
    /// The criterion used.
    pub criterion: f64,
    /// Smallest size meeting it, if any.
    pub rev_size: Option<usize>,
    /// The region analysed: `[lo, hi)` per axis.
    pub region: [[usize; 2]; 3],
}

/// Porosity of the cube `[o, o+L)^3` (clipped to the image).
fn cube_porosity(img: &PhaseImage, o: [usize; 3], l: usize) -> f64 {
    let mut pore = 0u64;
    for x in o[0]..o[0] + l {
        for y in o[1]..o[1] + l {
            let base = img.lattice.index(x, y, o[2]);
            pore += img.voxels[base..base + l]
                .iter()
                .filter(|&&v| v == 0)
                .count() as u64;
        }
    }
    pore as f64 / (l * l * l) as f64
}

/// Chi-square of eight porosities (Eq. 9).
///
/// ```
/// assert_eq!(cempack::analysis::rev::chi2(&[0.5; 8]), 0.0);
/// let c = cempack::analysis::rev::chi2(&[0.4, 0.6, 0.4, 0.6, 0.4, 0.6, 0.4, 0.6]);
/// assert!((c - 8.0 * 0.01 / 0.5).abs() < 1e-12);
/// ```
pub fn chi2(p: &[f64]) -> f64 {
    let m = p.iter().sum::<f64>() / p.len() as f64;
    if m == 0.0 {
        return 0.0;
    }
    p.iter().map(|x| (x - m).powi(2) / m).sum()
}

/// REV analysis over `sizes` within `region` (`[lo, hi)` per axis).
///
/// ```
/// let img = cempack::PhaseImage::pore(cempack::Lattice::periodic([20, 20, 20], 1.0));
/// let r = cempack::analysis::rev::rev(&img, &[4, 8], [[0, 20]; 3], 3e-4);
/// assert_eq!(r.rev_size, Some(4));
/// ```
pub fn rev(img: &PhaseImage, sizes: &[usize], region: [[usize; 2]; 3], criterion: f64) -> Rev {
    let extent = (0..3)
        .map(|a| region[a][1].saturating_sub(region[a][0]))
        .min()
        .unwrap_or(0);
    let mut rows = Vec::new();
    for &l in sizes.iter().filter(|&&l| l >= 1 && l <= extent) {
        let mut ps = Vec::with_capacity(8);
        for corner in 0..8 {
            let o: [usize; 3] = std::array::from_fn(|a| {
                if corner >> a & 1 == 0 {
                    region[a][0]
                } else {
                    region[a][1] - l
                }
            });
            ps.push(cube_porosity(img, o, l));
        }
        let mean = ps.iter().sum::<f64>() / 8.0;
        rows.push(RevRow {
            size: l,
            chi2: chi2(&ps),
            mean,
            porosities: ps,
        });
    }
    let rev_size = rows.iter().find(|r| r.chi2 < criterion).map(|r| r.size);
    Rev {
        rows,
        criterion,
        rev_size,
        region,
    }
}
