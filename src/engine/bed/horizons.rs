//! Free-fall horizons: the iterations during which a grain provably falls one voxel
//! an iteration without meeting anything, so that its move is not computed (exact:
//! the bed is the same with and without).

use super::kernel::DISTURB;
use super::neighbours::listed_offset;
use super::{Bed, Diag, INTERACT_GAP};
use crate::engine::grid::Lists;
use crate::engine::shape::{separation, Shape, REST_BIT};

/// Iterations before an isolation test that failed is tried again.
const RETRY: u64 = 8;
/// Widest isolation search (gap between bounding boxes).
pub(super) const ISO_GAP_MAX: i32 = 40;
/// The narrow isolation search tried first (see `Bed::horizon_gaps`).
const HORIZON_GAP_NARROW: i32 = 8;

/// The longest horizon a search of gap `gap` can certify: a body beyond it is at a
/// separation of `gap + 1` or more on some axis, clear for `(gap + 1 - 3) / 2 + 1`
/// iterations or more (`clear_for`).
#[inline]
fn horizon_cap(gap: i32) -> u64 {
    ((gap + 1 - 3) / 2 + 1) as u64
}

/// Fewer free-fall candidates than this have their horizons computed on the calling
/// thread (about 135 an iteration on the benchmark: in parallel they took 1.56 s
/// against 1.06 s here, the pool's wake-ups and spinning costing more than the work).
const PAR_HORIZONS_MIN: usize = if cfg!(debug_assertions) { 4 } else { 1024 };

/// How a horizon search that ended at a gap ended (the diagnostic counts).
#[derive(Debug, Clone, Copy)]
enum Outcome {
    /// The search granted a horizon (of at least 1).
    Certified,
    /// A falling body near it is no compatible co-faller.
    NearFalling,
    /// An active body near it is not clear of it for one iteration.
    NearActive,
}

/// A horizon computed in parallel: the horizon, the partners and the diagnostic counts.
#[derive(Debug)]
struct Horizon {
    h: u64,
    partners: Vec<(u32, u32, u64)>,
    diag: Diag,
}

/// Iterations during which a falling particle stays provably clear of an active body
/// at separations `sep` (`other_above`: the body is above on z): the separation on an
/// axis shrinks by at most 1 per iteration on x and y, 2 on z from below, never from
/// above. 0 = not clear now.
#[inline]
fn clear_for(sep: [i32; 3], other_above: bool) -> u64 {
    let mut best = 0u64;
    for &s in &sep[..2] {
        if s >= 3 {
            best = best.max((s - 2) as u64);
        }
    }
    if sep[2] >= 3 {
        if other_above {
            return u64::MAX;
        }
        best = best.max(((sep[2] - 3) / 2 + 1) as u64);
    }
    best
}

/// Euclidean slack of a pair: centre distance minus both reaches minus the diagonal of
/// a 2-voxel Chebyshev gap. Positive slack means the bodies are at Chebyshev distance 3
/// or more.
#[inline]
fn slack(a: &Shape, b: &Shape, d: [i32; 3]) -> f64 {
    let off = b.centre - a.centre;
    let v = [d[0] as f64 + off, d[1] as f64 + off, d[2] as f64 + off];
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() - a.reach - b.reach - 2.0 * 3f64.sqrt()
}

/// Iterations a falling body `a` stays provably clear of an active body `b` at offset
/// `d`: the better of the per-axis bound and the Euclidean one (the relative
/// displacement per iteration is at most sqrt(6)).
#[inline]
fn pair_clear(a: &Shape, b: &Shape, d: [i32; 3]) -> u64 {
    let sep = separation(a, b, d);
    let above = d[2] + b.lo[2] - a.hi[2] >= a.lo[2] - d[2] - b.hi[2];
    let axis = clear_for(sep, above);
    let sl = slack(a, b, d) - 1e-9;
    let eu = if sl > 0.0 {
        (sl / 6f64.sqrt()).ceil() as u64
    } else {
        0
    };
    axis.max(eu)
}

/// The four pair entries that decide whether two falling bodies are compatible
/// co-fallers (`j` of shape `sj` at `d` from `i` of shape `si`; see
/// [`Bed::cofall_ok_ro`]): `j` at `d` and `d - z` from `i`, `i` at `-d` and `-d - z`
/// from `j`.
fn cofall_entries(si: usize, sj: usize, d: [i32; 3]) -> [(usize, usize, [i32; 3]); 4] {
    [
        (si, sj, d),
        (si, sj, [d[0], d[1], d[2] - 1]),
        (sj, si, [-d[0], -d[1], -d[2]]),
        (sj, si, [-d[0], -d[1], -d[2] - 1]),
    ]
}

