//! A hierarchical cell grid over particle reference voxels.
//!
//! Shapes are grouped into levels by their half extent (1-2, 3-4, 5-8, 9-16, 17-32,
//! 33-64, ...); each level has its own cell list with cells of side `2 * emax + 3`,
//! where `emax` is the largest half extent present in the level. A particle lives in
//! exactly one cell of its level (the one holding its reference voxel). A query for
//! everything within `gap` voxels of a particle scans, on each level, only the cells
//! that can hold a centre within `ext + emax + gap`: the cost does not grow with the
//! largest grain for the small ones, and large grains meet the many small ones through
//! the small level's cells. Periodic axes are handled by scanning each periodic image
//! of the query range separately, so a neighbour met through two images (a large grain
//! in a narrow box) is reported twice, with the two offsets.

/// A particle as stored in its cell: reference voxel, id and shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Rec {
    pub p: [i32; 3],
    pub id: u32,
    pub shape: u32,
}

/// One level.
#[derive(Debug)]
struct Level {
    emax: i32,
    side: i32,
    n: [i32; 3],
    cells: Vec<Vec<Rec>>,
}

/// The grid.
#[derive(Debug)]
pub(crate) struct Grid {
    dims: [i32; 3],
    levels: Vec<Level>,
    /// Level of each shape.
    level_of: Vec<usize>,
}

fn level_key(ext: i32) -> u32 {
    // 1-2 -> 0, 3-4 -> 1, 5-8 -> 2, 9-16 -> 3, ...
    let e = ext.max(1) as u32;
    32 - (e - 1).leading_zeros().min(31)
}

impl Grid {
    pub fn new(dims: [i32; 3], shape_ext: &[i32]) -> Self {
        let mut keys: Vec<u32> = shape_ext.iter().map(|&e| level_key(e)).collect();
        let mut uniq = keys.clone();
        uniq.sort_unstable();
        uniq.dedup();
        let mut levels = Vec::new();
        for &k in &uniq {
            let emax = shape_ext
                .iter()
                .filter(|&&e| level_key(e) == k)
                .copied()
                .max()
                .unwrap_or(1);
            let side = 2 * emax + 3;
            let n = [
                (dims[0] + side - 1) / side,
                (dims[1] + side - 1) / side,
                (dims[2] + side - 1) / side,
            ];
            let cells = vec![Vec::new(); (n[0] * n[1] * n[2]) as usize];
            levels.push(Level {
                emax,
                side,
                n,
                cells,
            });
        }
        for k in &mut keys {
            *k = uniq.iter().position(|u| u == k).unwrap() as u32;
        }
        Grid {
            dims,
            levels,
            level_of: keys.into_iter().map(|k| k as usize).collect(),
        }
    }

    #[inline]
    fn cell_of(l: &Level, p: [i32; 3]) -> usize {
        let c = [p[0] / l.side, p[1] / l.side, p[2] / l.side];
        ((c[0] * l.n[1] + c[1]) * l.n[2] + c[2]) as usize
    }

    pub fn insert(&mut self, id: u32, shape: usize, p: [i32; 3]) {
        let l = &mut self.levels[self.level_of[shape]];
        let c = Self::cell_of(l, p);
        l.cells[c].push(Rec {
            p,
            id,
            shape: shape as u32,
        });
    }

    /// Move particle `id` from `old` to `new` (reference voxels inside the box).
    #[inline]
    pub fn update(&mut self, id: u32, shape: usize, old: [i32; 3], new: [i32; 3]) {
        let l = &mut self.levels[self.level_of[shape]];
        let a = Self::cell_of(l, old);
        let b = Self::cell_of(l, new);
        let v = &mut l.cells[a];
        let k = v
            .iter()
            .position(|r| r.id == id)
            .expect("particle in its cell");
        if a == b {
            v[k].p = new;
        } else {
            let mut r = v.swap_remove(k);
            r.p = new;
            l.cells[b].push(r);
        }
    }

    /// Call `f(rec, d)` for every particle in the cells that can hold a reference voxel
    /// within `ext + emax(level) + gap` of `p` on every axis, with `d` the offset of its
    /// (periodic image's) reference voxel from `p`. Candidates farther away may be
    /// reported too; the caller filters.
    #[inline]
    pub fn query(&self, p: [i32; 3], ext: i32, gap: i32, mut f: impl FnMut(&Rec, [i32; 3])) {
        for l in &self.levels {
            let r = ext + l.emax + gap;
            // z: walls, clamp.
            let z0 = (p[2] - r).max(0) / l.side;
            let z1 = (p[2] + r).min(self.dims[2] - 1) / l.side;
            let mut xs = [(0, 0, 0); MAX_IMAGES];
            let nxs = images(p[0], r, self.dims[0], l.side, &mut xs);
            let mut ys = [(0, 0, 0); MAX_IMAGES];
            let nys = images(p[1], r, self.dims[1], l.side, &mut ys);
            for &(cx0, cx1, sx) in &xs[..nxs] {
                for &(cy0, cy1, sy) in &ys[..nys] {
                    for cx in cx0..=cx1 {
                        for cy in cy0..=cy1 {
                            let base = ((cx * l.n[1] + cy) * l.n[2]) as usize;
                            for cz in z0..=z1 {
                                for r in &l.cells[base + cz as usize] {
                                    f(r, [r.p[0] + sx - p[0], r.p[1] + sy - p[1], r.p[2] - p[2]]);
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Most periodic images of a query range on one axis. The widest query, a neighbour
/// list rebuild (`2 (ext + emax + 8) + 1` voxels) in the narrowest box allowed
/// (`2 emax + 4`), spans fewer than 6.
const MAX_IMAGES: usize = 8;

/// Split the periodic range [p - r, p + r] on an axis of length n into its images
/// (at most `MAX_IMAGES`): (first cell, last cell, shift to add to a member's
/// coordinate).
#[inline]
fn images(p: i32, r: i32, n: i32, side: i32, out: &mut [(i32, i32, i32); MAX_IMAGES]) -> usize {
    let lo = p - r;
    let hi = p + r;
    let k0 = lo.div_euclid(n);
    let k1 = hi.div_euclid(n);
    let mut m = 0;
    for k in k0..=k1 {
        if m == MAX_IMAGES {
            debug_assert!(false, "query range wider than {MAX_IMAGES} images");
            break;
        }
        let a = lo.max(k * n) - k * n;
        let b = hi.min(k * n + n - 1) - k * n;
        out[m] = (a / side, b / side, k * n);
        m += 1;
    }
    m
}
