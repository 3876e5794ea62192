//! The contact kernels and the move decision: the contacts of a particle from its
//! neighbour list and the pair tables (paper 2.2, the D2 areas), then walls, forces
//! (Eq. 5-6), friction (Eq. 7) and the move (Eq. 8).

use super::neighbours::{listed_offset, Nb};
use super::Bed;
use crate::engine::random::{SLOT_TIE, SLOT_VIBRATION};
use crate::engine::shape::{shift_bit, PairEntry, Shape, FACE_BITS, REST_BIT};
use crate::grain::MOVES;

/// Mask of the 9 moves with the given z component.
const fn z_moves(mz: i32) -> u32 {
    let mut m = 0;
    let mut mx = -1;
    while mx <= 1 {
        let mut my = -1;
        while my <= 1 {
            m |= 1 << shift_bit(mx, my, mz);
            my += 1;
        }
        mx += 1;
    }
    m
}

/// The moves the floor blocks (`-z`), and those the top wall blocks (`+z`).
const FLOOR_MOVES: u32 = z_moves(-1);
const TOP_MOVES: u32 = z_moves(1);

/// Binned areas with a tabulated force factor (`Bed::force_factor`).
pub(super) const FORCE_FACTORS: usize = 4096;

/// `C_E sqrt(A / 6) s_v` (Eq. 5-6) for the binned area `a` (1/6 voxel units), in this
/// order of operations (the force is this times the Maxwell speed).
#[inline]
pub(in crate::engine) fn force_factor(ce: f64, sv: f64, a: usize) -> f64 {
    ce * (a as f64 / 6.0).sqrt() * sv
}

/// Mask of all 26 moves.
pub(in crate::engine) const ALL_MOVES: u32 = (1 << 26) - 1;

/// True when the mask blocks every move.
#[inline(always)]
pub(in crate::engine) fn caged(blocked: u32) -> bool {
    blocked & ALL_MOVES == ALL_MOVES
}

/// Index of the move `-z` in `MOVES`.
const DOWN: usize = 12;
/// Mask bits that can turn a grain's move away from `-z`: contacts on the x and y faces
/// (sideways forces, friction on z) and on the `-z` face (blocks `-z`, pushes up). A
/// contact on `+z` only pushes down; blocked diagonal moves matter only when the best
/// move is blocked.
pub(super) const DISTURB: u32 =
    FACE_BITS[0] | FACE_BITS[1] | FACE_BITS[2] | FACE_BITS[3] | FACE_BITS[5];

/// Per axis, the mask of the moves with a component along it.
pub(in crate::engine) const AXIS_MOVES: [u32; 3] = axis_moves();

const fn axis_moves() -> [u32; 3] {
    let mut out = [0u32; 3];
    let mut k = 0;
    while k < 26 {
        let m = MOVES[k];
        let mut a = 0;
        while a < 3 {
            if m[a] != 0 {
                out[a] |= 1 << k;
            }
            a += 1;
        }
        k += 1;
    }
    out
}

const INV_SQRT3: f64 = 0.577_350_269_189_625_8;

/// `MOVES` as floats.
pub(in crate::engine) const MOVES_F64: [[f64; 3]; 26] = {
    let mut out = [[0.0; 3]; 26];
    let mut k = 0;
    while k < 26 {
        out[k] = [MOVES[k][0] as f64, MOVES[k][1] as f64, MOVES[k][2] as f64];
        k += 1;
    }
    out
};

/// `1 / |n|` of each move of `MOVES`.
pub(in crate::engine) const INV_NORMS: [f64; 26] = {
    let mut out = [0.0; 26];
    let mut k = 0;
    while k < 26 {
        let m = MOVES[k];
        out[k] = match m[0].abs() + m[1].abs() + m[2].abs() {
            1 => 1.0,
            2 => std::f64::consts::FRAC_1_SQRT_2,
            _ => INV_SQRT3,
        };
        k += 1;
    }
    out
};

/// Neighbour-list entries per batch of [`for_candidates`].
const CANDIDATE_BATCH: usize = 32;