/// Two co-falling bodies are at Chebyshev distance 3 or more.
#[inline]
fn static_clear(a: &Shape, b: &Shape, d: [i32; 3]) -> bool {
    separation(a, b, d).iter().any(|&v| v >= 3) || slack(a, b, d) > 1e-9
}

impl Bed {
    /// Particle `i` leaves provable free fall.
    fn stop_falling(&mut self, i: usize) {
        self.falling[i] = false;
        self.grid
            .set_falling(i as u32, self.shape_of[i], self.pos[i], false);
        self.refresh(i);
    }

    /// The bodies that can bound the horizon of candidate `i` (shape `s`, at `p`): the
    /// active ones (with the candidates that are not falling) within `gap`, and the
    /// falling ones (with the falling candidates, whose horizon ends now) within
    /// `INTERACT_GAP`. A falling body that falls on and has a separation of 3 or more
    /// on some axis is a compatible co-faller (`static_clear`) and never acts. A
    /// falling candidate `j` further away is not seen, so it is no partner of `i`: if
    /// it fails, its `clamp` bounds `i` (falling by then) by the same `pair_clear`
    /// that the partner bound would have applied, and transitively; if it falls on,
    /// the two are co-fallers. In the RSA cloud a twentieth of the grains are
    /// candidates at every iteration, so seeing them all in the wide search was its
    /// main cost.
    fn gather_for_horizon(
        &self,
        s: usize,
        p: [i32; 3],
        i: usize,
        gap: i32,
        out: &mut Vec<(u32, [i32; 3])>,
    ) {
        debug_assert!(
            gap <= self.iso_gap,
            "clamp searches iso_gap: no wider horizon search"
        );
        let id = Some(i as u32);
        self.gather(Lists::Active, s, p, gap, out, id);
        self.gather(Lists::Falling, s, p, INTERACT_GAP, out, id);
    }

    /// True when two bodies that both fall, `j` at offset `d` from `i` at the start of
    /// an iteration, cannot turn each other's move away from `-z`, whichever of the two
    /// moves first: at `i`'s turn `j` is at `d` or `d - z`, at `j`'s turn `i` is at `-d`
    /// or `-d - z`, and none of these four masks holds a `DISTURB` bit. (Both move `-z`
    /// every iteration, so `d` is the same at every iteration start.)
    /// The pair cache is read, not filled: when an entry this needs is missing, the
    /// pair goes to `missing` and the answer is `fallback` ([`Bed::horizon`] fills the
    /// entries of [`cofall_entries`] and asks again).
    fn cofall_ok_ro(
        &self,
        si: usize,
        sj: usize,
        d: [i32; 3],
        missing: &mut Vec<(usize, usize, [i32; 3])>,
        fallback: bool,
    ) -> bool {
        if static_clear(&self.cache.shapes[si], &self.cache.shapes[sj], d) {
            return true;
        }
        let mut mask = 0;
        for (a, b, o) in cofall_entries(si, sj, d) {
            match self.cache.peek(a, b, o) {
                Some(e) => mask |= e.map_or(0, |e| e.mask),
                None => {
                    missing.push((si, sj, d));
                    return fallback;
                }
            }
        }
        mask & (DISTURB | REST_BIT) == 0
    }

    /// The horizon of candidate `i` without changing anything: returns it and pushes
    /// the partners to `partners` (see [`Bed::horizon`]) and the diagnostic counts to
    /// `diag`. The result holds only when `missing` is still empty on return: else
    /// the pairs whose entries were missing are in it (all those the search needed),
    /// and the search is to be redone once they are filled.
    fn horizon_scan(
        &self,
        i: usize,
        nb: &mut Vec<(u32, [i32; 3])>,
        partners: &mut Vec<(u32, u32, u64)>,
        missing: &mut Vec<(usize, usize, [i32; 3])>,
        diag: &mut Diag,
    ) -> u64 {
        let s = self.shape_of[i];
        let p = self.pos[i];
        let t = self.t;
        let sh = &self.cache.shapes[s];
        let zb = p[2] + sh.lo[2];
        let zt = p[2] + sh.hi[2];
        diag.horizon_tries += 1;
        if zb < 2 || zt > self.dims[2] - 2 {
            diag.failed_at_wall += 1;
            return 0;
        }
        if self.listed_blocker(i) {
            diag.failed_near_active += 1;
            return 0;
        }
        let start = partners.len();
        let mut h = 0;
        for gap in self.horizon_gaps() {
            let cap = horizon_cap(gap);
            h = ((zb - 1) as u64).min(cap);
            let mut why = Outcome::Certified;
            partners.truncate(start);
            nb.clear();
            self.gather_for_horizon(s, p, i, gap, nb);
            for &(j, d) in nb.iter() {
                let j = j as usize;
                let sj = self.shape_of[j];
                if self.falling[j] && self.fall_until[j] > t {
                    // A missing entry counts as compatible: the scan goes on and
                    // finds the other missing entries (the result is void anyway).
                    if !self.cofall_ok_ro(s, sj, d, missing, true) {
                        why = Outcome::NearFalling;
                        h = 0;
                        break;
                    }
                } else {
                    let shapes = &self.cache.shapes;
                    let c = pair_clear(&shapes[s], &shapes[sj], d);
                    if c < h
                        && j != i
                        && self.cand[j]
                        && self.cofall_ok_ro(s, sj, d, missing, false)
                    {
                        partners.push((j as u32, i as u32, c));
                    } else {
                        h = h.min(c);
                        if h == 0 {
                            why = Outcome::NearActive;
                            break;
                        }
                    }
                }
            }
            if h < cap || gap == self.iso_gap {
                match why {
                    Outcome::Certified => diag.certified += 1,
                    Outcome::NearFalling => diag.failed_near_falling += 1,
                    Outcome::NearActive => diag.failed_near_active += 1,
                }
                if h >= 1 {
                    diag.horizon_sum += h;
                }
                break;
            }
        }
        h
    }

