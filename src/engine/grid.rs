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
//!
//! Every cell keeps two lists: the particles marked *falling* (in provable free fall,
//! see `formats/engine.md`) and the others. A query reads both, or only one of them:
//! the free-fall horizons ask for the active bodies within a wide gap and for the
//! falling ones only within a narrow one, so a query in the falling RSA cloud does not
//! visit the thousands of falling grains around it. One bit per cell and list says
//! whether the list is empty; a query skips empty cells 64 at a time.

/// A particle as stored in its cell: id and shape. Its reference voxel is read from
/// the positions a query is given, so that a move within the cell (nine in ten on
/// the paper's benchmark) does not touch the grid at all.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Rec {
    pub id: u32,
    pub shape: u32,
}

/// One level.
#[derive(Debug)]
struct Level {
    emax: i32,
    side: i32,
    n: [i32; 3],
    /// Per cell: the active particles and the falling ones.
    cells: Vec<[Vec<Rec>; 2]>,
    /// Per axis and coordinate: the coordinate's share of the cell index
    /// (`cell_of` without divisions).
    share: [Vec<u32>; 3],
    /// Per list (active, falling): one bit per cell, set when the cell's list is not
    /// empty, so that a query skips empty cells a word of 64 at a time (cells are
    /// numbered with z fastest: a column's cells are consecutive bits).
    occupied: [Vec<u64>; 2],
}

impl Level {
    /// Append `r` to list `w` of cell `c` (`slot`: every particle's index in its list).
    #[inline]
    fn push(&mut self, c: usize, w: usize, r: Rec, slot: &mut [u32]) {
        let v = &mut self.cells[c][w];
        slot[r.id as usize] = v.len() as u32;
        v.push(r);
        self.occupied[w][c / 64] |= 1 << (c % 64);
    }

    /// Remove and return the record of particle `id` from list `w` of cell `c` (the
    /// last record takes its place).
    #[inline]
    fn take(&mut self, c: usize, w: usize, id: u32, slot: &mut [u32]) -> Rec {
        let v = &mut self.cells[c][w];
        let k = slot[id as usize] as usize;
        assert_eq!(v[k].id, id, "particle {id} not where its slot says");
        let r = v.swap_remove(k);
        if let Some(moved) = v.get(k) {
            slot[moved.id as usize] = k as u32;
        }
        if v.is_empty() {
            self.occupied[w][c / 64] &= !(1 << (c % 64));
        }
        r
    }
}

/// Which of a cell's lists a query reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Lists {
    /// Every particle.
    All,
    /// The particles not marked falling.
    Active,
    /// The particles marked falling.
    Falling,
}

impl Lists {
    #[inline]
    fn range(self) -> std::ops::Range<usize> {
        match self {
            Lists::All => 0..2,
            Lists::Active => 0..1,
            Lists::Falling => 1..2,
        }
    }
}

