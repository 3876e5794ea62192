//! The two schedules of an iteration: the one-worker loop ([`Bed::sequential`]) and the
//! slab schedule of several workers ([`Bed::sweep`]), which give the same bed, and the
//! pace by which a bed on several workers picks one of them each iteration.

use super::kernel::{centre_r2, list_contacts};
use super::neighbours::{listed_offset, Nb, PREFETCH_AHEAD};
use super::Bed;
use crate::grain::MOVES;

/// Beds with fewer particles run on one worker (small in debug builds, so that the
/// tests run several slabs).
pub(super) const PAR_MIN: usize = if cfg!(debug_assertions) { 16 } else { 256 };

/// How a bed with several workers picks, each iteration, between the slab schedule
/// ([`Bed::sweep`]) and the one-worker loop ([`Bed::sequential`]), which give the same
/// bed: by the wall time of recent iterations. The schedule picked is timed every
/// iteration (a running mean). The other is tried for one iteration, which replaces
/// its stale figure, once the wall time since its last try reaches `wait` times that
/// figure, or at once when the running mean of the pick exceeds it by `PACE_MARGIN`.
/// A try that beats the pick by the margin becomes the pick (and `wait` starts again
/// from `PACE_WAIT_MIN`); one that does not doubles `wait`, up to `PACE_WAIT_MAX`. So
/// on a quiet machine the tries cost well under 1 % of the run, and beside another
/// busy job, where a worker is often off its core and the other waits for it, the bed
/// goes on on one worker within a few iterations (formats/engine.md, "Threads on a
/// busy machine").
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Pace {
    /// Seconds per iteration of the slab schedule and of the one-worker loop (0: not
    /// measured yet).
    slab: f64,
    one: f64,
    /// The schedule picked (true: the slabs).
    slabs: bool,
    /// Wall seconds since the schedule not picked was last tried.
    since_try: f64,
    /// The multiple of the other schedule's figure to wait before trying it again.
    wait: f64,
    /// Tests: alternate the two schedules instead.
    alternate: bool,
    /// Iterations run on each schedule (slabs, one worker).
    runs: [u64; 2],
}

const PACE_WAIT_MIN: f64 = 16.0;
const PACE_WAIT_MAX: f64 = 256.0;
/// How much faster a schedule must be to replace the pick (against noisy iterations).
const PACE_MARGIN: f64 = 1.2;

impl Default for Pace {
    fn default() -> Pace {
        Pace {
            slab: 0.0,
            one: 0.0,
            slabs: true,
            since_try: 0.0,
            wait: PACE_WAIT_MIN,
            alternate: false,
            runs: [0; 2],
        }
    }
}

impl Pace {
    fn figure(&self, slab: bool) -> f64 {
        if slab {
            self.slab
        } else {
            self.one
        }
    }

    /// The schedule of the next iteration (true: the slabs) and whether it is a try of
    /// the one not picked.
    pub(super) fn pick(&self, t: u64) -> (bool, bool) {
        if self.alternate {
            return (t.is_multiple_of(2), false);
        }
        if self.slab == 0.0 {
            return (true, false);
        }
        if self.one == 0.0 {
            return (false, false);
        }
        let (picked, other) = (self.figure(self.slabs), self.figure(!self.slabs));
        if picked > PACE_MARGIN * other || self.since_try >= self.wait * other {
            (!self.slabs, true)
        } else {
            (self.slabs, false)
        }
    }

    /// Account an iteration of `secs` seconds on the schedule `slab` (`tried`: as a try
    /// of the one not picked).
    pub(super) fn record(&mut self, slab: bool, tried: bool, secs: f64) {
        self.runs[usize::from(!slab)] += 1;
        let e = if slab { &mut self.slab } else { &mut self.one };
        let first = *e == 0.0;
        *e = if tried || first {
            secs
        } else {
            *e + 0.25 * (secs - *e)
        };
        if first && self.slab > 0.0 && self.one > 0.0 {
            self.slabs = self.slab <= self.one;
        }
        if tried {
            if PACE_MARGIN * secs < self.figure(self.slabs) {
                self.slabs = slab;
                self.wait = PACE_WAIT_MIN;
            } else {
                self.wait = (2.0 * self.wait).min(PACE_WAIT_MAX);
            }
            self.since_try = 0.0;
        } else {
            self.since_try += secs;
        }
    }
}

