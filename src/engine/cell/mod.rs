//! The periodic packing cell: the paper's contact law in a box periodic in x, y **and**
//! z, compressed by the corrugated cut. What `cempack generate --method pack` packs.
//!
//! A periodic box has no floor, so gravity cannot drive the packing; the drive is an
//! isotropic compression of the cell, as in the frictional jamming studies of periodic
//! cells (Song, Wang & Makse 2008; Silbert 2010), here on the voxel lattice:
//!
//! 1. RSA places every grain of the job, whole, in a periodic box larger than the target
//!    by the same factor on every axis (the start fraction, 0.10 by default: the cell
//!    cannot jam looser than it starts, and pastes of w/c 0.6 need jams near 0.26).
//! 2. Each iteration moves every grain by the paper's contact law exactly as in the bed
//!    ([`crate::engine::Bed`]): D2 contact areas, `P = C_E sqrt(A) alpha`, stick
//!    friction with the budget `cof` times the perpendicular forces, the best of the 26
//!    unit moves or the next best unblocked one; there is no gravity, and the vibration
//!    (the bed's magnitude) points along a random one of the 6 axis directions.
//! 3. Every `cut_every` iterations the cell is shortened by one voxel along the next
//!    axis (x, y, z in turn) by a **corrugated cut**: the grains are first translated by
//!    one random offset along the axis (so that the cut does not settle at the wrap
//!    plane), then every grain gets a shift `s_i` in {0, 1} such that with
//!    `c <- (c - s_i) mod (L - 1)` no two bodies overlap. For each interacting pair the
//!    admissible `s_j - s_i` is an interval computed from the exact pair tests; the
//!    constraints are difference constraints, solved in linear time (see `src/engine/cell/cut.rs`). They
//!    have no solution exactly when a chain of touching contacts wraps around the cell
//!    along the axis: the axis is jammed for now.
//! 4. The stop: the target box is reached, or every axis failed `patience` cuts in a
//!    row (jammed), or the safety cap (reported as such).
//!
//! No two bodies ever overlap: moves are checked against the exact pair tests, and
//! every cut is checked after it is made (a cut that would overlap is undone and counts
//! as failed; none has been seen). Design and figures: `formats/engine.md`, section
//! "The periodic cell"; `reports/cell.md`.
//!
//! ```
//! use cempack::engine::cell::{self, CellParams, CellSpec, CellStop};
//! use cempack::engine::GrainClass;
//! use cempack::grain::Digitisation;
//! let spec = CellSpec {
//!     dims: [30, 30, 30],
//!     resolution_um: 1.0,
//!     digitisation: Digitisation::Paper,
//!     classes: vec![GrainClass { size: 3, count: 40 }],
//!     to_jam: false,
//! };
//! let r = cell::run(&CellParams::default(), &spec, &cempack::progress::Silent).unwrap();
//! assert_eq!(r.dims, [30, 30, 30]);
//! assert_eq!(r.stop, CellStop::Target);
//! assert_eq!(r.particles.len(), 40);
//! ```

mod cut;
mod grains;
mod lists;
pub mod order;
mod start;

use super::bed::{caged, decide_move, force_factor};
use super::cache::PairCache;
use super::random::{shuffle, Noise, SLOT_TIE, SLOT_VIBRATION};
use super::shape::{FACE_BITS, REST_BIT};
use super::{BodyClass, GrainClass, PackParams};
use crate::error::{Error, Result};
use crate::grain::{Digitisation, MOVES};
use crate::image::{ParticleImage, PhaseImage};
use crate::lattice::Lattice;
use crate::particle::Particle;
use crate::phase::PhaseId;
use crate::progress::Progress;
use lists::{Nb, SKIN};
use serde::{Deserialize, Serialize};

/// Revision of the cell's results (the stale-table rule of calibration tables made
/// with the cell, beside [`super::ENGINE_REVISION`]).
pub const CELL_REVISION: u32 = 1;

