//! The discrete packing engine of Wang, Al-Tabbaa & Wang: an RSA cloud settles under
//! gravity with pseudo-contact mechanics on the D3Q26 lattice.
//!
//! Design note with the paper's equation numbers and every reading of an under-specified
//! step: `formats/engine.md`; the `bed.json` summary written by `cempack pack`:
//! `formats/bed-json.md`; the checkpoints of long runs ([`checkpoint`], an interrupted
//! run goes on with the same result): `formats/checkpoint.md`.
//!
//! One iteration ([`Bed::step`]) visits the particles in a fresh random order; each
//! one, in turn, against the current positions of the others:
//!
//! 1. contact analysis in the 6 orthogonal directions: face `k` is a contact when the
//!    one-voxel move along `k` would overlap another body or a wall (paper 2.2);
//! 2. contact area `A_k`: the overlap of the Moore-dilated bodies (the paper's D2),
//!    binned into the 6 faces by the dominant axis of each overlap voxel;
//! 3. pseudo-Hertz force `P_k = C_E sqrt(A_k) alpha_k` (Eq. 5) with `alpha_k` a
//!    Maxwell speed of a velocity with N(0, s_v) components (Eq. 6), pushing away
//!    from the contact;
//! 4. gravity (-z) and vibration (a random one of +-x, +-y);
//! 5. friction `f = cof P` (Eq. 7): on each axis the budget is cof times the contact
//!    forces on the other two axes; a force component within its budget is cancelled and
//!    the axis is stuck;
//! 6. the move: the best of the 26 unit moves by `F . n` (Eq. 8), ties broken at
//!    random; if it is blocked, the best unblocked one with `F . n > 0` and no
//!    component along a stuck axis; else stay.
//!
//! No two bodies ever overlap: every move is checked against exact pair tests.
//!
//! ```
//! use cempack::engine::{self, BedSpec, GrainClass, PackParams};
//! use cempack::grain::Digitisation;
//! let spec = BedSpec {
//!     dims: [24, 24, 60],
//!     resolution_um: 1.0,
//!     digitisation: Digitisation::Paper,
//!     classes: vec![GrainClass { size: 3, count: 40 }],
//! };
//! let mut params = PackParams::default();
//! params.stop.max_iterations = 300;
//! let r = engine::run(&params, &spec, &cempack::progress::Silent).unwrap();
//! assert_eq!(r.particles.len(), 40);
//! assert!(r.measures.packing_fraction_bulk > 0.3);
//! ```

#![allow(clippy::needless_range_loop)] // loops over the 3 axes and 6 faces read best indexed

mod bed;
mod cache;
pub mod cell;
pub mod checkpoint;
mod grid;
pub mod measure;
pub mod pairs;
mod random;
mod shape;
#[allow(unsafe_code)]
mod sys;
pub use sys::heap_in_huge_pages;

pub use bed::{Bed, Diag, StepStats};
pub use checkpoint::Checkpoint;
pub use measure::{Measures, Window};

use crate::error::{Error, Result};
use crate::grain::Digitisation;
use crate::particle::Particle;
use crate::phase::PhaseId;
use crate::progress::Progress;
use serde::{Deserialize, Serialize};

/// Revision of the engine's results: bumped by every change that can move a grain
/// (a different random stream, move rule, stop rule or default). Calibration tables
/// record it, so a table made by another revision is reported as stale
/// (`formats/calibration.md`). Pure speed-ups that keep every bed bit-identical keep it.
pub const ENGINE_REVISION: u32 = 1;

/// What the engine does after the RSA start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// The paper's engine with pseudo-contact mechanics.
    #[default]
    Contact,
    /// Gravity and vibration only (`C_E = 0`, `s_v = 0`): the paper's comparison run of
    /// Fig. 8a, the older DigiPac-style model.
    Gravity,
    /// Random sequential addition only, no moves.
    Rsa,
}

impl Mode {
    /// The name used on the command line and in `bed.json`.
    ///
    /// ```
    /// assert_eq!(cempack::engine::Mode::Gravity.name(), "gravity");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Mode::Contact => "contact",
            Mode::Gravity => "gravity",
            Mode::Rsa => "rsa",
        }
    }
}

