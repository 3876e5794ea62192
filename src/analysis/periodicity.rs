//! Is an image periodic without a seam? Two statistics per axis, as issue 23 defines them.
//!
//! - [`wrap_ratio`]: grains crossing the wrap plane against grains crossing an interior
//!   plane. A particle crosses the plane between slices `k` and `k + 1` along an axis when
//!   it has voxels in both slices; the wrap plane lies between the last slice and the
//!   first. The ratio of the count at the wrap to the mean count over the `n - 1` interior
//!   planes is about 1 for an image whose grains wrap as they cross any other plane (RSA
//!   images: 0.83-1.22 at 100^3 from the scatter of the big grains alone), and 0 for a box
//!   cut from a larger one with the grains that cross the cut dropped.
//! - [`seam`]: the mean solid fraction of the `width` slices across the wrap (the last
//!   `width / 2` and the first `width - width / 2`) minus the mean solid fraction of the
//!   other slices. About 0 without a seam; negative for the depleted layer that a box cut
//!   from a walled bed carries at its z faces (about -0.06 there for cement140).
//!
//! Both work on any image (ours or VCCTL's); the axis is 0, 1, 2 for x, y, z. Particle
//! ids 0 (no particle) and 1 (not used by cempack's numbering, which starts at 2; see
//! `formats/vcctl-img.md`) are not particles here.

use crate::image::{ParticleImage, PhaseImage};
use crate::lattice::Lattice;

/// Sorted, distinct particle ids (>= 2) of the slice `k` along `axis`.
fn slice_ids(pimg: &ParticleImage, axis: usize, k: usize) -> Vec<u32> {
    let mut ids = Vec::new();
    for_slice(&pimg.lattice, axis, k, |i| {
        let id = pimg.ids[i];
        if id >= 2 {
            ids.push(id);
        }
    });
    ids.sort_unstable();
    ids.dedup();
    ids
}

/// Calls `f` with the linear index of every voxel of slice `k` along `axis`.
fn for_slice(l: &Lattice, axis: usize, k: usize, mut f: impl FnMut(usize)) {
    let [nx, ny, nz] = l.dims;
    match axis {
        0 => {
            for y in 0..ny {
                let base = l.index(k, y, 0);
                (base..base + nz).for_each(&mut f);
            }
        }
        1 => {
            for x in 0..nx {
                let base = l.index(x, k, 0);
                (base..base + nz).for_each(&mut f);
            }
        }
        2 => {
            for x in 0..nx {
                for y in 0..ny {
                    f(l.index(x, y, k));
                }
            }
        }
        _ => panic!("axis {axis} is not 0, 1 or 2"),
    }
}

/// Number of ids in both sorted, distinct lists.
fn common(a: &[u32], b: &[u32]) -> usize {
    let (mut i, mut j, mut n) = (0, 0, 0);
    while i < a.len() && j < b.len() {
        match a[i].cmp(&b[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                n += 1;
                i += 1;
                j += 1;
            }
        }
    }
    n
}

/// Wrap ratio along `axis` (0, 1, 2 for x, y, z): the number of distinct particles
/// (ids >= 2) with voxels in both the last and the first slice, divided by the mean over
/// the interior planes `k = 0..n-2` of the number with voxels in both slices `k` and
/// `k + 1`.
///
/// About 1 for a seam-free periodic image, 0 when no grain crosses the wrap. 0 when no
/// grain crosses any interior plane either (or the axis has fewer than 2 slices).
/// Panics when `axis > 2`.
///
/// ```
/// use cempack::{analysis::periodicity::wrap_ratio, Lattice, ParticleImage};
/// let l = Lattice::periodic([4, 4, 4], 1.0);
/// let mut p = ParticleImage::empty(l);
/// // Particle 2 fills the column x = 0, y = 0 along z: it crosses every z plane,
/// // the wrap included; particle 3 sits in z = 1..=2 only.
/// for z in 0..4 {
///     p.ids[l.index(0, 0, z)] = 2;
/// }
/// p.ids[l.index(2, 2, 1)] = 3;
/// p.ids[l.index(2, 2, 2)] = 3;
/// // Interior planes 0|1, 1|2, 2|3 are crossed by 1, 2, 1 particles (mean 4/3), the wrap by 1.
/// assert!((wrap_ratio(&p, 2) - 0.75).abs() < 1e-12);
/// ```
pub fn wrap_ratio(pimg: &ParticleImage, axis: usize) -> f64 {
    assert!(axis < 3, "axis {axis} is not 0, 1 or 2");
    let n = pimg.lattice.dims[axis];
    if n < 2 {
        return 0.0;
    }
    let first = slice_ids(pimg, axis, 0);
    let mut prev = first.clone();
    let mut interior = 0usize;
    for k in 1..n {
        let cur = slice_ids(pimg, axis, k);
        interior += common(&prev, &cur);
        prev = cur;
    }
    let wrap = common(&prev, &first);
    if interior == 0 {
        return 0.0;
    }
    wrap as f64 / (interior as f64 / (n - 1) as f64)
}

