//! The bed state and one iteration of the engine. See the module doc of
//! [`crate::engine`] and `formats/engine.md`.
//!
//! - [`setup`]: building a bed (RSA cloud, given grains, checkpoint) and its state;
//! - [`neighbours`]: the neighbour lists;
//! - [`kernel`]: the contact kernels and the move decision;
//! - [`slabs`]: the one-worker loop, the slab schedule and the pace between them;
//! - [`crew`]: the threads of the slab schedule;
//! - [`horizons`]: free-fall horizons;
//! - [`stop`]: the stop rule, the run loop and the measures.

mod crew;
mod horizons;
mod kernel;
mod neighbours;
mod setup;
mod slabs;
mod stop;

pub(in crate::engine) use kernel::{caged, decide_move, force_factor};
pub(in crate::engine) use setup::body_shape;

use super::cache::PairCache;
use super::grid::{Grid, Lists};
use super::random::{shuffle, Noise};
use super::shape::separation;
use super::{BedSpec, BodyClass, ClassCount, PackParams, StopReason};
use crew::Crew;
use neighbours::{Nb, SKIN};
use slabs::{Pace, PAR_MIN};

/// Gap (in voxels, per axis, between bounding boxes) within which two bodies can
/// interact: dilated bodies overlap only if their boxes are at most 2 voxels apart.
const INTERACT_GAP: i32 = 2;

/// What one iteration did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepStats {
    /// The iteration just completed (1-based).
    pub iteration: u64,
    /// Particles that moved.
    pub moved: usize,
    /// Particles that were in provable free fall (their move was not computed).
    pub falling: usize,
    /// Bulk packing fraction after the iteration (window rule of
    /// [`Measures`](crate::engine::Measures)).
    pub phi_bulk: f64,
    /// Mean reference-voxel height.
    pub mean_height: f64,
}

/// Diagnostic counters of a bed (they do not change what the engine computes).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Diag {
    /// Free-fall horizon searches.
    pub horizon_tries: u64,
    /// Searches that failed at a wall (the floor or the top wall is near).
    pub failed_at_wall: u64,
    /// Searches that failed near a falling body (no compatible co-faller).
    pub failed_near_falling: u64,
    /// Searches that failed near an active body.
    pub failed_near_active: u64,
    /// Searches that granted a horizon.
    pub certified: u64,
    /// The sum of the horizons granted.
    pub horizon_sum: u64,
    /// Iterations run on the slab schedule.
    pub slab_iterations: u64,
    /// Particles near a slab edge (summed over those iterations).
    pub near_edge: u64,
    /// Checks of a particle of another slab that must be done first.
    pub edge_checks: u64,
    /// Particles put off.
    pub put_off: u64,
}

impl Diag {
    /// Add the counts of `other`.
    fn add(&mut self, other: &Diag) {
        let Diag {
            horizon_tries,
            failed_at_wall,
            failed_near_falling,
            failed_near_active,
            certified,
            horizon_sum,
            slab_iterations,
            near_edge,
            edge_checks,
            put_off,
        } = *other;
        self.horizon_tries += horizon_tries;
        self.failed_at_wall += failed_at_wall;
        self.failed_near_falling += failed_near_falling;
        self.failed_near_active += failed_near_active;
        self.certified += certified;
        self.horizon_sum += horizon_sum;
        self.slab_iterations += slab_iterations;
        self.near_edge += near_edge;
        self.edge_checks += edge_checks;
        self.put_off += put_off;
    }
}