/// Parameters of the cell: the contact law of the bed and the compression protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CellParams {
    /// The contact law (`cof`, `ce`, `sv`, `vibration`, the gravity scale the vibration
    /// is a fraction of, `seed`, `rsa_tries`); gravity itself is not applied, and the
    /// bed's stop rule is not used.
    pub contact: PackParams,
    /// Iterations between two cut attempts.
    pub cut_every: u32,
    /// Failed cuts in a row on every axis that make the cell jammed.
    pub patience: u32,
    /// Solid fraction of the RSA start.
    pub start_fraction: f64,
    /// Safety cap on the iterations (a run that reaches it says so).
    pub max_iterations: u64,
}

impl Default for CellParams {
    fn default() -> Self {
        CellParams {
            contact: PackParams::default(),
            cut_every: 5,
            patience: 40,
            start_fraction: 0.10,
            max_iterations: 400_000,
        }
    }
}

/// The grains and the box of a cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellSpec {
    /// The target box: the cell starts larger and stops when it reaches this size
    /// (unless `to_jam`).
    pub dims: [usize; 3],
    /// Micrometres per voxel.
    pub resolution_um: f64,
    /// Digitisation rule.
    pub digitisation: Digitisation,
    /// Size classes (placed largest first by RSA); grains are numbered class by class.
    pub classes: Vec<GrainClass>,
    /// Compress past `dims` until jammed (calibration) instead of stopping there.
    pub to_jam: bool,
}

/// Why a cell stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CellStop {
    /// The target box was reached.
    Target,
    /// Every axis failed `patience` cuts in a row: a chain of contacts wraps around the
    /// cell on every axis.
    Jammed,
    /// The safety cap on the iterations.
    IterationCap,
}

impl CellStop {
    /// The name used in summaries and tables.
    ///
    /// ```
    /// assert_eq!(cempack::engine::cell::CellStop::Jammed.name(), "jammed");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            CellStop::Target => "target",
            CellStop::Jammed => "jammed",
            CellStop::IterationCap => "iteration-cap",
        }
    }
}

/// The outcome of a cell.
#[derive(Debug, Clone)]
pub struct CellResult {
    /// The particles, ids from 2 in grain order, centres in `[0, dims)`.
    pub particles: Vec<Particle>,
    /// The final box.
    pub dims: [usize; 3],
    /// The box the RSA start filled.
    pub start_dims: [usize; 3],
    /// Micrometres per voxel.
    pub resolution_um: f64,
    /// Solid fraction of the final box.
    pub packing_fraction: f64,
    /// Why it stopped.
    pub stop: CellStop,
    /// Iterations run.
    pub iterations: u64,
    /// Cuts made per axis.
    pub cuts: [u32; 3],
    /// Cut attempts that failed (the axis was jammed at that moment), per axis.
    pub failed_cuts: [u32; 3],
    /// Mean number of other bodies meeting a grain's Moore shell (the paper's rule).
    pub coordination_mean: f64,
    /// Mean number of other bodies blocking one of a grain's 6 face moves.
    pub face_contacts_mean: f64,
    /// Global bond-order parameter Q6 of the Moore-shell contact network
    /// ([`order::q6_global`]).
    pub q6: f64,
    /// (iteration, solid fraction) after every successful cut.
    pub history: Vec<(u64, f64)>,
    /// Total unit moves.
    pub moves: u64,
    /// Cuts undone because they would have left an overlap (0 in every run so far).
    pub rejected_cuts: u32,
    bodies: Vec<Vec<[i32; 3]>>,
    shape_bodies: Vec<Option<std::sync::Arc<crate::shape::Body>>>,
    refs: Vec<([i32; 3], usize)>,
}