/// The packing fraction the stop rule watches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum StopMeasure {
    /// The bulk window (2 d above the floor to 2 d below the bed top): the default.
    #[default]
    Bulk,
    /// The deep window (from 4 d above the floor): waits for the upper layers, which
    /// compact last. With windows of 1000 iterations a cof-0 bed of the paper's
    /// benchmark runs about 2.7 times as long as with the default rule; with windows of
    /// 500 the noise lets it fire about as early as the bulk rule.
    Deep,
}

impl StopMeasure {
    /// The name used in `bed.json` and on the command line.
    ///
    /// ```
    /// assert_eq!(cempack::engine::StopMeasure::Deep.name(), "deep");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            StopMeasure::Bulk => "bulk",
            StopMeasure::Deep => "deep",
        }
    }
}

/// When a run stops.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StopRule {
    /// Iterations per averaging window.
    pub window: u64,
    /// Stop when the means of the packing fraction (of the `measure` window) over two
    /// consecutive windows differ by less than this, relative...
    pub phi_rel_tol: f64,
    /// ... and the means of the mean centre height differ by less than this, relative.
    pub height_rel_tol: f64,
    /// Hard cap on the iterations.
    pub max_iterations: u64,
    /// Which packing fraction the rule watches.
    pub measure: StopMeasure,
}

impl Default for StopRule {
    fn default() -> Self {
        StopRule {
            window: 500,
            phi_rel_tol: 5e-4,
            height_rel_tol: 1e-3,
            max_iterations: 20_000,
            measure: StopMeasure::Bulk,
        }
    }
}

/// Engine parameters, with the paper's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PackParams {
    /// Engine mode.
    pub mode: Mode,
    /// Discrete coefficient of friction (Eq. 7), the paper's control knob.
    pub cof: f64,
    /// Lattice elastic constant `C_E` (Eq. 5); forced to 0 in `gravity` mode.
    pub ce: f64,
    /// Standard deviation `s_v` of the velocity components (Eq. 6); 0 in `gravity` mode.
    pub sv: f64,
    /// Dimensionless gravity `g* = g / (C_E s_v)` for a grain of the reference
    /// diameter (the absolute force is `g* * C_E * s_v`; with `C_E s_v = 0`, as in
    /// `gravity` mode, the scale is irrelevant and 1500 is used).
    pub gravity: f64,
    /// Gravity on a grain of diameter `d` is `g * (d / reference_diameter)^gravity_exponent`.
    pub gravity_exponent: f64,
    /// Reference diameter in voxels of `gravity` (the paper's benchmark, r = 9).
    pub reference_diameter: f64,
    /// Vibration magnitude as a fraction of the grain's gravity.
    pub vibration: f64,
    /// Master seed.
    pub seed: u64,
    /// The stop rule.
    pub stop: StopRule,
    /// Skip the computation of provably isolated free-falling particles (exact: the
    /// result is identical with and without).
    pub free_fall_skip: bool,
    /// RSA start: random tries per particle before giving up.
    pub rsa_tries: u64,
    /// Phase id of the grains in the images and particle list.
    pub phase: PhaseId,
    /// Worker threads of the engine: 1 (the default) = sequential, 0 = one per core
    /// (`std::thread::available_parallelism`), k = k workers, one x-slab of the box
    /// each (the calling thread and k - 1 threads that the bed owns). The bed is identical for every value
    /// (`formats/engine.md`, "Slab schedule"). Not part of the recorded parameters.
    #[serde(skip)]
    pub threads: usize,
}

impl Default for PackParams {
    fn default() -> Self {
        PackParams {
            mode: Mode::Contact,
            cof: 0.0,
            ce: 500.0,
            sv: 3.0,
            gravity: 16.0 / 3.0,
            gravity_exponent: 0.5,
            reference_diameter: 18.0,
            vibration: 0.1,
            seed: 1,
            stop: StopRule::default(),
            free_fall_skip: true,
            rsa_tries: 200_000,
            phase: crate::phase::C3S,
            threads: 1,
        }
    }
}