    /// [`Bed::horizon`] without changing anything (`None`: a pair entry is missing).
    fn horizon_ro(&self, i: usize) -> Option<Horizon> {
        let mut out = Horizon {
            h: 0,
            partners: Vec::new(),
            diag: Diag::default(),
        };
        let mut missing = Vec::new();
        out.h = self.horizon_scan(
            i,
            &mut Vec::new(),
            &mut out.partners,
            &mut missing,
            &mut out.diag,
        );
        missing.is_empty().then_some(out)
    }

    /// A cheap sufficient test that the horizon of candidate `i` is 0, from its
    /// neighbour list before the grid searches: an active body that is not itself a
    /// candidate and is not clear of `i` even for one iteration (`pair_clear` 0). The
    /// query would find that body at the same offset and set the horizon to 0 (it can
    /// be no co-falling partner: only candidates are), so the result is the same; the
    /// partners the query would have recorded for `i` have no effect once its horizon
    /// is 0. Falling particles' lists are not kept up to date: not used for them.
    fn listed_blocker(&self, i: usize) -> bool {
        if self.falling[i] {
            return false;
        }
        let t = self.t;
        let shapes = &self.cache.shapes;
        let a = &shapes[self.shape_of[i]];
        let up = self.upos[i];
        self.nbrs[i].iter().any(|nb| {
            let j = nb.j as usize;
            if self.cand[j] || (self.falling[j] && self.fall_until[j] > t) {
                return false;
            }
            let d = listed_offset(nb, self.upos[j], up);
            pair_clear(a, &shapes[nb.shape as usize], d) == 0
        })
    }

    /// Horizon of candidate `i` at the start of iteration `t` (0: it cannot fall now).
    /// Other candidates that can fall with `i` at their present offset (a falling one
    /// only within `INTERACT_GAP`, see [`Bed::gather_for_horizon`]) are not counted but
    /// pushed to `partners` with the bound that applies if they do not fall. The search
    /// is [`Bed::horizon_scan`], redone after filling the pair entries it found missing
    /// (each round fills at least one, and the bed does not change between rounds).
    fn horizon(&mut self, i: usize, partners: &mut Vec<(u32, u32, u64)>) -> u64 {
        let mut nb = std::mem::take(&mut self.scratch);
        let mut missing = Vec::new();
        let start = partners.len();
        loop {
            let mut diag = Diag::default();
            let h = self.horizon_scan(i, &mut nb, partners, &mut missing, &mut diag);
            if missing.is_empty() {
                self.diag.add(&diag);
                self.scratch = nb;
                return h;
            }
            partners.truncate(start);
            for (si, sj, d) in missing.drain(..) {
                for (a, b, o) in cofall_entries(si, sj, d) {
                    self.cache.get(a, b, o);
                }
            }
        }
    }

    /// The search gaps of a horizon, narrow first: when the narrow search finds a
    /// horizon below its cap, every body beyond it is clear for at least the cap, more
    /// than the horizon found (and is no partner that matters), so the wide search
    /// would find the same horizon and the same partners below it. In a settled bed most candidates (grains dropping
    /// through the pores) end at the narrow search.
    #[inline]
    fn horizon_gaps(&self) -> impl Iterator<Item = i32> {
        let narrow = HORIZON_GAP_NARROW.min(self.iso_gap);
        std::iter::once(narrow).chain((narrow < self.iso_gap).then_some(self.iso_gap))
    }