impl CellResult {
    /// The body of grain `k` when its class is a [`BodyClass`] (the `Arc` given, or
    /// that of an earlier class with the same body), `None` for a sphere.
    ///
    /// ```
    /// use std::sync::Arc;
    /// use cempack::engine::{cell::*, BodyClass};
    /// use cempack::shape::{Ellipsoid, Rotation};
    /// let body = Arc::new(Ellipsoid { axes: [3.0, 2.0, 1.5] }.body(1.0, &Rotation::identity()));
    /// let spec = CellSpec { dims: [24, 24, 24], resolution_um: 1.0,
    ///     digitisation: cempack::grain::Digitisation::Paper,
    ///     classes: vec![cempack::engine::GrainClass { size: 2, count: 3 }], to_jam: false };
    /// let bodies = [BodyClass { body: body.clone(), diameter: 5, count: 10 }];
    /// let r = run_with_bodies(&CellParams::default(), &spec, &bodies, &cempack::progress::Silent).unwrap();
    /// assert!(r.body_of(0).is_none());
    /// assert!(Arc::ptr_eq(r.body_of(3).unwrap(), &body));
    /// ```
    pub fn body_of(&self, k: usize) -> Option<&std::sync::Arc<crate::shape::Body>> {
        self.shape_bodies[self.refs[k].1].as_ref()
    }

    /// Rasterise the cell into a phase image (grain `k` gets `phases[k]`) and a
    /// particle image (ids as in [`CellResult::particles`]), periodic on every axis.
    ///
    /// ```
    /// # use cempack::engine::cell::*;
    /// # let spec = CellSpec { dims: [24, 24, 24], resolution_um: 1.0, digitisation: cempack::grain::Digitisation::Paper, classes: vec![cempack::engine::GrainClass { size: 2, count: 10 }], to_jam: false };
    /// let r = run(&CellParams::default(), &spec, &cempack::progress::Silent).unwrap();
    /// let (img, pimg) = r.rasterise(&[cempack::phase::C3S; 10]);
    /// assert_eq!(img.voxels.iter().filter(|&&v| v != 0).count(), 10 * 33);
    /// assert_eq!(pimg.max_id(), 11);
    /// ```
    pub fn rasterise(&self, phases: &[PhaseId]) -> (PhaseImage, ParticleImage) {
        let lattice = Lattice::periodic(self.dims, self.resolution_um);
        let mut img = PhaseImage::pore(lattice);
        let mut pimg = ParticleImage::empty(lattice);
        let n = self.dims.map(|v| v as i32);
        for (k, (p, s)) in self.refs.iter().enumerate() {
            for o in &self.bodies[*s] {
                let v: [usize; 3] =
                    std::array::from_fn(|a| (p[a] + o[a]).rem_euclid(n[a]) as usize);
                let i = lattice.index(v[0], v[1], v[2]);
                img.voxels[i] = phases[k];
                pimg.ids[i] = k as u32 + 2;
            }
        }
        (img, pimg)
    }
}

/// A cell of grains, advanced one iteration or one cut at a time.
#[derive(Debug)]
pub struct Cell {
    params: CellParams,
    resolution_um: f64,
    cache: PairCache,
    shape_of: Vec<usize>,
    /// Reference voxels, reduced into `[0, dims)`.
    pos: Vec<[i32; 3]>,
    /// Unwrapped since the last list rebuild.
    upos: Vec<[i32; 3]>,
    anchor: Vec<[i32; 3]>,
    nbrs: Vec<Vec<Nb>>,
    stale: bool,
    dims: [i32; 3],
    start_dims: [i32; 3],
    noise: Noise,
    cut_rng: crate::rng::Rng,
    vib: Vec<f64>,
    order: Vec<u32>,
    t: u64,
    moves: u64,
    cuts: [u32; 3],
    failed: [u32; 3],
    in_a_row: [u32; 3],
    next_axis: usize,
    solid: u64,
    history: Vec<(u64, f64)>,
    /// The shortest side the nearest-image rule allows.
    least_side: i32,
    /// Cuts undone because they left an overlap (never seen; counted to be sure).
    rejected_cuts: u32,
}