/// What one worker of [`Bed::sweep`] did: per particle (in the order computed) its
/// move (`u8::MAX`: none) and whether it was quiet; the pair entries it computed;
/// checks of a particle of another slab that must be done first (a particle put off
/// counts its checks again each time it is tried), and particles put off.
#[derive(Debug)]
struct SlabWork {
    moves: Vec<(u32, u8, bool)>,
    entries: Vec<(u32, u32, [i32; 3])>,
    checks: u64,
    put_off: u64,
}

/// What a slab worker publishes of a particle near an edge once it has computed it:
/// its position, then the flag.
#[derive(Default)]
struct Published {
    p: [std::sync::atomic::AtomicI32; 3],
    done: std::sync::atomic::AtomicBool,
}

/// Sets the flag when dropped during a panic (a slab worker that fails stops the others
/// from waiting for it forever).
struct PanicSignal<'a>(&'a std::sync::atomic::AtomicBool);

impl Drop for PanicSignal<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    }
}

impl Bed {
    /// One iteration's contact analyses and moves on one worker: each particle in rank
    /// order is computed and moved at once (lists rebuilt right after the move).
    /// Returns the particles moved and those of them that fell without a computation.
    pub(super) fn sequential(&mut self) -> (usize, usize) {
        let (mut moved, mut falling) = (0, 0);
        for k in 0..self.order.len() {
            let i = self.order[k] as usize;
            if let Some(&next) = self.order.get(k + PREFETCH_AHEAD) {
                self.prefetch_list(next as usize);
            }
            if self.fall_skipped(i) {
                moved += 1;
                falling += 1;
            } else if self.process(i) {
                moved += 1;
            }
        }
        (moved, falling)
    }