/// The grid.
#[derive(Debug)]
pub(crate) struct Grid {
    dims: [i32; 3],
    levels: Vec<Level>,
    /// Level of each shape.
    level_of: Vec<usize>,
    /// Per particle id: 1 when it is in its cell's falling list.
    list_of: Vec<u8>,
    /// Per particle id: its index in its cell's list (a move finds it without a scan:
    /// the cells of the large-grain levels hold hundreds of grains).
    slot: Vec<u32>,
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
            let ncells = (n[0] * n[1] * n[2]) as usize;
            let stride = [n[1] * n[2], n[2], 1];
            let share = [0, 1, 2].map(|k| {
                (0..dims[k])
                    .map(|v| ((v / side) * stride[k]) as u32)
                    .collect::<Vec<u32>>()
            });
            // (Read at random by every query: in huge pages where it is large.)
            let cells = super::sys::huge_vec(ncells, [Vec::new(), Vec::new()]);
            let words = ncells.div_ceil(64);
            levels.push(Level {
                emax,
                side,
                n,
                cells,
                share,
                occupied: [vec![0; words], vec![0; words]],
            });
        }
        for k in &mut keys {
            *k = uniq.iter().position(|u| u == k).unwrap() as u32;
        }
        Grid {
            dims,
            levels,
            level_of: keys.into_iter().map(|k| k as usize).collect(),
            list_of: Vec::new(),
            slot: Vec::new(),
        }
    }

    /// The cell of reference voxel `p` (inside the box): `((cx n_y + cy) n_z + cz)` with
    /// `c = p / side`, from the per-axis tables.
    #[inline(always)]
    fn cell_of(l: &Level, p: [i32; 3]) -> usize {
        (l.share[0][p[0] as usize] + l.share[1][p[1] as usize] + l.share[2][p[2] as usize]) as usize
    }

    /// Insert particle `id` (not falling) at reference voxel `p`.
    pub fn insert(&mut self, id: u32, shape: usize, p: [i32; 3]) {
        if self.list_of.len() <= id as usize {
            self.list_of.resize(id as usize + 1, 0);
            self.slot.resize(id as usize + 1, 0);
        }
        self.list_of[id as usize] = 0;
        let l = &mut self.levels[self.level_of[shape]];
        let c = Self::cell_of(l, p);
        l.push(
            c,
            0,
            Rec {
                id,
                shape: shape as u32,
            },
            &mut self.slot,
        );
    }

    /// Move particle `id` from `old` to `new` (reference voxels inside the box): a
    /// move within its cell changes nothing here.
    #[inline]
    pub fn update(&mut self, id: u32, shape: usize, old: [i32; 3], new: [i32; 3]) {
        let l = &mut self.levels[self.level_of[shape]];
        let a = Self::cell_of(l, old);
        let b = Self::cell_of(l, new);
        if a != b {
            let w = self.list_of[id as usize] as usize;
            let r = l.take(a, w, id, &mut self.slot);
            l.push(b, w, r, &mut self.slot);
        }
    }

    /// Put particle `id` (at reference voxel `p`) in its cell's falling list or back in
    /// the active one.
    pub fn set_falling(&mut self, id: u32, shape: usize, p: [i32; 3], falling: bool) {
        let w = self.list_of[id as usize] as usize;
        let to = falling as usize;
        if w == to {
            return;
        }
        self.list_of[id as usize] = to as u8;
        let l = &mut self.levels[self.level_of[shape]];
        let c = Self::cell_of(l, p);
        let r = l.take(c, w, id, &mut self.slot);
        l.push(c, to, r, &mut self.slot);
    }

    /// Call `f(rec, d)` for every particle in the cells that can hold a reference voxel
    /// within `ext + emax(level) + gap` of `p` on every axis, with `d` the offset of its
    /// (periodic image's) reference voxel from `p`. Candidates farther away may be
    /// reported too; the caller filters. `pos` holds every particle's reference voxel,
    /// the ones the grid was given (each in the cell the grid holds it in).
    #[inline]
    pub fn query(
        &self,
        pos: &[[i32; 3]],
        p: [i32; 3],
        ext: i32,
        gap: i32,
        f: impl FnMut(&Rec, [i32; 3]),
    ) {
        self.query_in(pos, Lists::All, p, ext, gap, f)
    }

    /// [`Grid::query`] over the given lists of every cell.
    #[inline]
    pub fn query_in(
        &self,
        pos: &[[i32; 3]],
        lists: Lists,
        p: [i32; 3],
        ext: i32,
        gap: i32,
        mut f: impl FnMut(&Rec, [i32; 3]),
    ) {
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
                            // The column's cells z0..=z1 are bits lo..=hi.
                            let (lo, hi) = (base + z0 as usize, base + z1 as usize);
                            for word in lo / 64..=hi / 64 {
                                let mut bits =
                                    lists.range().fold(0u64, |b, w| b | l.occupied[w][word]);
                                if word == lo / 64 {
                                    bits &= u64::MAX << (lo % 64);
                                }
                                if word == hi / 64 {
                                    bits &= u64::MAX >> (63 - hi % 64);
                                }
                                while bits != 0 {
                                    let c = word * 64 + bits.trailing_zeros() as usize;
                                    bits &= bits - 1;
                                    let cell = &l.cells[c];
                                    for w in lists.range() {
                                        for r in &cell[w] {
                                            let q = pos[r.id as usize];
                                            f(r, [q[0] + sx - p[0], q[1] + sy - p[1], q[2] - p[2]]);
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Most periodic images of a query range on one axis. A neighbour-list rebuild (gap
/// up to 10, `2 (ext + emax + 10) + 1` voxels) in the narrowest box allowed
/// (`2 emax + 4`) spans at most 6; an isolation search (gap at most the box side minus
/// `2 ext_max`) at most 4.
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng as _;

    /// Every (id, offset) a query reports against a brute-force scan of every particle
    /// and its periodic images, after random moves and falling/active switches (the
    /// per-cell lists and their occupancy bits stay in step).
    #[test]
    fn query_finds_what_a_scan_finds_after_moves_and_list_switches() {
        let dims = [40, 30, 60];
        let exts = [1, 2, 4, 9];
        let mut grid = Grid::new(dims, &exts);
        let mut rng = crate::rng::stream(7, "grid-test");
        let n = 300;
        let mut pos = Vec::new();
        let mut shape = Vec::new();
        let mut falling = vec![false; n];
        for id in 0..n {
            let s = rng.random_range(0..exts.len());
            let p = [0, 1, 2].map(|k| rng.random_range(0..dims[k]));
            grid.insert(id as u32, s, p);
            pos.push(p);
            shape.push(s);
        }
        for round in 0..200 {
            for _ in 0..50 {
                let id = rng.random_range(0..n);
                if rng.random_range(0..4) == 0 {
                    falling[id] = !falling[id];
                    grid.set_falling(id as u32, shape[id], pos[id], falling[id]);
                } else {
                    let old = pos[id];
                    let new = [
                        (old[0] + rng.random_range(-3..=3)).rem_euclid(dims[0]),
                        (old[1] + rng.random_range(-3..=3)).rem_euclid(dims[1]),
                        (old[2] + rng.random_range(-3..=3)).clamp(0, dims[2] - 1),
                    ];
                    grid.update(id as u32, shape[id], old, new);
                    pos[id] = new;
                }
            }
            let q = rng.random_range(0..n);
            let (p, ext, gap) = (pos[q], exts[shape[q]], round % 5);
            for lists in [Lists::All, Lists::Active, Lists::Falling] {
                let mut got = Vec::new();
                grid.query_in(&pos, lists, p, ext, gap, |r, d| {
                    let e = exts[r.shape as usize];
                    if d.iter().all(|&v| v.abs() <= ext + e + gap) {
                        got.push((r.id, d));
                    }
                });
                let mut want = Vec::new();
                for j in 0..n {
                    let keep = match lists {
                        Lists::All => true,
                        Lists::Active => !falling[j],
                        Lists::Falling => falling[j],
                    };
                    let r = ext + exts[shape[j]] + gap;
                    for ix in -2..=2 {
                        for iy in -2..=2 {
                            let d = [
                                pos[j][0] + ix * dims[0] - p[0],
                                pos[j][1] + iy * dims[1] - p[1],
                                pos[j][2] - p[2],
                            ];
                            if keep && d.iter().all(|&v| v.abs() <= r) {
                                want.push((j as u32, d));
                            }
                        }
                    }
                }
                got.sort_unstable();
                want.sort_unstable();
                assert_eq!(got, want, "round {round}, {lists:?}");
            }
        }
    }
}