/// The start box: `dims` scaled on every axis so that the grains fill
/// `start_fraction` of it (never smaller than `dims`).
fn start_dims(dims: [usize; 3], solid: u64, start_fraction: f64) -> [i32; 3] {
    let target = solid as f64 / (dims[0] * dims[1] * dims[2]) as f64;
    let f = (target / start_fraction).cbrt().max(1.0);
    dims.map(|v| (v as f64 * f).ceil() as i32)
}

impl Cell {
    /// Place every grain of `spec` by RSA in the start box.
    ///
    /// ```
    /// # use cempack::engine::cell::*;
    /// # let spec = CellSpec { dims: [30, 30, 30], resolution_um: 1.0, digitisation: cempack::grain::Digitisation::Paper, classes: vec![cempack::engine::GrainClass { size: 3, count: 20 }], to_jam: false };
    /// let cell = Cell::from_rsa(&CellParams::default(), &spec).unwrap();
    /// assert!(cell.dims()[0] >= 30);
    /// assert!(cell.check_no_overlap().is_ok());
    /// ```
    pub fn from_rsa(params: &CellParams, spec: &CellSpec) -> Result<Cell> {
        Cell::from_rsa_with_bodies(params, spec, &[])
    }

    /// [`Cell::from_rsa`] with grains of given bodies beside the sphere classes of
    /// `spec`; grains are numbered class by class, the sphere classes first, then the
    /// body classes in the order given.
    ///
    /// ```
    /// use std::sync::Arc;
    /// use cempack::engine::{cell::*, BodyClass};
    /// use cempack::shape::{Ellipsoid, Rotation};
    /// let body = Arc::new(Ellipsoid { axes: [3.0, 2.0, 1.5] }.body(1.0, &Rotation::identity()));
    /// let spec = CellSpec { dims: [24, 24, 24], resolution_um: 1.0,
    ///     digitisation: cempack::grain::Digitisation::Paper, classes: vec![], to_jam: false };
    /// let bodies = [BodyClass { body, diameter: 5, count: 20 }];
    /// let cell = Cell::from_rsa_with_bodies(&CellParams::default(), &spec, &bodies).unwrap();
    /// assert!(cell.check_no_overlap().is_ok());
    /// ```
    pub fn from_rsa_with_bodies(
        params: &CellParams,
        spec: &CellSpec,
        bodies: &[BodyClass],
    ) -> Result<Cell> {
        params.contact.validate()?;
        if !(params.start_fraction > 0.0 && params.start_fraction <= 0.5) {
            return Err(Error::invalid(
                "start-fraction",
                format!("{} must be in (0, 0.5]", params.start_fraction),
            ));
        }
        if params.cut_every == 0 || params.patience == 0 {
            return Err(Error::invalid(
                "cut-every",
                "cut-every and patience must be at least 1",
            ));
        }
        let (shapes, shape_of) = grains::shapes_of(spec, bodies)?;
        let solid: u64 = shape_of.iter().map(|&s| shapes[s].volume as u64).sum();
        let dims = start_dims(spec.dims, solid, params.start_fraction);
        // No body may meet its own periodic image.
        let widest = shapes
            .iter()
            .map(|s| (0..3).map(|k| s.hi[k] - s.lo[k] + 1).max().unwrap_or(1))
            .max()
            .unwrap_or(1);
        let least = widest + lists::LIST_GAP + 2;
        for k in 0..3 {
            if (spec.dims[k] as i32) < least {
                return Err(Error::invalid(
                    "size",
                    format!(
                        "the periodic cell needs every side at least {least} voxels (the largest grain, {widest} voxels, and its interaction range); side {} is {}",
                        ["x", "y", "z"][k],
                        spec.dims[k]
                    ),
                ));
            }
        }
        let pos = start::rsa_start(&shapes, &shape_of, dims, params)?;
        let vib = shapes
            .iter()
            .map(|s| params.contact.vibration * params.contact.gravity_force(s.diameter))
            .collect();
        let n = pos.len();
        let mut cell = Cell {
            params: params.clone(),
            resolution_um: spec.resolution_um,
            cache: PairCache::new(shapes),
            shape_of,
            upos: pos.clone(),
            anchor: pos.clone(),
            pos,
            nbrs: Vec::new(),
            stale: true,
            dims,
            start_dims: dims,
            noise: Noise::new(crate::rng::derive_seed(params.contact.seed, "cell")),
            cut_rng: crate::rng::stream(params.contact.seed, "cell-cut"),
            vib,
            order: (0..n as u32).collect(),
            t: 0,
            moves: 0,
            cuts: [0; 3],
            failed: [0; 3],
            in_a_row: [0; 3],
            next_axis: 0,
            solid,
            history: Vec::new(),
            least_side: least,
            rejected_cuts: 0,
        };
        cell.rebuild();
        Ok(cell)
    }