impl PackParams {
    /// Check the parameters.
    ///
    /// ```
    /// let mut p = cempack::engine::PackParams::default();
    /// assert!(p.validate().is_ok());
    /// p.cof = -1.0;
    /// assert!(p.validate().is_err());
    /// ```
    pub fn validate(&self) -> Result<()> {
        let nonneg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(
                    name,
                    format!("{v} must be a non-negative number"),
                ))
            }
        };
        nonneg("cof", self.cof)?;
        nonneg("ce", self.ce)?;
        nonneg("sv", self.sv)?;
        nonneg("vibration", self.vibration)?;
        nonneg("gravity-exponent", self.gravity_exponent)?;
        if !(self.gravity.is_finite() && self.gravity > 0.0) {
            return Err(Error::invalid(
                "gravity",
                format!("{} must be a positive number", self.gravity),
            ));
        }
        if !(self.reference_diameter.is_finite() && self.reference_diameter > 0.0) {
            return Err(Error::invalid("reference-diameter", "must be positive"));
        }
        if self.stop.window == 0 {
            return Err(Error::invalid("stop.window", "must be at least 1"));
        }
        Ok(())
    }

    /// `C_E` and `s_v` in effect (both 0 in `gravity` mode).
    pub fn effective_ce_sv(&self) -> (f64, f64) {
        match self.mode {
            Mode::Gravity => (0.0, 0.0),
            _ => (self.ce, self.sv),
        }
    }

    /// Absolute gravity on a grain of diameter `d` voxels.
    ///
    /// ```
    /// let p = cempack::engine::PackParams::default();
    /// assert!((p.gravity_force(18) - 8000.0).abs() < 1e-9);
    /// ```
    pub fn gravity_force(&self, d: u32) -> f64 {
        let (ce, sv) = self.effective_ce_sv();
        let scale = if ce * sv > 0.0 { ce * sv } else { 1500.0 };
        self.gravity * scale * (d as f64 / self.reference_diameter).powf(self.gravity_exponent)
    }
}

/// One size class of a bed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GrainClass {
    /// Shape size (radius for `paper`, diameter for `genmic`).
    pub size: u32,
    /// Number of grains.
    pub count: usize,
}

/// A class of grains of one rigid voxel body of any shape (a real cement grain, an
/// ellipsoid, a non-convex body): `count` copies of `body`, packed by translations only
/// (the paper's 26 unit moves; a body never turns). Its reference voxel is the body's
/// centre voxel. Classes that share a body (one `Arc`, or equal runs) and a diameter are
/// one shape of the engine (their pair entries are shared).
///
/// ```
/// use std::sync::Arc;
/// use cempack::engine::BodyClass;
/// use cempack::shape::{Ellipsoid, Rotation};
/// let body = Ellipsoid { axes: [4.0, 2.5, 2.0] }.body(1.0, &Rotation::identity());
/// let class = BodyClass { body: Arc::new(body), diameter: 6, count: 10 };
/// assert!(class.body.volume > 60);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct BodyClass {
    /// The body (shared: a bed may hold many classes of a few bodies).
    pub body: std::sync::Arc<crate::shape::Body>,
    /// Nominal diameter in voxels: the gravity and vibration on the grain (as for a
    /// sphere of that diameter), the bed's mean diameter and the particle list. For a
    /// real-shape class, the diameter of the sphere class it stands for.
    pub diameter: u32,
    /// Number of grains.
    pub count: usize,
}

/// The bed to build: the box and the grains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BedSpec {
    /// Box in voxels (x, y periodic; walls below z = 0 and above z = nz - 1).
    pub dims: [usize; 3],
    /// Micrometres per voxel.
    pub resolution_um: f64,
    /// Digitisation rule.
    pub digitisation: Digitisation,
    /// Size classes, placed largest first by RSA.
    pub classes: Vec<GrainClass>,
}

/// Why a run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// The window means of bulk phi and mean height settled.
    Settled,
    /// The iteration cap was reached first.
    IterationCap,
    /// `rsa` mode: no moves were made.
    RsaOnly,
}

impl StopReason {
    /// The name used in `bed.json`, summaries and calibration tables.
    ///
    /// ```
    /// assert_eq!(cempack::engine::StopReason::IterationCap.name(), "iteration-cap");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            StopReason::Settled => "settled",
            StopReason::IterationCap => "iteration-cap",
            StopReason::RsaOnly => "rsa-only",
        }
    }
}

/// Per-class counts of a packed bed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassCount {
    /// Nominal diameter in voxels.
    pub diameter: u32,
    /// Shape size parameter (0 for a [`BodyClass`]).
    pub size: u32,
    /// Voxels of one grain.
    pub voxels_each: u32,
    /// Grains requested.
    pub requested: usize,
    /// Grains placed.
    pub placed: usize,
}