/// A bed of grains in the packing box, advanced one iteration at a time.
#[derive(Debug)]
pub struct Bed {
    params: PackParams,
    spec: BedSpec,
    /// The body classes beside `spec.classes` (for the checkpoint's fingerprint).
    bodies: Vec<BodyClass>,
    dims: [i32; 3],
    cache: PairCache,
    grid: Grid,
    shape_of: Vec<usize>,
    pos: Vec<[i32; 3]>,
    /// Unwrapped positions (x and y not reduced into the box).
    upos: Vec<[i32; 3]>,
    /// Unwrapped position at the last rebuild of the neighbour list.
    anchor: Vec<[i32; 3]>,
    /// Neighbour lists (see `refresh`).
    nbrs: Vec<Vec<Nb>>,
    /// Length of each list right after its last rebuild.
    nbr_base: Vec<usize>,
    /// Scratch of `refresh_one`: the list it last replaced (its allocation is reused),
    /// per particle the stamp of the last rebuild whose old list held it and its place
    /// there, and per entry of the old list whether the new one keeps it.
    spare_list: Vec<Nb>,
    /// Scratch of `refresh_one`: the neighbours new to a list.
    fresh: Vec<Nb>,
    stamp: u32,
    old_seen: Vec<u32>,
    old_at: Vec<u32>,
    kept: Vec<bool>,
    pending: Vec<u32>,
    /// Per shape pair (a, b): twice the offset of b's centre from a's, and a bound on
    /// four times the squared centre distance of any two bodies whose masks can be
    /// non-zero (see `touch_bounds`).
    touch: Vec<(i32, i64, i64)>,
    /// Rank of each particle in the order of the current iteration.
    rank: Vec<u32>,
    /// The threads of a bed on several workers (`None`: one worker).
    crew: Option<Crew>,
    /// Workers: `params.threads`, or one per core for 0.
    workers: usize,
    /// With several workers: the measured pace of the slab schedule and of the
    /// one-worker loop, by which `step` picks one of them each iteration.
    pace: Pace,
    /// `LIST_GAP`, or `SWEEP_LIST_GAP` with more than one worker.
    list_gap: i32,
    falling: Vec<bool>,
    fall_until: Vec<u64>,
    next_try: Vec<u64>,
    lonely: Vec<bool>,
    cand: Vec<bool>,
    profile: Vec<i64>,
    /// Per shape: the change of `profile` when the body rises by one voxel, from its
    /// lowest slice (`-slices[0]`, at `lo[2]`) to the slice one above its top
    /// (`slices[last]`); a fall subtracts it from one voxel lower.
    rise: Vec<Vec<i64>>,
    height_sum: i64,
    t: u64,
    order: Vec<u32>,
    noise: Noise,
    gforce: Vec<f64>,
    /// `C_E sqrt(A / 6) s_v` of Eq. 5-6 (the area `A / 6` in voxels) for the binned
    /// areas `A` below `FORCE_FACTORS` (`A` in 1/6 voxel units).
    force_factor: Vec<f64>,
    skip: bool,
    iso_gap: i32,
    moves: u64,
    classes: Vec<ClassCount>,
    /// Per iteration: bulk phi, mean height, moved count, deep phi.
    history: Vec<(f64, f64, usize, f64)>,
    stop: Option<StopReason>,
    scratch: Vec<(u32, [i32; 3])>,
    mean_diameter: f64,
    tops: Vec<i32>,
    /// Diagnostic counters of the free-fall bookkeeping and the slab schedule.
    pub diag: Diag,
}

impl Bed {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when the bed holds no particle.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Iterations done so far.
    pub fn iteration(&self) -> u64 {
        self.t
    }

    /// Grain centres in voxel coordinates, in particle order (the sphere centres; a
    /// given body's centre voxel).
    pub fn centres(&self) -> Vec<[f64; 3]> {
        self.pos
            .iter()
            .zip(&self.shape_of)
            .map(|(p, &s)| {
                let c = self.cache.shapes[s].centre;
                [p[0] as f64 + c, p[1] as f64 + c, p[2] as f64 + c]
            })
            .collect()
    }

    /// Move body of shape `s` at reference height `z` by `dz` (+-1) in the z-profile:
    /// one pass over its slices (the same sums as removing it and adding it back).
    #[inline]
    fn move_profile(&mut self, s: usize, z: i32, dz: i32) {
        let sh = &self.cache.shapes[s];
        let rise = &self.rise[s];
        if dz > 0 {
            let z0 = (z + sh.lo[2]) as usize;
            for (k, &c) in rise.iter().enumerate() {
                self.profile[z0 + k] += c;
            }
        } else {
            let z0 = (z + sh.lo[2] - 1) as usize;
            for (k, &c) in rise.iter().enumerate() {
                self.profile[z0 + k] -= c;
            }
        }
    }

    #[inline]
    fn add_profile(&mut self, s: usize, z: i32, sign: i64) {
        let sh = &self.cache.shapes[s];
        let z0 = (z + sh.lo[2]) as usize;
        for (k, &c) in sh.slices.iter().enumerate() {
            self.profile[z0 + k] += sign * c as i64;
        }
    }

    /// Push `(j, d)` for every body `j` (and periodic image) whose bounding box is
    /// within `gap` voxels of that of shape `s` at `p` on every axis; `d` is the offset
    /// of `j`'s reference voxel from `p`.
    fn gather(
        &self,
        lists: Lists,
        s: usize,
        p: [i32; 3],
        gap: i32,
        out: &mut Vec<(u32, [i32; 3])>,
        skip: Option<u32>,
    ) {
        let shapes = &self.cache.shapes;
        let a = &shapes[s];
        self.grid.query_in(&self.pos, lists, p, a.ext, gap, |r, d| {
            if Some(r.id) == skip && d == [0, 0, 0] {
                return;
            }
            let sep = separation(a, &shapes[r.shape as usize], d);
            if sep[0] <= gap && sep[1] <= gap && sep[2] <= gap {
                out.push((r.id, d));
            }
        });
    }

    fn apply_move(&mut self, i: usize, m: [i32; 3]) {
        self.shift(i, m);
        if !self.falling[i] && self.drifted(i) {
            self.refresh(i);
        }
    }

    /// True when particle `i` is more than `SKIN` from where its list was built.
    #[inline]
    fn drifted(&self, i: usize) -> bool {
        let (u, a) = (self.upos[i], self.anchor[i]);
        (0..3).any(|k| (u[k] - a[k]).abs() > SKIN)
    }