    /// The current box.
    pub fn dims(&self) -> [usize; 3] {
        self.dims.map(|v| v as usize)
    }

    /// Iterations run so far.
    pub fn iteration(&self) -> u64 {
        self.t
    }

    /// Go on with another friction coefficient and patience (failed cuts in a row on
    /// every axis that stop the run as jammed); the jam counters start again.
    pub fn set_cof(&mut self, cof: f64, patience: u32) {
        self.params.contact.cof = cof;
        self.params.patience = patience.max(1);
        self.in_a_row = [0; 3];
    }

    /// Solid fraction of the current box.
    pub fn packing_fraction(&self) -> f64 {
        self.solid as f64 / self.dims.iter().map(|&v| v as f64).product::<f64>()
    }

    fn rebuild(&mut self) {
        let shapes = &self.cache.shapes;
        lists::build(
            shapes,
            &self.shape_of,
            &self.pos,
            &self.upos,
            self.dims,
            &mut self.nbrs,
        );
        self.anchor.clone_from(&self.upos);
        self.stale = false;
    }

    /// Debug check: every entry's offset agrees with the wrapped positions.
    #[cfg(debug_assertions)]
    pub(crate) fn check_lists(&self, at: &str) {
        for i in 0..self.pos.len() {
            for nb in &self.nbrs[i] {
                let j = nb.j as usize;
                for k in 0..3 {
                    let d = self.upos[j][k] - self.upos[i][k] + nb.shift[k];
                    assert_eq!(
                        (d - (self.pos[j][k] - self.pos[i][k])).rem_euclid(self.dims[k]),
                        0,
                        "{at}: entry {i} -> {j} axis {k}: d {d}, pos {} {}, dims {:?}",
                        self.pos[i][k],
                        self.pos[j][k],
                        self.dims
                    );
                }
            }
        }
    }

    /// True when two listed bodies overlap.
    fn listed_overlap(&mut self) -> bool {
        for i in 0..self.pos.len() {
            let s = self.shape_of[i];
            for q in 0..self.nbrs[i].len() {
                let nb = self.nbrs[i][q];
                let d = std::array::from_fn(|k| {
                    self.upos[nb.j as usize][k] - self.upos[i][k] + nb.shift[k]
                });
                if self
                    .cache
                    .get(s, nb.shape as usize, d)
                    .is_some_and(|e| e.mask & REST_BIT != 0)
                {
                    return true;
                }
            }
        }
        false
    }