/// The outcome of [`run`].
#[derive(Debug, Clone)]
pub struct PackResult {
    /// The particles (ids from 2, centres in voxel coordinates).
    pub particles: Vec<Particle>,
    /// Measures of the final bed.
    pub measures: Measures,
    /// Per-class counts.
    pub classes: Vec<ClassCount>,
    /// Iterations run.
    pub iterations: u64,
    /// Why the run stopped.
    pub stop_reason: StopReason,
    /// Total unit moves made.
    pub moves: u64,
    /// Fraction of the particles that moved, averaged over the last window.
    pub moving_fraction: f64,
    /// Pair entries computed (a measure of the cost of the exact pair tests).
    pub pair_entries: u64,
    /// The box.
    pub dims: [usize; 3],
    /// Micrometres per voxel.
    pub resolution_um: f64,
    /// The phase of every grain.
    pub phase: PhaseId,
    bodies: Vec<(Vec<[i32; 3]>, i32)>,
    shape_bodies: Vec<Option<std::sync::Arc<crate::shape::Body>>>,
    refs: Vec<([i32; 3], usize)>,
}

impl PackResult {
    /// Height of the bed: one above the highest body voxel.
    ///
    /// ```
    /// # use cempack::engine::*;
    /// # let spec = BedSpec { dims: [20, 20, 30], resolution_um: 1.0, digitisation: cempack::grain::Digitisation::Paper, classes: vec![GrainClass { size: 2, count: 5 }] };
    /// # let mut p = PackParams::default(); p.mode = Mode::Rsa;
    /// let r = run(&p, &spec, &cempack::progress::Silent).unwrap();
    /// assert!(r.top() <= 30);
    /// ```
    pub fn top(&self) -> usize {
        self.refs
            .iter()
            .map(|(p, s)| (p[2] + self.bodies[*s].1 + 1) as usize)
            .max()
            .unwrap_or(0)
    }

    /// Rasterise the sub-box `[origin, origin + dims)` (x and y wrap periodically) into
    /// a phase image and a particle image (ids as in [`PackResult::particles`]).
    ///
    /// ```
    /// # use cempack::engine::*;
    /// # let spec = BedSpec { dims: [20, 20, 30], resolution_um: 1.0, digitisation: cempack::grain::Digitisation::Paper, classes: vec![GrainClass { size: 2, count: 5 }] };
    /// # let mut p = PackParams::default(); p.mode = Mode::Rsa;
    /// let r = run(&p, &spec, &cempack::progress::Silent).unwrap();
    /// let (img, pimg) = r.rasterise([0, 0, 0], [20, 20, 30]);
    /// assert_eq!(img.voxels.iter().filter(|&&v| v != 0).count(), 5 * 33);
    /// assert_eq!(pimg.max_id(), 6);
    /// ```
    pub fn rasterise(
        &self,
        origin: [usize; 3],
        dims: [usize; 3],
    ) -> (crate::PhaseImage, crate::ParticleImage) {
        let lattice = crate::Lattice::walled_z(dims, self.resolution_um);
        let mut img = crate::PhaseImage::pore(lattice);
        let mut pimg = crate::ParticleImage::empty(lattice);
        let n = self.dims;
        for (k, (p, s)) in self.refs.iter().enumerate() {
            for o in &self.bodies[*s].0 {
                let x = (p[0] + o[0]).rem_euclid(n[0] as i32) as usize;
                let y = (p[1] + o[1]).rem_euclid(n[1] as i32) as usize;
                let z = p[2] + o[2];
                let lx = (x + n[0] - origin[0] % n[0]) % n[0];
                let ly = (y + n[1] - origin[1] % n[1]) % n[1];
                let lz = z - origin[2] as i32;
                if lx < dims[0] && ly < dims[1] && lz >= 0 && (lz as usize) < dims[2] {
                    let i = lattice.index(lx, ly, lz as usize);
                    img.voxels[i] = self.phase;
                    pimg.ids[i] = k as u32 + 2;
                }
            }
        }
        (img, pimg)
    }