    /// Move particle `i` by `m`: position, cell grid, z-profile, move count (no list
    /// rebuild).
    fn shift(&mut self, i: usize, m: [i32; 3]) {
        let s = self.shape_of[i];
        let old = self.pos[i];
        // A unit move wraps by at most one box length (no division).
        let wrap = |v: i32, l: i32| {
            if v < 0 {
                v + l
            } else if v >= l {
                v - l
            } else {
                v
            }
        };
        debug_assert!(m.iter().all(|v| v.abs() <= 1));
        let new = [
            wrap(old[0] + m[0], self.dims[0]),
            wrap(old[1] + m[1], self.dims[1]),
            old[2] + m[2],
        ];
        self.grid.update(i as u32, s, old, new);
        if m[2] != 0 {
            self.move_profile(s, old[2], m[2]);
            self.height_sum += m[2] as i64;
        }
        self.pos[i] = new;
        let u = &mut self.upos[i];
        for k in 0..3 {
            u[k] += m[k];
        }
        self.moves += 1;
    }

    /// Run one iteration.
    ///
    /// ```
    /// use cempack::engine::{Bed, BedSpec, GrainClass, PackParams};
    /// let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0,
    ///     digitisation: cempack::grain::Digitisation::Paper,
    ///     classes: vec![GrainClass { size: 3, count: 10 }] };
    /// let mut bed = Bed::from_rsa(&PackParams::default(), &spec).unwrap();
    /// let s = bed.step();
    /// assert_eq!(s.iteration, 1);
    /// assert!(bed.check_no_overlap().is_ok());
    /// ```
    pub fn step(&mut self) -> StepStats {
        let n = self.pos.len();
        for (k, o) in self.order.iter_mut().enumerate() {
            *o = k as u32;
        }
        let mut rng = self.noise.order_rng(self.t);
        shuffle(&mut self.order, &mut rng);
        let timed = self.workers > 1 && n >= PAR_MIN;
        let (slab, tried) = if timed {
            self.pace.pick(self.t)
        } else {
            (false, false)
        };
        let start = std::time::Instant::now();
        let (moved, falling) = if slab {
            self.sweep()
        } else {
            self.sequential()
        };
        self.t += 1;
        self.update_horizons(slab);
        if timed {
            self.pace.record(slab, tried, start.elapsed().as_secs_f64());
        }
        let (phi, h, deep) = self.quick_measures();
        self.history.push((phi, h, moved, deep));
        StepStats {
            iteration: self.t,
            moved,
            falling,
            phi_bulk: phi,
            mean_height: h,
        }
    }

    /// Check that no two bodies share a voxel and every body is inside the walls.
    ///
    /// ```
    /// # use cempack::engine::*;
    /// # let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0, digitisation: cempack::grain::Digitisation::Genmic, classes: vec![GrainClass { size: 5, count: 10 }] };
    /// let bed = Bed::from_rsa(&PackParams::default(), &spec).unwrap();
    /// assert!(bed.check_no_overlap().is_ok());
    /// ```
    pub fn check_no_overlap(&self) -> std::result::Result<(), String> {
        let [nx, ny, nz] = self.dims;
        let mut owner = vec![u32::MAX; (nx as usize) * (ny as usize) * (nz as usize)];
        for (i, (p, &s)) in self.pos.iter().zip(&self.shape_of).enumerate() {
            let mut err = None;
            self.cache.shapes[s].for_each_voxel(|o| {
                let z = p[2] + o[2];
                if err.is_some() {
                    return;
                }
                if z < 0 || z >= nz {
                    err = Some(format!("particle {i} crosses a wall at z = {z}"));
                    return;
                }
                let x = (p[0] + o[0]).rem_euclid(nx);
                let y = (p[1] + o[1]).rem_euclid(ny);
                let k = ((x * ny + y) * nz + z) as usize;
                if owner[k] != u32::MAX {
                    err = Some(format!(
                        "particles {} and {i} overlap at ({x}, {y}, {z})",
                        owner[k]
                    ));
                    return;
                }
                owner[k] = i as u32;
            });
            if let Some(e) = err {
                return Err(e);
            }
        }
        Ok(())
    }

    /// Particles in provable free fall at the current iteration.
    pub fn falling_count(&self) -> usize {
        (0..self.pos.len())
            .filter(|&i| self.falling[i] && self.fall_until[i] > self.t)
            .count()
    }
}

/// A bed of paper-rule grains at 1 um/voxel: (size, count) per class (tests).
#[cfg(test)]
fn paper_spec(dims: [usize; 3], classes: &[(u32, usize)]) -> BedSpec {
    BedSpec {
        dims,
        resolution_um: 1.0,
        digitisation: crate::grain::Digitisation::Paper,
        classes: classes
            .iter()
            .map(|&(size, count)| crate::engine::GrainClass { size, count })
            .collect(),
    }
}
