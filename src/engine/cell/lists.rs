//! Neighbour lists of the periodic cell: every body whose bounding box is within
//! [`LIST_GAP`] voxels of a body's box on every axis, once per periodic image that is.
//!
//! A body is binned into every grid cell its box (widened by half the gap) covers, so
//! that grains of every size share one grid; a pair is found in a cell both cover.
//! Lists are rebuilt after every cut and whenever a grain has drifted [`SKIN`] voxels
//! from where its list was built: two bodies close in by at most one voxel each per
//! iteration, so a pair further apart than `LIST_GAP = INTERACT_GAP + 2 SKIN` at the
//! rebuild cannot interact before the next one.

use crate::engine::shape::Shape;

/// Drift (voxels, on any axis) after which the lists are rebuilt.
pub(super) const SKIN: i32 = 3;
/// Box gap (voxels) of a listed pair.
pub(super) const LIST_GAP: i32 = 2 + 2 * SKIN;
/// Target edge of a grid cell, voxels.
const CELL_EDGE: i32 = 8;

/// A neighbour: particle `j`, and the shift such that the offset of `j`'s reference
/// voxel from `i`'s is `upos[j] - upos[i] + shift`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Nb {
    pub j: u32,
    pub shape: u32,
    pub shift: [i32; 3],
}

/// The offset `d` of `b` from `a` along one axis, reduced to the nearest image in a
/// box of length `l`.
#[inline]
pub(super) fn nearest(d: i32, l: i32) -> i32 {
    let r = d.rem_euclid(l);
    if 2 * r >= l {
        r - l
    } else {
        r
    }
}

/// Build the lists of every particle (`out[i]`), with `pos` reduced into the box
/// `dims` and `upos` the unwrapped positions the shifts refer to.
pub(super) fn build(
    shapes: &[Shape],
    shape_of: &[usize],
    pos: &[[i32; 3]],
    upos: &[[i32; 3]],
    dims: [i32; 3],
    out: &mut Vec<Vec<Nb>>,
) {
    let n = pos.len();
    out.resize_with(n, Vec::new);
    for l in out.iter_mut() {
        l.clear();
    }
    let nc: [i32; 3] = std::array::from_fn(|k| (dims[k] / CELL_EDGE).max(1));
    let cell_of = |k: usize, v: i32| -> i32 {
        (v.rem_euclid(dims[k]) as i64 * nc[k] as i64 / dims[k] as i64) as i32
    };
    let ncells = (nc[0] * nc[1] * nc[2]) as usize;
    // Cells each body covers (its box widened by half the gap, rounded up).
    let half = (LIST_GAP + 1) / 2;
    let span = |i: usize, k: usize| -> (i32, i32) {
        let s = &shapes[shape_of[i]];
        let lo = pos[i][k] + s.lo[k] - half;
        let hi = pos[i][k] + s.hi[k] + half;
        // (A span that comes within two cells of the whole axis takes all of it, so a
        // wrapped span never meets its own first cell.)
        if hi - lo + 1 + 2 * (dims[k] / nc[k] + 1) >= dims[k] {
            (0, nc[k] - 1)
        } else {
            let (a, b) = (cell_of(k, lo), cell_of(k, hi));
            if b >= a {
                (a, b)
            } else {
                (a, b + nc[k])
            }
        }
    };
    let mut count = vec![0u32; ncells + 1];
    let mut spans = Vec::with_capacity(n);
    for i in 0..n {
        let s = [span(i, 0), span(i, 1), span(i, 2)];
        spans.push(s);
        for_cells(&s, nc, |c| count[c + 1] += 1);
    }
    for c in 0..ncells {
        count[c + 1] += count[c];
    }
    let mut fill = count.clone();
    let mut members = vec![0u32; count[ncells] as usize];
    for (i, s) in spans.iter().enumerate() {
        for_cells(s, nc, |c| {
            members[fill[c] as usize] = i as u32;
            fill[c] += 1;
        });
    }
    let mut seen = vec![u32::MAX; n];
    for i in 0..n {
        let a = &shapes[shape_of[i]];
        let list = &mut out[i];
        for_cells(&spans[i], nc, |c| {
            for &j in &members[count[c] as usize..count[c + 1] as usize] {
                let ju = j as usize;
                if ju == i || seen[ju] == i as u32 {
                    continue;
                }
                seen[ju] = i as u32;
                // Every periodic image within the gap (two of a pair of the largest
                // grains in a small cell can be: one on each side).
                let b = &shapes[shape_of[ju]];
                let mut images = [[0i32; 3]; 3];
                let mut counts = [0usize; 3];
                for k in 0..3 {
                    let d0 = nearest(pos[ju][k] - pos[i][k], dims[k]);
                    for d in [d0 - dims[k], d0, d0 + dims[k]] {
                        let sep = (d + b.lo[k] - a.hi[k]).max(a.lo[k] - d - b.hi[k]);
                        if sep <= LIST_GAP {
                            images[k][counts[k]] = d;
                            counts[k] += 1;
                        }
                    }
                }
                for &dx in &images[0][..counts[0]] {
                    for &dy in &images[1][..counts[1]] {
                        for &dz in &images[2][..counts[2]] {
                            let d = [dx, dy, dz];
                            list.push(Nb {
                                j,
                                shape: shape_of[ju] as u32,
                                shift: std::array::from_fn(|k| d[k] - (upos[ju][k] - upos[i][k])),
                            });
                        }
                    }
                }
            }
        });
    }
}

/// Call `f` with the index of every cell of the span `s` (cell ranges per axis, the
/// upper end possibly past the last cell: it wraps).
#[inline]
fn for_cells(s: &[(i32, i32); 3], nc: [i32; 3], mut f: impl FnMut(usize)) {
    for x in s[0].0..=s[0].1 {
        let cx = x % nc[0];
        for y in s[1].0..=s[1].1 {
            let cy = y % nc[1];
            for z in s[2].0..=s[2].1 {
                let cz = z % nc[2];
                f(((cx * nc[1] + cy) * nc[2] + cz) as usize);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_image() {
        assert_eq!(nearest(9, 10), -1);
        assert_eq!(nearest(-9, 10), 1);
        assert_eq!(nearest(4, 10), 4);
        assert_eq!(nearest(5, 10), -5);
        assert_eq!(nearest(-5, 10), -5);
    }
}
