//! The corrugated cut: shorten the cell by one voxel along one axis without overlap.
//!
//! After a random translation along the axis `a` (the wrap plane is then anywhere),
//! every grain `i` gets a shift `s_i` in {0, 1} and moves to `c - s_i` in a cell of
//! length `L - 1`. For a pair (i, j) within reach, with `d` the offset of j from i
//! along `a` by the image `m` (`d = c_j - c_i + m L`), the offset after the cut is
//! `d - (s_j - s_i) - m`: the pair admits the values `x = s_j - s_i` in {-1, 0, 1}
//! for which the bodies do not overlap at that offset (exact pair tests). The value
//! `x = -m` keeps the offset, so it is always admitted, and the admitted values around
//! it form the interval `[lo, hi]`. Pairs further apart than the list gap cannot
//! close the 2 voxels a cut can take off them.
//!
//! The constraints `lo <= s_j - s_i <= hi` with `s` in {0, 1} are of three kinds:
//! `s_j - s_i <= -1` forces `s_i = 1, s_j = 0`; `s_j - s_i <= 0` says a 0 at `i`
//! makes a 0 at `j`; bounds of 1 say nothing. So the solution with the most ones is
//! found in linear time: the grains forced to 0 and everything a 0 reaches along the
//! second kind get 0, every other grain 1; there is none (the axis is jammed) exactly
//! when a grain that must be 1 is reached, i.e. when a chain of touching contacts wraps
//! around the cell along `a` (a negative cycle of the difference constraints).

use super::Cell;
use crate::engine::shape::REST_BIT;
use rand::Rng as _;

/// Try to shorten `cell` by one voxel along `axis`. Returns whether it did; on failure
/// the grains are where they were (up to the random translation, which changes nothing
/// in a periodic cell).
pub(super) fn try_cut(cell: &mut Cell, axis: usize) -> bool {
    let l = cell.dims[axis];
    if l - 1 < cell.least_side {
        return false;
    }
    if cell.stale {
        cell.rebuild();
    }
    let t = cell.cut_rng.random_range(0..l);
    // A translation of every grain leaves every offset as it was: the lists stay valid.
    cell.translate(axis, t);
    #[cfg(debug_assertions)]
    cell.check_lists("after the translation");
    let n = cell.pos.len();
    // edges (u, v): a 0 at u forces a 0 at v; must_one, zero: the forced values.
    let mut edges: Vec<(u32, u32)> = Vec::new();
    let mut must_one = vec![false; n];
    let mut zero = vec![false; n];
    let mut stack: Vec<u32> = Vec::new();
    for i in 0..n {
        let si = cell.shape_of[i];
        for nb in &cell.nbrs[i] {
            let j = nb.j as usize;
            if j < i {
                continue;
            }
            let d: [i32; 3] =
                std::array::from_fn(|k| cell.upos[j][k] - cell.upos[i][k] + nb.shift[k]);
            let m = (d[axis] - (cell.pos[j][axis] - cell.pos[i][axis])) / l;
            let mut overlaps = |x: i32| -> bool {
                let mut e = d;
                e[axis] -= x + m;
                cell.cache
                    .get(si, nb.shape as usize, e)
                    .is_some_and(|p| p.mask & REST_BIT != 0)
            };
            let x0 = -m;
            let mut hi = x0;
            while hi < 1 && !overlaps(hi + 1) {
                hi += 1;
            }
            let mut lo = x0;
            while lo > -1 && !overlaps(lo - 1) {
                lo -= 1;
            }
            // Bounds of `s_j - s_i` beyond [-1, 1] say nothing: s is 0 or 1.
            let (iu, ju) = (i as u32, j as u32);
            match hi {
                h if h <= -1 => {
                    must_one[i] = true;
                    if !zero[j] {
                        zero[j] = true;
                        stack.push(ju);
                    }
                }
                0 => edges.push((iu, ju)),
                _ => {}
            }
            match lo {
                l if l >= 1 => {
                    must_one[j] = true;
                    if !zero[i] {
                        zero[i] = true;
                        stack.push(iu);
                    }
                }
                0 => edges.push((ju, iu)),
                _ => {}
            }
        }
    }
    // The edges "a 0 at u makes a 0 at v" by source (counting sort).
    let mut start = vec![0u32; n + 1];
    for &(u, _) in &edges {
        start[u as usize + 1] += 1;
    }
    for k in 0..n {
        start[k + 1] += start[k];
    }
    let mut fill = start.clone();
    let mut to = vec![0u32; edges.len()];
    for &(u, v) in &edges {
        to[fill[u as usize] as usize] = v;
        fill[u as usize] += 1;
    }
    while let Some(u) = stack.pop() {
        for &v in &to[start[u as usize] as usize..start[u as usize + 1] as usize] {
            if !zero[v as usize] {
                zero[v as usize] = true;
                stack.push(v);
            }
        }
    }
    if (0..n).any(|i| zero[i] && must_one[i]) {
        return false;
    }
    let saved = (cell.pos.clone(), cell.upos.clone());
    // Each image offset of a listed pair changes by -(s_j - s_i) - m: the first part
    // through `upos`, the wrap part `m` through the entry's shift.
    for i in 0..n {
        let pi = cell.pos[i][axis];
        for q in 0..cell.nbrs[i].len() {
            let nb = cell.nbrs[i][q];
            let j = nb.j as usize;
            let d = cell.upos[j][axis] - cell.upos[i][axis] + nb.shift[axis];
            let m = (d - (cell.pos[j][axis] - pi)) / l;
            cell.nbrs[i][q].shift[axis] -= m;
        }
    }
    for i in 0..n {
        let s = i32::from(!zero[i]);
        cell.pos[i][axis] = (cell.pos[i][axis] - s).rem_euclid(l - 1);
        cell.upos[i][axis] -= s;
    }
    // `upos` must agree with `pos` modulo the new length: start it again at `pos`, each
    // entry's shift keeping its offset.
    for i in 0..n {
        for q in 0..cell.nbrs[i].len() {
            let nb = cell.nbrs[i][q];
            let j = nb.j as usize;
            let d = cell.upos[j][axis] - cell.upos[i][axis] + nb.shift[axis];
            cell.nbrs[i][q].shift[axis] = d - (cell.pos[j][axis] - cell.pos[i][axis]);
        }
    }
    for i in 0..n {
        cell.upos[i][axis] = cell.pos[i][axis];
        cell.anchor[i][axis] = cell.pos[i][axis];
    }
    cell.dims[axis] = l - 1;
    #[cfg(debug_assertions)]
    cell.check_lists("after the cut");
    #[cfg(debug_assertions)]
    if !cell.listed_overlap() {
        cell.check_no_overlap()
            .expect("a cut without a listed overlap has none");
    }
    if cell.listed_overlap() {
        // Never seen; kept so that a cut can never leave an overlap behind.
        cell.dims[axis] = l;
        (cell.pos, cell.upos) = saved;
        cell.rebuild();
        cell.rejected_cuts += 1;
        return false;
    }
    // Pairs the lists left out are at least 3 voxels apart and came at most 2 closer;
    // the lists are rebuilt before the next iteration.
    cell.stale = true;
    true
}