/// Call `f(shape, d)` for every entry of a neighbour list whose centre offset `d` from
/// `up` is within the entry's touch bound (the pairs whose masks can be non-zero), in
/// list order; stops at the first `None`. The bound test runs over a batch of entries
/// first, without branches, so that the table look-ups of `f` that follow do not wait
/// on one another.
#[inline(always)]
fn for_candidates(
    list: &[Nb],
    upos: impl Fn(usize) -> [i32; 3],
    up: [i32; 3],
    touch: &[(i32, i64, i64)],
    mut f: impl FnMut(usize, [i32; 3]) -> Option<()>,
) -> Option<()> {
    for chunk in list.chunks(CANDIDATE_BATCH) {
        // Bit `q`: entry `q` of the chunk is within its bound (a mask, not a list of
        // offsets: filling a 512-byte list for every contact analysis took ~3 % of the
        // benchmark's run time).
        let mut hits = 0u32;
        for (q, nb) in chunk.iter().enumerate() {
            let d = listed_offset(nb, upos(nb.j as usize), up);
            let (off, bound, _) = touch[nb.shape as usize];
            hits |= u32::from(centre_r2(d, off) <= bound) << q;
        }
        while hits != 0 {
            let nb = &chunk[hits.trailing_zeros() as usize];
            hits &= hits - 1;
            f(
                nb.shape as usize,
                listed_offset(nb, upos(nb.j as usize), up),
            )?;
        }
    }
    Some(())
}

/// The contacts of a particle from its neighbour list (see [`for_candidates`]): the
/// union of the masks of the listed bodies in touch and their D2 areas per face, with
/// `entry(shape, d)` the pair entry of a candidate. With `stop_caged = Some(walls)`, the
/// scan stops once the walls and the masks so far block every move (the particle is
/// caged; the rest of the mask and the areas are then not needed).
#[inline(always)]
pub(super) fn list_contacts(
    list: &[Nb],
    upos: impl Fn(usize) -> [i32; 3],
    up: [i32; 3],
    touch: &[(i32, i64, i64)],
    stop_caged: Option<u32>,
    mut entry: impl FnMut(usize, [i32; 3]) -> Option<PairEntry>,
) -> (u32, [u64; 6]) {
    let mut blocked = 0u32;
    let mut area = [0u64; 6];
    for_candidates(list, upos, up, touch, |b, d| {
        if let Some(e) = entry(b, d) {
            debug_assert!(e.mask & REST_BIT == 0, "a listed body overlaps");
            add_entry(&mut blocked, &mut area, &e);
            if stop_caged.is_some_and(|walls| caged(blocked | walls)) {
                return None;
            }
        }
        Some(())
    });
    (blocked, area)
}

/// `|2 v|^2` for the centre offset `v` of a body at reference offset `d` with the
/// doubled centre shift `off` of [`touch_bounds`] (compared with its bounds).
#[inline(always)]
pub(super) fn centre_r2(d: [i32; 3], off: i32) -> i64 {
    let v = [2 * d[0] + off, 2 * d[1] + off, 2 * d[2] + off];
    v[0] as i64 * v[0] as i64 + v[1] as i64 * v[1] as i64 + v[2] as i64 * v[2] as i64
}

/// Add a pair entry's mask to `blocked` and its areas to the blocked faces' sums.
#[inline(always)]
fn add_entry(blocked: &mut u32, area: &mut [u64; 6], e: &PairEntry) {
    if e.mask != 0 {
        *blocked |= e.mask;
        for k in 0..6 {
            if e.mask & FACE_BITS[k] != 0 {
                area[k] += e.area[k] as u64;
            }
        }
    }
}

/// Per shape pair `(a, b)` (index `a * n + b`): `(2 (centre_b - centre_a), bound, meet)`
/// such that two bodies whose centres are `v` apart can have a non-zero mask only if
/// `|2 v|^2 <= bound`. A mask bit needs two voxels at Chebyshev distance 1 or less, so
/// Euclidean distance `sqrt 3` or less, and every voxel is within `reach` of its
/// centre: `|v| <= reach_a + reach_b + sqrt 3`. `meet` is the same with one more move
/// of either body (`+ sqrt 3`): the slab schedule's wait test. Rounded up.
pub(super) fn touch_bounds(shapes: &[Shape]) -> Vec<(i32, i64, i64)> {
    let mut out = Vec::with_capacity(shapes.len() * shapes.len());
    for a in shapes {
        for b in shapes {
            let off = (2.0 * (b.centre - a.centre)).round() as i32;
            debug_assert_eq!(off as f64, 2.0 * (b.centre - a.centre));
            let r = a.reach + b.reach + 3f64.sqrt();
            let bound = (4.0 * r * r * (1.0 + 1e-9)).ceil() as i64 + 1;
            let r = r + 3f64.sqrt();
            let meet = (4.0 * r * r * (1.0 + 1e-9)).ceil() as i64 + 1;
            out.push((off, bound, meet));
        }
    }
    out
}

