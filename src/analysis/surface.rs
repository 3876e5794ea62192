//! Surface area per phase, counted as voxel faces shared with pore.
//!
//! A face between a solid voxel of phase `k` and a pore voxel (one of its 6 orthogonal
//! neighbours, across periodic axes; nothing is counted across a wall) adds one unit
//! of area to `k`. The surface-area fraction of a phase within a set of phases is its
//! face count over the set's total: what the `.pfc` surface column gives for clinker.

use crate::grain::FACES;
use crate::image::PhaseImage;
use crate::phase::{PhaseId, POROSITY};

/// Number of pore neighbours (0..=6) of voxel `i`.
///
/// ```
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([3, 3, 3], 1.0));
/// let c = img.lattice.index(1, 1, 1);
/// img.voxels[c] = 1;
/// assert_eq!(cempack::analysis::surface::pore_faces(&img, c), 6);
/// ```
pub fn pore_faces(img: &PhaseImage, i: usize) -> u8 {
    let l = &img.lattice;
    let [x, y, z] = l.coords(i);
    let mut n = 0;
    for f in FACES {
        let p = [
            x as i64 + f[0] as i64,
            y as i64 + f[1] as i64,
            z as i64 + f[2] as i64,
        ];
        if let Some(j) = l.index_wrapped(p) {
            if img.voxels[j] == POROSITY {
                n += 1;
            }
        }
    }
    n
}

/// Pore faces of every phase (index = phase id; pore itself gets 0).
///
/// ```
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([4, 4, 4], 1.0));
/// img.voxels[0] = 3;
/// img.voxels[1] = 1; // its z neighbour
/// let f = cempack::analysis::surface::phase_faces(&img);
/// assert_eq!((f[1], f[3]), (5, 5));
/// ```
pub fn phase_faces(img: &PhaseImage) -> [u64; 256] {
    let mut out = [0u64; 256];
    for (i, &v) in img.voxels.iter().enumerate() {
        if v != POROSITY {
            out[v as usize] += pore_faces(img, i) as u64;
        }
    }
    out
}

/// Surface-area fraction of each phase in `phases` within their union: faces of the
/// phase shared with pore over the faces of all of `phases` (all 0 if they have none).
///
/// ```
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([4, 4, 4], 1.0));
/// img.voxels[0] = 3;
/// img.voxels[1] = 1;
/// let s = cempack::analysis::surface::surface_fractions(&img, &[1, 3]);
/// assert_eq!(s, vec![(1, 0.5), (3, 0.5)]);
/// ```
pub fn surface_fractions(img: &PhaseImage, phases: &[PhaseId]) -> Vec<(PhaseId, f64)> {
    let f = phase_faces(img);
    let total: u64 = phases.iter().map(|&p| f[p as usize]).sum();
    phases
        .iter()
        .map(|&p| {
            let v = if total > 0 {
                f[p as usize] as f64 / total as f64
            } else {
                0.0
            };
            (p, v)
        })
        .collect()
}