    /// Union of the masks of the bodies in touch with `i` and their D2 areas per face.
    #[inline]
    fn contacts(&mut self, i: usize) -> (u32, [u64; 6]) {
        let s = self.shape_of[i];
        let ui = self.upos[i];
        let mut blocked = 0u32;
        let mut area = [0u64; 6];
        for nb in &self.nbrs[i] {
            let uj = self.upos[nb.j as usize];
            let d = std::array::from_fn(|k| uj[k] - ui[k] + nb.shift[k]);
            if let Some(e) = self.cache.get(s, nb.shape as usize, d) {
                debug_assert!(e.mask & REST_BIT == 0, "bodies overlap");
                if e.mask != 0 {
                    blocked |= e.mask;
                    for k in 0..6 {
                        if e.mask & FACE_BITS[k] != 0 {
                            area[k] += e.area[k] as u64;
                        }
                    }
                }
                if caged(blocked) {
                    break;
                }
            }
        }
        (blocked, area)
    }

    /// Forces, friction and the move of particle `i` (the bed's rule without walls and
    /// gravity).
    fn decide(&self, i: usize, blocked: u32, area: [u64; 6]) -> Option<usize> {
        if caged(blocked) {
            return None;
        }
        let id = i as u32;
        let noise = self.noise.at(self.t);
        let mut f = [0.0f64; 3];
        let vib = self.vib[self.shape_of[i]];
        if vib > 0.0 {
            let dir = (noise.bits(id, SLOT_VIBRATION) % 6) as usize;
            f[dir / 2] += if dir.is_multiple_of(2) { vib } else { -vib };
        }
        let (ce, sv) = self.params.contact.effective_ce_sv();
        let mut psum = [0.0f64; 3];
        if ce * sv > 0.0 {
            for k in 0..6 {
                if blocked & FACE_BITS[k] != 0 && area[k] > 0 {
                    let pk = force_factor(ce, sv, area[k] as usize) * noise.speed(id, k);
                    let ax = k / 2;
                    f[ax] += if k % 2 == 0 { -pk } else { pk };
                    psum[ax] += pk;
                }
            }
        }
        decide_move(f, psum, self.params.contact.cof, blocked, |k| {
            noise.bits(id, SLOT_TIE + k as u32)
        })
    }

    /// One iteration of the contact law over every grain in a fresh random order.
    /// Returns the number of grains that moved.
    pub fn step(&mut self) -> usize {
        if self.stale {
            self.rebuild();
        }
        let mut rng = self.noise.order_rng(self.t);
        shuffle(&mut self.order, &mut rng);
        #[cfg(debug_assertions)]
        self.check_lists("step start");
        let mut moved = 0;
        for q in 0..self.order.len() {
            let i = self.order[q] as usize;
            let (blocked, area) = self.contacts(i);
            if let Some(k) = self.decide(i, blocked, area) {
                let m = MOVES[k];
                for a in 0..3 {
                    let v = self.pos[i][a] + m[a];
                    self.pos[i][a] = if v < 0 {
                        v + self.dims[a]
                    } else if v >= self.dims[a] {
                        v - self.dims[a]
                    } else {
                        v
                    };
                    self.upos[i][a] += m[a];
                    if (self.upos[i][a] - self.anchor[i][a]).abs() >= SKIN {
                        self.stale = true;
                    }
                }
                moved += 1;
            }
        }
        self.moves += moved as u64;
        self.t += 1;
        moved
    }