    /// One iteration's contact analyses and moves on several workers (see "One
    /// iteration" and "Slab schedule" in `formats/engine.md`). The particles in provable
    /// free fall move first (they meet nobody this iteration). Every other particle
    /// belongs, for this iteration, to the worker of the x-slab its reference voxel is
    /// in; each worker takes its particles in rank order and computes them against its
    /// own copy of the positions, in which its particles move as they are computed. A
    /// particle near a slab edge is computed once each earlier-ranked particle of
    /// another slab that it may meet is done (a flag per particle), and reads their new
    /// positions; until then it is put off, with every later particle of its slab that
    /// may meet it, and the worker goes on with the others. So every particle sees
    /// exactly the positions it sees in the sequential order, for any number of
    /// workers. The moves then go into the cell grid and the z-profile in rank order,
    /// the pair entries the workers computed are stored, and the lists of the particles
    /// that drifted are rebuilt (see `refresh`).
    /// Returns the particles moved and those of them that fell without a computation.
    pub(super) fn sweep(&mut self) -> (usize, usize) {
        use std::sync::atomic::{AtomicBool, Ordering};
        const NOBODY: u32 = u32::MAX;
        const STAY: u8 = u8::MAX;
        let n = self.pos.len();
        let k = self.workers;
        debug_assert!(k > 1, "the sweep is the schedule of several workers");
        let lx = self.dims[0];
        let mut moved = 0;
        let mut falling = 0;
        for (r, &i) in self.order.iter().enumerate() {
            self.rank[i as usize] = r as u32;
        }
        // Slab o is x in [edge[o], edge[o + 1]) (o = floor(x k / lx)). Two bodies that
        // may meet this iteration (the `meet` bound: centres within `reach_a + reach_b
        // + 2 sqrt 3`) have reference voxels at most `ext_a + ext_b + 4` apart on x
        // (`reach <= ext + 1/2` and the centres are at most 1/2 off the reference
        // voxels, for either rule), so both are within `ext_a + ext_b + 3` of the edge
        // between them: the margin below leaves 3 voxels to spare. Every particle that
        // is waited for must be near an edge (its worker raises flags only for those).
        let edge: Vec<i32> = (0..=k)
            .map(|o| (o * lx as usize).div_ceil(k) as i32)
            .collect();
        let ext_max = self.cache.shapes.iter().map(|sh| sh.ext).max().unwrap_or(0);
        let mut owner = vec![NOBODY; n];
        let mut near_edge = vec![false; n];
        // A particle near an edge: its place on its worker's board.
        let mut slot = vec![NOBODY; n];
        let mut on_board = vec![0u32; k];
        let mut mine: Vec<Vec<u32>> = vec![Vec::with_capacity(n / k + 1); k];
        let mut active: Vec<u32> = Vec::with_capacity(n);
        // In particle order (the arrays read in turn, not at random): the falls, and
        // every other particle's slab and whether it is near an edge.
        for i in 0..n {
            if self.fall_skipped(i) {
                moved += 1;
                falling += 1;
                continue;
            }
            let x = self.pos[i][0];
            let o = ((x as i64 * k as i64) / lx as i64) as usize;
            owner[i] = o as u32;
            let margin = self.cache.shapes[self.shape_of[i]].ext + ext_max + 6;
            near_edge[i] = x - edge[o] <= margin || edge[o + 1] - 1 - x <= margin;
        }
        // In rank order: each worker's list and board.
        for &i in &self.order {
            let o = owner[i as usize];
            if o == NOBODY {
                continue;
            }
            let o = o as usize;
            if near_edge[i as usize] {
                slot[i as usize] = on_board[o];
                on_board[o] += 1;
            }
            mine[o].push(i);
            active.push(i);
        }
        // Per worker, its particles near an edge in rank order: the position and the
        // flag it publishes once it has computed one (each worker writes only its own
        // board, so that the workers do not write to the same cache lines).
        let board: Vec<Vec<Published>> = on_board
            .iter()
            .map(|&c| (0..c).map(|_| Published::default()).collect())
            .collect();
        let published = |j: usize| &board[owner[j] as usize][slot[j] as usize];
        let poisoned = AtomicBool::new(false);
        let this = &*self;
        let ns = this.cache.shapes.len();
        let work = |w: usize| -> SlabWork {
            // A worker that panics says so, so that the others stop waiting for it.
            let _guard = PanicSignal(&poisoned);
            let list = &mine[w];
            let mut out = SlabWork {
                moves: Vec::with_capacity(list.len()),
                entries: Vec::new(),
                checks: 0,
                put_off: 0,
            };
            // The worker's positions: its own particles move as they are computed;
            // another slab's particle is set, before each particle near an edge is
            // computed, to where that particle must see it.
            let mut view = this.upos.clone();
            // Particles put off (in rank order) with the particle of another slab
            // they wait for (`NOBODY`: put off because they may meet an earlier one).
            let mut later: std::collections::VecDeque<(u32, u32)> = Default::default();
            let mut put_off = vec![false; n];
            // Whether `i` may meet `j` (listed as `nb`) this iteration: centres within
            // one move of touching at the iteration start.
            let meets = |i: usize, nb: &Nb| {
                let s = this.shape_of[i];
                let d = listed_offset(nb, this.upos[nb.j as usize], this.upos[i]);
                let (off, _, meet) = this.touch[s * ns + nb.shape as usize];
                centre_r2(d, off) <= meet
            };
            // Before particle `i` near an edge is computed: the first earlier-ranked
            // particle of another slab that it may meet and that is not done yet, or
            // None when there is none; then `view` holds every other-slab particle
            // that `i` may meet where `i` must see it (moved if it ranks before `i`,
            // at its start if after).
            let ready = |i: usize, view: &mut Vec<[i32; 3]>, checks: &mut u64| -> Option<u32> {
                let ri = this.rank[i];
                for nb in &this.nbrs[i] {
                    let j = nb.j as usize;
                    let o = owner[j];
                    if o == w as u32 || o == NOBODY || !meets(i, nb) {
                        continue;
                    }
                    if this.rank[j] > ri {
                        view[j] = this.upos[j];
                        continue;
                    }
                    debug_assert!(near_edge[j], "{j}, waited for, is not near an edge");
                    *checks += 1;
                    let b = published(j);
                    if !b.done.load(Ordering::Acquire) {
                        return Some(j as u32);
                    }
                    let a = &b.p;
                    view[j] = [
                        a[0].load(Ordering::Relaxed),
                        a[1].load(Ordering::Relaxed),
                        a[2].load(Ordering::Relaxed),
                    ];
                }
                None
            };
            let compute = |i: usize, view: &mut Vec<[i32; 3]>, out: &mut SlabWork| {
                let s = this.shape_of[i];
                let up = this.upos[i];
                let touch = &this.touch[s * ns..(s + 1) * ns];
                let walls = this.wall_mask(s, this.pos[i][2]);
                let at = &*view;
                let entries = &mut out.entries;
                let (blocked, area) = list_contacts(
                    &this.nbrs[i],
                    |j| at[j],
                    up,
                    touch,
                    Some(walls),
                    |b, d| {
                        let (e, computed) = this.cache.lookup(s, b, d);
                        if computed {
                            entries.push((s as u32, b as u32, d));
                        }
                        e
                    },
                );
                #[cfg(debug_assertions)]
                {
                    // The neighbour list finds what a scan of every particle finds
                    // (about 20 particles an iteration, in turn).
                    let every = n / 20 + 1;
                    if i % every == this.t as usize % every {
                        let full = this.contacts_by_scan(i, at);
                        this.check_contacts(i, at, (blocked, area), full);
                    }
                }
                let (chosen, quiet) = this.decide(i, blocked, area);
                if let Some(m) = chosen {
                    let mv = MOVES[m];
                    view[i] = [up[0] + mv[0], up[1] + mv[1], up[2] + mv[2]];
                }
                if near_edge[i] {
                    let b = published(i);
                    for a in 0..3 {
                        b.p[a].store(view[i][a], Ordering::Relaxed);
                    }
                    b.done.store(true, Ordering::Release);
                }
                out.moves
                    .push((i as u32, chosen.map_or(STAY, |m| m as u8), quiet));
            };
            let mut q = 0;
            loop {
                // The particles put off, in rank order, as long as the first can go.
                while let Some(&(i, on)) = later.front() {
                    if on != NOBODY && !published(on as usize).done.load(Ordering::Acquire) {
                        break;
                    }
                    let i = i as usize;
                    if near_edge[i] {
                        if let Some(j) = ready(i, &mut view, &mut out.checks) {
                            later[0].1 = j;
                            break;
                        }
                    }
                    later.pop_front();
                    put_off[i] = false;
                    compute(i, &mut view, &mut out);
                }
                let Some(&i) = list.get(q) else {
                    let Some(&(_, on)) = later.front() else {
                        break;
                    };
                    // Nothing else to do: wait for the particle the first one waits for.
                    let mut spins = 0u32;
                    while !published(on as usize).done.load(Ordering::Acquire) {
                        assert!(
                            !poisoned.load(Ordering::Relaxed),
                            "another slab worker panicked"
                        );
                        if spins < 4096 {
                            std::hint::spin_loop();
                            spins += 1;
                        } else {
                            std::thread::yield_now();
                        }
                    }
                    continue;
                };
                q += 1;
                if let Some(&next) = list.get(q + PREFETCH_AHEAD - 1) {
                    this.prefetch_list(next as usize);
                }
                let i = i as usize;
                // A particle that may meet one put off waits behind it (it must see it
                // moved); one that waits for another slab is put off.
                let behind = !later.is_empty()
                    && this.nbrs[i]
                        .iter()
                        .any(|nb| put_off[nb.j as usize] && meets(i, nb));
                let on = if behind {
                    Some(NOBODY)
                } else if near_edge[i] {
                    ready(i, &mut view, &mut out.checks)
                } else {
                    None
                };
                match on {
                    Some(on) => {
                        out.put_off += 1;
                        later.push_back((i as u32, on));
                        put_off[i] = true;
                    }
                    None => compute(i, &mut view, &mut out),
                }
            }
            out
        };
        let slots: Vec<std::sync::Mutex<Option<SlabWork>>> =
            (0..k).map(|_| std::sync::Mutex::new(None)).collect();
        let job = |w: usize| {
            let out = work(w);
            *slots[w].lock().unwrap() = Some(out);
        };
        this.crew
            .as_ref()
            .expect("the slab workers' crew")
            .run(&job);
        let slabs: Vec<SlabWork> = slots
            .into_iter()
            .map(|m| m.into_inner().unwrap().expect("slab worker done"))
            .collect();
        let mut choice = vec![STAY; n];
        for slab in &slabs {
            for &(i, c, quiet) in &slab.moves {
                choice[i as usize] = c;
                self.lonely[i as usize] = quiet;
            }
            for &(a, b, d) in &slab.entries {
                self.cache.get(a as usize, b as usize, d);
            }
            self.diag.edge_checks += slab.checks;
            self.diag.put_off += slab.put_off;
        }
        self.diag.slab_iterations += 1;
        self.diag.near_edge += near_edge.iter().filter(|&&e| e).count() as u64;
        for &i in &active {
            let i = i as usize;
            if choice[i] != STAY {
                self.shift(i, MOVES[choice[i] as usize]);
                moved += 1;
            }
        }
        for &i in &active {
            let i = i as usize;
            if !self.falling[i] && self.drifted(i) {
                self.refresh(i);
            }
        }
        (moved, falling)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::bed::paper_spec;
    use crate::engine::PackParams;

    /// A bed on two workers whose iterations alternate between the slab schedule and
    /// the one-worker loop, as the pace may pick them, moves exactly as the bed of one
    /// worker (with debug assertions every contact analysis is also checked against a
    /// scan of the grid, so a list the other schedule left short would fail it).
    #[test]
    fn alternating_schedules_give_the_one_worker_bed() {
        let spec = paper_spec([24, 24, 90], &[(4, 10), (2, 40), (1, 40)]);
        let one_params = PackParams {
            seed: 5,
            threads: 1,
            ..Default::default()
        };
        let two_params = PackParams {
            threads: 2,
            ..one_params.clone()
        };
        let mut one = Bed::from_rsa(&one_params, &spec).unwrap();
        let mut two = Bed::from_rsa(&two_params, &spec).unwrap();
        two.pace.alternate = true;
        let mut moves = 0;
        for t in 0..300 {
            moves += one.step().moved;
            two.step();
            assert_eq!(one.pos, two.pos, "iteration {t}");
        }
        assert_eq!(two.pace.runs, [150, 150]);
        assert!(moves > 3000, "{moves} moves");
        two.check_no_overlap().unwrap();
    }

    /// The pace follows the load: slabs while they are faster, with rare tries of one
    /// worker; one worker within a few iterations once the slabs take 4x as long (a
    /// worker off its core); the slabs again once they are faster again. (Pure
    /// arithmetic on given iteration times: no clock.)
    #[test]
    fn pace_picks_the_faster_schedule_and_follows_the_load() {
        fn run(p: &mut Pace, slab: f64, one: f64, iterations: u64) -> [u64; 2] {
            let before = p.runs;
            for t in 0..iterations {
                let (s, tried) = p.pick(t);
                p.record(s, tried, if s { slab } else { one });
            }
            [p.runs[0] - before[0], p.runs[1] - before[1]]
        }
        let mut p = Pace::default();
        // Quiet: a try every 256 x 1.25 s at most, after the first doublings.
        let [_, tries] = run(&mut p, 1.0, 1.25, 100_000);
        assert!((300..=340).contains(&tries), "{tries} tries of one worker");
        // Busy: the running mean of the slabs (1.75 s after one iteration) passes 1.2 x
        // one worker's figure, whose try then wins; then only tries of the slabs, after
        // 16 x 4 s, 32 x 4 s, ... up to 256 x 4 s.
        let [slabs, _] = run(&mut p, 4.0, 1.0, 10_000);
        assert!((2..=20).contains(&slabs), "{slabs} slab iterations");
        // Quiet again: the next try (after at most 256 x 4 s) finds the slabs faster.
        let [_, ones] = run(&mut p, 1.0, 1.25, 10_000);
        assert!(ones <= 830, "{ones} one-worker iterations");
    }
}