/// Seam statistic along `axis` (0, 1, 2 for x, y, z): the mean solid fraction (voxels
/// `!= 0`) of the `width` slices across the wrap (the last `width / 2` and the first
/// `width - width / 2` slices) minus the mean solid fraction of the other slices.
///
/// About 0 without a seam, negative for a depleted layer at the wrap. Issue 23 uses
/// `width` 10. Panics when `axis > 2`, `width` is 0, or `width` is not below the number
/// of slices.
///
/// ```
/// use cempack::{analysis::periodicity::seam, Lattice, PhaseImage};
/// let l = Lattice::periodic([2, 2, 10], 1.0);
/// let mut img = PhaseImage::pore(l);
/// // Solid everywhere but in the slices z = 9 and z = 0 (a band across the wrap).
/// for x in 0..2 {
///     for y in 0..2 {
///         for z in 1..9 {
///             img.voxels[l.index(x, y, z)] = 1;
///         }
///     }
/// }
/// assert_eq!(seam(&img, 2, 2), -1.0);
/// assert_eq!(seam(&img, 2, 4), -0.5);
/// assert_eq!(seam(&img, 0, 1), 0.0);
/// ```
pub fn seam(img: &PhaseImage, axis: usize, width: usize) -> f64 {
    assert!(axis < 3, "axis {axis} is not 0, 1 or 2");
    let n = img.lattice.dims[axis];
    assert!(
        width > 0 && width < n,
        "seam width {width} must be at least 1 and below the {n} slices"
    );
    let per_slice = (img.lattice.len() / n) as f64;
    let lo = width - width / 2; // slices 0..lo
    let hi = n - width / 2; // slices hi..n
    let (mut band, mut rest) = (0u64, 0u64);
    for k in 0..n {
        let mut solid = 0u64;
        for_slice(&img.lattice, axis, k, |i| {
            if img.voxels[i] != 0 {
                solid += 1;
            }
        });
        if k < lo || k >= hi {
            band += solid;
        } else {
            rest += solid;
        }
    }
    band as f64 / (width as f64 * per_slice) - rest as f64 / ((n - width) as f64 * per_slice)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ball of radius `r` of id `id` (phase 1) at `c`, wrapped periodically.
    fn ball(p: &mut ParticleImage, img: &mut PhaseImage, c: [i64; 3], r: i64, id: u32) {
        let l = p.lattice;
        for dx in -r..=r {
            for dy in -r..=r {
                for dz in -r..=r {
                    if dx * dx + dy * dy + dz * dz <= r * r {
                        let q = [c[0] + dx, c[1] + dy, c[2] + dz];
                        let w = |v: i64, n: usize| v.rem_euclid(n as i64) as usize;
                        let i = l.index(w(q[0], l.dims[0]), w(q[1], l.dims[1]), w(q[2], l.dims[2]));
                        p.ids[i] = id;
                        img.voxels[i] = 1;
                    }
                }
            }
        }
    }

    /// Balls on a regular grid offset by `shift` voxels along every axis.
    fn grid(n: usize, shift: i64) -> (ParticleImage, PhaseImage) {
        let l = Lattice::periodic([n; 3], 1.0);
        let mut p = ParticleImage::empty(l);
        let mut img = PhaseImage::pore(l);
        let mut id = 2;
        for x in (0..n as i64).step_by(8) {
            for y in (0..n as i64).step_by(8) {
                for z in (0..n as i64).step_by(8) {
                    ball(&mut p, &mut img, [x + shift, y + shift, z + shift], 2, id);
                    id += 1;
                }
            }
        }
        (p, img)
    }

    #[test]
    fn grains_crossing_the_wrap_count_as_at_any_plane() {
        // Balls centred on slice 0 (and every 8th) cross the wrap as they cross planes
        // 7|8, 15|16, ...: 4 crossing planes out of 32, each with 16 balls.
        let (p, _) = grid(32, 0);
        for axis in 0..3 {
            let w = wrap_ratio(&p, axis);
            // wrap: 16 balls; interior: 16 balls on each of 15 of the 31 planes (30|31, 0|1,
            // 1|2 for the balls at 0, four planes each for those at 8, 16, 24).
            let expect = 16.0 / (16.0 * 15.0 / 31.0);
            assert!((w - expect).abs() < 1e-12, "axis {axis}: {w}");
        }
    }

    #[test]
    fn a_box_cut_with_the_crossing_grains_dropped_has_ratio_zero() {
        // Offset by 4: the balls span slices 2..=6 (mod 8) and none touches the wrap.
        let (p, img) = grid(32, 4);
        for axis in 0..3 {
            assert_eq!(wrap_ratio(&p, axis), 0.0);
        }
        assert!(seam(&img, 2, 2) < -0.01);
    }

    #[test]
    fn ids_zero_and_one_are_not_particles() {
        let l = Lattice::periodic([3, 3, 3], 1.0);
        let mut p = ParticleImage::empty(l);
        for z in 0..3 {
            p.ids[l.index(1, 1, z)] = 1;
        }
        assert_eq!(wrap_ratio(&p, 2), 0.0);
        p.ids[l.index(0, 0, 0)] = 2;
        p.ids[l.index(0, 0, 2)] = 2;
        // only the wrap is crossed: mean interior 0 -> 0 by definition
        assert_eq!(wrap_ratio(&p, 2), 0.0);
        p.ids[l.index(0, 0, 1)] = 2;
        assert!((wrap_ratio(&p, 2) - 1.0).abs() < 1e-12);
        assert_eq!(wrap_ratio(&p, 0), 0.0);
    }

    #[test]
    fn seam_sees_a_depleted_band_on_its_axis_only() {
        let l = Lattice::periodic([20, 20, 20], 1.0);
        let mut img = PhaseImage::pore(l);
        // Solid fraction 0.5 in a checkerboard everywhere...
        for x in 0..20 {
            for y in 0..20 {
                for z in 0..20 {
                    if (x + y + z) % 2 == 0 {
                        img.voxels[l.index(x, y, z)] = 1;
                    }
                }
            }
        }
        for axis in 0..3 {
            assert!(seam(&img, axis, 10).abs() < 1e-12);
        }
        // ...but pore in y = 18, 19, 0, 1 (across the y wrap).
        for x in 0..20 {
            for y in [18, 19, 0, 1] {
                for z in 0..20 {
                    img.voxels[l.index(x, y, z)] = 0;
                }
            }
        }
        // band of 10: 4 empty slices + 6 at 0.5 -> 0.3; rest 10 slices at 0.5
        assert!((seam(&img, 1, 10) - (0.3 - 0.5)).abs() < 1e-12);
        // the other axes see the band everywhere: no seam
        assert!(seam(&img, 0, 10).abs() < 1e-12);
        assert!(seam(&img, 2, 10).abs() < 1e-12);
        // an odd width puts the extra slice at the start
        let odd = seam(&img, 1, 5); // slices 18, 19 and 0, 1, 2: 4 empty + 1 at 0.5 -> 0.1
        assert!((odd - (0.1 - 0.5)).abs() < 1e-12, "{odd}");
    }

    #[test]
    #[should_panic]
    fn a_width_as_wide_as_the_box_is_refused() {
        let img = PhaseImage::pore(Lattice::periodic([4, 4, 4], 1.0));
        seam(&img, 0, 4);
    }
}