/// The paper's friction and move rule for one grain, shared by the bed and the cell.
/// Friction (Eq. 7, "stick-perp"): along each axis whose net force `f` is within the
/// budget `cof` times the perpendicular contact forces (`psum` of the other two axes)
/// the force is zeroed and the axis is stuck. The move (Eq. 8): the argmax of `F.n`
/// over the 26 unit moves, random ties (`tie`); if that move is `blocked`, the best
/// unblocked one with no component along a stuck axis.
#[inline]
pub(in crate::engine) fn decide_move(
    mut f: [f64; 3],
    psum: [f64; 3],
    cof: f64,
    blocked: u32,
    tie: impl Fn(usize) -> u64,
) -> Option<usize> {
    let ptot = psum[0] + psum[1] + psum[2];
    let mut stuck = [false; 3];
    for a in 0..3 {
        let budget = cof * (ptot - psum[a]);
        if f[a].abs() <= budget {
            f[a] = 0.0;
            stuck[a] = true;
        }
    }
    let mut sc = [0.0f64; 26];
    for k in 0..26 {
        let m = &MOVES_F64[k];
        sc[k] = (f[0] * m[0] + f[1] * m[1] + f[2] * m[2]) * INV_NORMS[k];
    }
    let mut chosen = best_move(&sc, ALL_MOVES, &tie);
    if let Some(k) = chosen {
        if blocked & (1 << k) != 0 {
            let mut eligible = ALL_MOVES & !blocked;
            for a in 0..3 {
                if stuck[a] {
                    eligible &= !AXIS_MOVES[a];
                }
            }
            chosen = best_move(&sc, eligible, &tie);
        }
    }
    chosen
}

/// The best of the `eligible` moves with the scores `sc` (Eq. 8): the highest score if
/// it is positive, and among moves of equal score the one with the highest tie key
/// (`tie(k)`; the first of equal keys); none when the first eligible score is NaN.
/// Keys are drawn only for exact ties. The same choice as a running comparison in move
/// order.
#[inline(always)]
pub(in crate::engine) fn best_move(
    sc: &[f64; 26],
    eligible: u32,
    tie: impl Fn(usize) -> u64,
) -> Option<usize> {
    if eligible == 0 || sc[eligible.trailing_zeros() as usize].is_nan() {
        // (A NaN first eligible score stays the best of a running comparison, and is
        // not positive; later NaN scores never win. Only forces that overflow to
        // infinity give NaN scores.)
        return None;
    }
    let mut best = f64::NEG_INFINITY;
    for k in 0..26 {
        let v = if eligible >> k & 1 != 0 {
            sc[k]
        } else {
            f64::NEG_INFINITY
        };
        best = if v > best { v } else { best };
    }
    if best <= 0.0 {
        return None;
    }
    let mut ties = 0u32;
    for k in 0..26 {
        ties |= ((sc[k] == best) as u32) << k;
    }
    ties &= eligible;
    let first = ties.trailing_zeros() as usize;
    ties &= ties - 1;
    if ties == 0 {
        return Some(first);
    }
    let (mut bk, mut bt) = (first, tie(first));
    while ties != 0 {
        let k = ties.trailing_zeros() as usize;
        ties &= ties - 1;
        let tk = tie(k);
        if tk > bt {
            (bk, bt) = (k, tk);
        }
    }
    Some(bk)
}

impl Bed {
    /// The exact free-fall skip of both schedules: a grain certified to fall this
    /// iteration moves -z without its contact analysis (debug builds compute it and
    /// check that the move would be -z). Returns whether it fell.
    pub(super) fn fall_skipped(&mut self, i: usize) -> bool {
        if !(self.falling[i] && self.fall_until[i] > self.t) {
            return false;
        }
        debug_assert!(self.pos[i][2] + self.cache.shapes[self.shape_of[i]].lo[2] >= 1);
        #[cfg(debug_assertions)]
        {
            let (b, a) = self.contacts_by_grid(i);
            assert_eq!(
                self.decide(i, b, a).0,
                Some(DOWN),
                "falling {i} would not fall"
            );
        }
        self.apply_move(i, [0, 0, -1]);
        true
    }

    /// Contacts, forces, friction and the move of one particle. Returns true if it moved.
    pub(super) fn process(&mut self, i: usize) -> bool {
        let (blocked, area) = self.contacts_of(i);
        #[cfg(debug_assertions)]
        {
            // The neighbour list finds what a scan of the cell grid finds.
            let full = self.contacts_by_grid(i);
            self.check_contacts(i, &self.upos, (blocked, area), full);
        }
        let (chosen, quiet) = self.decide(i, blocked, area);
        self.lonely[i] = quiet;
        match chosen {
            Some(k) => {
                self.apply_move(i, MOVES[k]);
                true
            }
            None => false,
        }
    }