    /// Particle `i` just stopped falling: bound the horizons of the falling bodies near
    /// it, which counted it as co-moving (or, if it was a falling candidate more than
    /// `INTERACT_GAP` away, did not see it: this bound stands in for the partner bound;
    /// the search gap of `clamp`, `iso_gap`, is the widest horizon search).
    fn clamp(&mut self, i: usize, work: &mut Vec<usize>) {
        let s = self.shape_of[i];
        let p = self.pos[i];
        let t = self.t;
        let mut nb = Vec::new();
        self.gather(Lists::Falling, s, p, self.iso_gap, &mut nb, Some(i as u32));
        for &(j, d) in &nb {
            let j = j as usize;
            if !(self.falling[j] && self.fall_until[j] > t) {
                continue;
            }
            let shapes = &self.cache.shapes;
            let c = pair_clear(&shapes[self.shape_of[j]], &shapes[s], [-d[0], -d[1], -d[2]]);
            let until = t.saturating_add(c);
            if until < self.fall_until[j] {
                self.fall_until[j] = until;
                if c == 0 {
                    self.stop_falling(j);
                    self.next_try[j] = t + RETRY;
                    work.push(j);
                }
            }
        }
    }

    /// Start, renew or end provable free fall at the start of iteration `t`.
    ///
    /// Candidates: falling particles whose horizon ends now, and quiet particles (last
    /// computed move `-z` with no disturbing contact) due for a try. Every candidate's
    /// horizon is bounded by the floor, by the active bodies near it (`pair_clear`) and
    /// requires every falling body near it to be a compatible co-faller (`cofall_ok_ro`).
    /// Candidates that are compatible co-fallers of each other are certified together:
    /// when one fails, the bound of the pair applies to the other, transitively (a
    /// falling candidate is a partner only within `INTERACT_GAP`). A falling particle
    /// that is not renewed clamps the falling bodies near it, which also bounds the
    /// candidates that did not see it. With `parallel`, the horizons of many
    /// candidates are computed by the bed's crew.
    pub(super) fn update_horizons(&mut self, parallel: bool) {
        if !self.skip {
            return;
        }
        let t = self.t;
        let n = self.pos.len();
        let mut cands: Vec<u32> = Vec::new();
        for i in 0..n {
            let c = if self.falling[i] {
                self.fall_until[i] <= t
            } else {
                self.lonely[i] && self.next_try[i] <= t
            };
            if c {
                cands.push(i as u32);
                self.cand[i] = true;
            }
        }
        let mut hs = vec![0u64; n];
        let mut partners: Vec<(u32, u32, u64)> = Vec::new();
        let crew = self.crew.as_ref();
        if let Some(crew) = crew.filter(|_| parallel && cands.len() >= PAR_HORIZONS_MIN) {
            // Read-only horizons in parallel; one that needs a missing pair entry is
            // recomputed here (same result, fills the cache).
            let mut res: Vec<Option<Horizon>> = Vec::new();
            crew.map_into(&cands, |i| self.horizon_ro(i), &mut res);
            for (k, r) in res.into_iter().enumerate() {
                let i = cands[k] as usize;
                match r {
                    Some(r) => {
                        hs[i] = r.h;
                        partners.extend(r.partners);
                        self.diag.add(&r.diag);
                    }
                    None => hs[i] = self.horizon(i, &mut partners),
                }
            }
        } else {
            for &i in &cands {
                let i = i as usize;
                hs[i] = self.horizon(i, &mut partners);
            }
        }
        // partners: (partner j, candidate k, bound on k if j does not fall); failures
        // propagate from j to k.
        partners.sort_unstable();
        let mut failed: Vec<u32> = cands
            .iter()
            .copied()
            .filter(|&i| hs[i as usize] == 0)
            .collect();
        while let Some(f) = failed.pop() {
            let lo = partners.partition_point(|e| e.0 < f);
            let mut q = lo;
            while q < partners.len() && partners[q].0 == f {
                let (_, k, c) = partners[q];
                let k = k as usize;
                if hs[k] > 0 && c < hs[k] {
                    hs[k] = c;
                    if c == 0 {
                        failed.push(k as u32);
                    }
                }
                q += 1;
            }
        }
        // Every certified candidate enters the falling lists, and every falling
        // candidate that failed is pushed to `work`, before any `clamp` runs: the clamps
        // must reach the candidates certified now (they stand in for the partner bounds
        // of falling candidates further than `INTERACT_GAP`).
        let mut work = Vec::new();
        for &i in &cands {
            let i = i as usize;
            self.cand[i] = false;
            let h = hs[i];
            if h >= 1 {
                self.falling[i] = true;
                self.fall_until[i] = t + h;
                self.grid
                    .set_falling(i as u32, self.shape_of[i], self.pos[i], true);
            } else if self.falling[i] {
                self.stop_falling(i);
                self.next_try[i] = t + RETRY;
                work.push(i);
            } else {
                self.next_try[i] = t + RETRY;
            }
        }
        while let Some(a) = work.pop() {
            self.clamp(a, &mut work);
        }
    }
}