    /// Check that no two bodies share a voxel (periodic on every axis).
    ///
    /// ```
    /// # use cempack::engine::cell::*;
    /// # let spec = CellSpec { dims: [30, 30, 30], resolution_um: 1.0, digitisation: cempack::grain::Digitisation::Genmic, classes: vec![cempack::engine::GrainClass { size: 5, count: 20 }], to_jam: false };
    /// let cell = Cell::from_rsa(&CellParams::default(), &spec).unwrap();
    /// assert!(cell.check_no_overlap().is_ok());
    /// ```
    pub fn check_no_overlap(&self) -> std::result::Result<(), String> {
        let n = self.dims;
        let mut owner = vec![u32::MAX; n.iter().map(|&v| v as usize).product()];
        for (i, (p, &s)) in self.pos.iter().zip(&self.shape_of).enumerate() {
            let mut err = None;
            self.cache.shapes[s].for_each_voxel(|o| {
                if err.is_some() {
                    return;
                }
                let v: [i32; 3] = std::array::from_fn(|a| (p[a] + o[a]).rem_euclid(n[a]));
                let k = ((v[0] * n[1] + v[1]) * n[2] + v[2]) as usize;
                if owner[k] != u32::MAX {
                    err = Some(format!("particles {} and {i} overlap at {v:?}", owner[k]));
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

    /// Run to the stop: the target box (unless `to_jam`), jammed, or the cap.
    pub fn run(&mut self, target: Option<[usize; 3]>, progress: &dyn Progress) -> CellStop {
        let target = target.map(|d| d.map(|v| v as i32));
        let total: u64 = match target {
            Some(t) => (0..3)
                .map(|k| (self.start_dims[k] - t[k]).max(0) as u64)
                .sum(),
            None => 0,
        };
        loop {
            if let Some(t) = target {
                if self.dims == t {
                    return CellStop::Target;
                }
            }
            if self.t >= self.params.max_iterations {
                return CellStop::IterationCap;
            }
            let free: Vec<usize> = (0..3)
                .filter(|&k| target.is_none_or(|t| self.dims[k] > t[k]))
                .collect();
            if free
                .iter()
                .all(|&k| self.in_a_row[k] >= self.params.patience)
            {
                return CellStop::Jammed;
            }
            for _ in 0..self.params.cut_every {
                self.step();
            }
            // The next axis that may still be cut.
            let axis = (0..3)
                .map(|k| (self.next_axis + k) % 3)
                .find(|k| free.contains(k))
                .expect("an axis");
            self.next_axis = (axis + 1) % 3;
            if cut::try_cut(self, axis) {
                self.cuts[axis] += 1;
                self.in_a_row = [0; 3];
                self.history.push((self.t, self.packing_fraction()));
                let done: u64 = self.cuts.iter().map(|&c| c as u64).sum();
                progress.update(
                    "cell",
                    done,
                    total,
                    &format!("phi {:.3}", self.packing_fraction()),
                );
            } else {
                self.failed[axis] += 1;
                self.in_a_row[axis] += 1;
            }
        }
    }

    /// Translate every grain by `t` voxels along `axis` (`0 <= t < L`): a periodic cell
    /// is unchanged by it, and every neighbour list stays valid (`upos` and the anchors
    /// move with `pos`).
    fn translate(&mut self, axis: usize, t: i32) {
        let l = self.dims[axis];
        for ((p, u), a) in self
            .pos
            .iter_mut()
            .zip(self.upos.iter_mut())
            .zip(self.anchor.iter_mut())
        {
            p[axis] = (p[axis] + t) % l;
            u[axis] += t;
            a[axis] += t;
        }
    }

    /// The result: particles, measures and the bodies for rasterising.
    pub fn finish(mut self, stop: CellStop) -> CellResult {
        // The last cut along each axis squeezed the grains at that axis' wrap plane (the
        // cut's solution moves every grain it can, so its slack is taken where the wrap
        // is) and the cell stopped right after it, with no moves to relax the squeeze. A
        // last random translation along every axis, which changes nothing in a periodic
        // cell, puts the image's faces anywhere, so that they are not special.
        for a in 0..3 {
            use rand::Rng as _;
            let t = self.cut_rng.random_range(0..self.dims[a]);
            self.translate(a, t);
        }
        self.rebuild();
        let n = self.pos.len();
        let shapes = &self.cache.shapes;
        let centre = |i: usize| -> [f64; 3] {
            let c = shapes[self.shape_of[i]].centre;
            std::array::from_fn(|a| (self.pos[i][a] as f64 + c).rem_euclid(self.dims[a] as f64))
        };
        let mut moore = 0u64;
        let mut face = 0u64;
        let mut bonds = Vec::new();
        for i in 0..n {
            let s = self.shape_of[i];
            let ci = shapes[s].centre;
            for nb in &self.nbrs[i] {
                let d: [i32; 3] = std::array::from_fn(|k| {
                    self.upos[nb.j as usize][k] - self.upos[i][k] + nb.shift[k]
                });
                let e = super::shape::compute_pair(&shapes[s], &shapes[nb.shape as usize], d);
                if e.mask != 0 {
                    moore += 1;
                    if (nb.j as usize) > i {
                        let cj = shapes[nb.shape as usize].centre;
                        bonds.push(std::array::from_fn(|k| d[k] as f64 + cj - ci));
                    }
                }
                if FACE_BITS.iter().any(|&b| e.mask & b != 0) {
                    face += 1;
                }
            }
        }
        let particles = (0..n)
            .map(|i| Particle {
                id: i as u32 + 2,
                phase: self.params.contact.phase,
                centre: centre(i),
                diameter: shapes[self.shape_of[i]].diameter,
                voxels: shapes[self.shape_of[i]].volume,
            })
            .collect();
        let bodies = shapes
            .iter()
            .map(|s| {
                let mut v = Vec::with_capacity(s.volume as usize);
                s.for_each_voxel(|o| v.push(o));
                v
            })
            .collect();
        let nf = n.max(1) as f64;
        CellResult {
            particles,
            dims: self.dims(),
            start_dims: self.start_dims.map(|v| v as usize),
            resolution_um: self.resolution_um,
            packing_fraction: self.packing_fraction(),
            stop,
            iterations: self.t,
            cuts: self.cuts,
            failed_cuts: self.failed,
            coordination_mean: moore as f64 / nf,
            face_contacts_mean: face as f64 / nf,
            q6: order::q6_global(&bonds),
            history: self.history,
            moves: self.moves,
            rejected_cuts: self.rejected_cuts,
            bodies,
            shape_bodies: shapes.iter().map(|s| s.body.clone()).collect(),
            refs: self
                .pos
                .iter()
                .copied()
                .zip(self.shape_of.iter().copied())
                .collect(),
        }
    }
}

/// Place the grains of `spec` in a start box and compress them: to `spec.dims` (or
/// until jammed with `spec.to_jam`).
pub fn run(params: &CellParams, spec: &CellSpec, progress: &dyn Progress) -> Result<CellResult> {
    run_with_bodies(params, spec, &[], progress)
}

/// [`run`] for a cell that also holds grains of given bodies (beside the sphere classes
/// of `spec.classes`, which may be empty; see [`Cell::from_rsa_with_bodies`]). Bodies
/// move by translations only.
///
/// ```
/// use std::sync::Arc;
/// use cempack::engine::{cell::*, BodyClass};
/// use cempack::shape::{Ellipsoid, Rotation};
/// let body = Arc::new(Ellipsoid { axes: [3.0, 2.0, 1.5] }.body(1.0, &Rotation::identity()));
/// let spec = CellSpec { dims: [24, 24, 24], resolution_um: 1.0,
///     digitisation: cempack::grain::Digitisation::Paper, classes: vec![], to_jam: false };
/// let bodies = [BodyClass { body: body.clone(), diameter: 5, count: 20 }];
/// let r = run_with_bodies(&CellParams::default(), &spec, &bodies, &cempack::progress::Silent).unwrap();
/// assert_eq!(r.stop, CellStop::Target);
/// let (img, _) = r.rasterise(&[cempack::phase::C3S; 20]);
/// assert_eq!(img.voxels.iter().filter(|&&v| v != 0).count(), 20 * body.volume);
/// ```
pub fn run_with_bodies(
    params: &CellParams,
    spec: &CellSpec,
    bodies: &[BodyClass],
    progress: &dyn Progress,
) -> Result<CellResult> {
    let mut cell = Cell::from_rsa_with_bodies(params, spec, bodies)?;
    let stop = cell.run((!spec.to_jam).then_some(spec.dims), progress);
    Ok(cell.finish(stop))
}

#[cfg(test)]
mod tests;