    /// Union of the masks of the bodies in touch with particle `i` and their D2 areas
    /// on the blocked faces, from its neighbour list; the scan stops once the walls and
    /// the masks so far block every move (then the particle is caged, and
    /// [`Bed::decide`] needs neither the rest of the mask nor the areas).
    #[inline]
    fn contacts_of(&mut self, i: usize) -> (u32, [u64; 6]) {
        let s = self.shape_of[i];
        let walls = self.wall_mask(s, self.pos[i][2]);
        let ns = self.cache.shapes.len();
        let cache = &mut self.cache;
        let upos = &self.upos;
        list_contacts(
            &self.nbrs[i],
            |j| upos[j],
            upos[i],
            &self.touch[s * ns..(s + 1) * ns],
            Some(walls),
            |b, d| cache.get(s, b, d),
        )
    }

    /// Checks (debug builds) the contacts `found` that the list scan of particle `i`
    /// gave (at the positions `view`) against `full`, a complete scan of the grid or of
    /// every particle: the whole list, without the early stop, must give `full`, and
    /// `found` must be the same or, when the scan stopped early, caged as `full` is.
    #[cfg(debug_assertions)]
    pub(super) fn check_contacts(
        &self,
        i: usize,
        view: &[[i32; 3]],
        found: (u32, [u64; 6]),
        full: (u32, [u64; 6]),
    ) {
        let s = self.shape_of[i];
        let ns = self.cache.shapes.len();
        let whole = list_contacts(
            &self.nbrs[i],
            |j| view[j],
            view[i],
            &self.touch[s * ns..(s + 1) * ns],
            None,
            |b, d| self.cache.lookup(s, b, d).0,
        );
        assert_eq!(whole, full, "neighbour list of {i} incomplete");
        let walls = self.wall_mask(s, self.pos[i][2]);
        if caged(found.0 | walls) {
            assert!(
                caged(full.0 | walls) && found.0 & !full.0 == 0,
                "the early stop of {i} is wrong"
            );
        } else {
            assert_eq!(found, full, "the list scan of {i} stopped early");
        }
    }

    /// [`Bed::contacts_of`] by a scan of the cell grid (debug checks).
    #[cfg(debug_assertions)]
    fn contacts_by_grid(&mut self, i: usize) -> (u32, [u64; 6]) {
        let s = self.shape_of[i];
        let p = self.pos[i];
        let id = i as u32;
        let cache = &mut self.cache;
        let ext = cache.shapes[s].ext;
        let (mut b2, mut a2) = (0u32, [0u64; 6]);
        self.grid
            .query(&self.pos, p, ext, super::INTERACT_GAP, |r, d| {
                if r.id == id && d == [0, 0, 0] {
                    return;
                }
                if let Some(e) = cache.get(s, r.shape as usize, d) {
                    add_entry(&mut b2, &mut a2, &e);
                }
            });
        (b2, a2)
    }

    /// The moves of a particle of shape `s` at height `z` that the floor and the top wall
    /// block.
    #[inline(always)]
    pub(super) fn wall_mask(&self, s: usize, z: i32) -> u32 {
        let sh = &self.cache.shapes[s];
        let mut m = 0;
        if z + sh.lo[2] == 0 {
            m |= FLOOR_MOVES;
        }
        if z + sh.hi[2] == self.dims[2] - 1 {
            m |= TOP_MOVES;
        }
        m
    }