    /// The index in [`PackResult::classes`] of particle `k`'s class (particles are in
    /// placement order: largest body volume first).
    ///
    /// ```
    /// # use cempack::engine::*;
    /// # let spec = BedSpec { dims: [20, 20, 30], resolution_um: 1.0, digitisation: cempack::grain::Digitisation::Paper, classes: vec![GrainClass { size: 1, count: 4 }, GrainClass { size: 2, count: 3 }] };
    /// # let mut p = PackParams::default(); p.mode = Mode::Rsa;
    /// let r = run(&p, &spec, &cempack::progress::Silent).unwrap();
    /// assert_eq!(r.classes[r.grain_class(0)].size, 2);
    /// assert_eq!(r.classes[r.grain_class(6)].size, 1);
    /// ```
    pub fn grain_class(&self, k: usize) -> usize {
        self.refs[k].1
    }

    /// The body of particle `k` when its class is a [`BodyClass`] (the `Arc` given),
    /// `None` for a sphere.
    ///
    /// ```
    /// use std::sync::Arc;
    /// use cempack::engine::*;
    /// use cempack::shape::{Ellipsoid, Rotation};
    /// let body = Arc::new(Ellipsoid { axes: [3.0, 2.0, 1.0] }.body(1.0, &Rotation::identity()));
    /// let spec = BedSpec { dims: [20, 20, 30], resolution_um: 1.0, digitisation: cempack::grain::Digitisation::Paper, classes: vec![GrainClass { size: 1, count: 4 }] };
    /// let mut p = PackParams::default(); p.mode = Mode::Rsa;
    /// let r = run_with_bodies(&p, &spec, &[BodyClass { body: body.clone(), diameter: 4, count: 2 }], &cempack::progress::Silent).unwrap();
    /// assert!(Arc::ptr_eq(r.body_of(0).unwrap(), &body));
    /// assert!(r.body_of(5).is_none());
    /// ```
    pub fn body_of(&self, k: usize) -> Option<&std::sync::Arc<crate::shape::Body>> {
        self.shape_bodies[self.refs[k].1].as_ref()
    }

    /// The whole bed cropped at its top ([`PackResult::top`]).
    pub fn bed_images(&self) -> (crate::PhaseImage, crate::ParticleImage) {
        self.rasterise([0, 0, 0], [self.dims[0], self.dims[1], self.top().max(1)])
    }
}

/// Build the RSA cloud of `spec` and run the engine to the stop rule.
pub fn run(params: &PackParams, spec: &BedSpec, progress: &dyn Progress) -> Result<PackResult> {
    run_with_bodies(params, spec, &[], progress)
}

/// [`run`] for a bed that also holds grains of given bodies (`bodies`, beside the
/// sphere classes of `spec.classes`, which may be empty): the RSA cloud of all of them
/// and the engine to the stop rule. The grains are placed largest body volume first
/// (classes of equal volume in the order given: the sphere classes, then `bodies`).
///
/// ```
/// use std::sync::Arc;
/// use cempack::engine::{self, BedSpec, BodyClass, PackParams};
/// use cempack::shape::{Ellipsoid, Rotation};
/// let body = Arc::new(Ellipsoid { axes: [3.5, 2.0, 1.5] }.body(1.0, &Rotation::identity()));
/// let spec = BedSpec { dims: [24, 24, 60], resolution_um: 1.0,
///     digitisation: cempack::grain::Digitisation::Paper, classes: vec![] };
/// let mut params = PackParams::default();
/// params.stop.max_iterations = 200;
/// let bodies = [BodyClass { body, diameter: 5, count: 30 }];
/// let r = engine::run_with_bodies(&params, &spec, &bodies, &cempack::progress::Silent).unwrap();
/// assert_eq!(r.particles.len(), 30);
/// assert_eq!(r.classes[0].voxels_each as usize, bodies[0].body.volume);
/// ```
pub fn run_with_bodies(
    params: &PackParams,
    spec: &BedSpec,
    bodies: &[BodyClass],
    progress: &dyn Progress,
) -> Result<PackResult> {
    let mut bed = Bed::from_rsa_with_bodies(params, spec, bodies)?;
    bed.run(progress);
    Ok(bed.finish())
}

/// What a table was made with that decides whether it still holds: the engine's
/// result revision ([`ENGINE_REVISION`]); the digitisation rule is checked
/// beside it. A new cempack release whose engine gives the same beds keeps its tables.
///
/// ```
/// assert_eq!(cempack::engine::engine_id(), format!("cempack-engine r{}", cempack::engine::ENGINE_REVISION));
/// ```
pub fn engine_id() -> String {
    format!("cempack-engine r{}", ENGINE_REVISION)
}