    /// Walls, forces, friction and the choice of move of particle `i` given its contacts
    /// (no state changes): the move index, and whether the particle was quiet (a
    /// candidate for free fall: no wall, no contact that pushes it other than from
    /// above, and it chose `-z`).
    #[inline]
    pub(super) fn decide(
        &self,
        i: usize,
        mut blocked: u32,
        mut area: [u64; 6],
    ) -> (Option<usize>, bool) {
        let s = self.shape_of[i];
        let p = self.pos[i];
        let id = i as u32;
        let t = self.t;
        let disturbed = blocked & DISTURB != 0;
        let sh = &self.cache.shapes[s];
        let walls = self.wall_mask(s, p[2]);
        let wall = walls != 0;
        blocked |= walls;
        if caged(blocked) {
            // Caged: every move is blocked, so none is made whatever the forces (the
            // noise is a pure function of (t, id, slot): not drawing it changes nothing).
            return (None, false);
        }
        if walls & FLOOR_MOVES != 0 {
            area[5] += sh.floor_area[5] as u64;
        }
        if walls & TOP_MOVES != 0 {
            area[4] += sh.top_area[4] as u64;
        }
        // Forces: gravity, vibration, pseudo-Hertz contacts (Eq. 5-6).
        let g = self.gforce[s];
        let mut f = [0.0, 0.0, -g];
        let vib = self.params.vibration * g;
        let noise = self.noise.at(t);
        if vib > 0.0 {
            let dir = (noise.bits(id, SLOT_VIBRATION) % 4) as usize;
            f[dir / 2] += if dir.is_multiple_of(2) { vib } else { -vib };
        }
        let (ce, sv) = self.params.effective_ce_sv();
        let mut psum = [0.0f64; 3];
        if ce * sv > 0.0 {
            for k in 0..6 {
                if blocked & FACE_BITS[k] != 0 && area[k] > 0 {
                    let a = area[k] as usize;
                    let factor = match self.force_factor.get(a) {
                        Some(&v) => v,
                        None => force_factor(ce, sv, a),
                    };
                    let pk = factor * noise.speed(id, k);
                    let ax = k / 2;
                    f[ax] += if k % 2 == 0 { -pk } else { pk };
                    psum[ax] += pk;
                }
            }
        }
        let chosen = decide_move(f, psum, self.params.cof, blocked, |k| {
            noise.bits(id, SLOT_TIE + k as u32)
        });
        (chosen, !disturbed && !wall && chosen == Some(DOWN))
    }

    /// [`Bed::contacts_by_grid`] by a scan of every particle and its periodic images at
    /// the positions `view` (debug checks of the sweep, whose cell grid lags).
    #[cfg(debug_assertions)]
    pub(super) fn contacts_by_scan(&self, i: usize, view: &[[i32; 3]]) -> (u32, [u64; 6]) {
        let s = self.shape_of[i];
        let (lx, ly) = (self.dims[0], self.dims[1]);
        let (mut b2, mut a2) = (0u32, [0u64; 6]);
        for j in 0..self.pos.len() {
            if j == i {
                continue;
            }
            let dx = (view[j][0] - view[i][0]).rem_euclid(lx);
            let dy = (view[j][1] - view[i][1]).rem_euclid(ly);
            let dz = view[j][2] - view[i][2];
            for x in [dx - lx, dx] {
                for y in [dy - ly, dy] {
                    if let (Some(e), _) = self.cache.lookup(s, self.shape_of[j], [x, y, dz]) {
                        add_entry(&mut b2, &mut a2, &e);
                    }
                }
            }
        }
        (b2, a2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `best_move` picks what a running comparison in move order picks (the rule as
    /// first written: a higher score replaces the best, an equal one replaces it when
    /// its tie key is higher), on scores with many exact ties, signed zeros and some
    /// NaN.
    #[test]
    fn best_move_agrees_with_a_running_comparison() {
        fn running(sc: &[f64; 26], eligible: u32, tie: impl Fn(usize) -> u64) -> Option<usize> {
            let mut best: Option<(usize, f64)> = None;
            for k in (0..26).filter(|k| eligible >> k & 1 != 0) {
                best = match best {
                    None => Some((k, sc[k])),
                    Some((bk, bs)) if sc[k] > bs || (sc[k] == bs && tie(k) > tie(bk)) => {
                        Some((k, sc[k]))
                    }
                    b => b,
                };
            }
            best.filter(|b| b.1 > 0.0).map(|b| b.0)
        }
        let mut x = 0x1234_5678_9abc_def0u64;
        let mut next = || {
            x = crate::rng::splitmix64(x);
            x
        };
        let values = [-1.5, -0.0, 0.0, 0.5, 1.0, 1.0 + f64::EPSILON, 2.0, f64::NAN];
        let mut ties_seen = 0;
        for _ in 0..20_000 {
            let sc: [f64; 26] = std::array::from_fn(|_| {
                // NaN in one case of 64.
                let v = next();
                values[if v % 64 == 0 { 7 } else { (v % 7) as usize }]
            });
            let eligible = (next() as u32) & ALL_MOVES;
            let keys: [u64; 26] = std::array::from_fn(|_| next() % 4);
            let tie = |k: usize| keys[k];
            let got = best_move(&sc, eligible, tie);
            assert_eq!(
                got,
                running(&sc, eligible, tie),
                "{sc:?} {eligible:#x} {keys:?}"
            );
            if let Some(k) = got {
                ties_seen += (0..26)
                    .filter(|&j| eligible >> j & 1 != 0 && sc[j] == sc[k])
                    .count()
                    - 1;
            }
        }
        assert!(ties_seen > 10_000, "the cases exercise ties: {ties_seen}");
    }
}
