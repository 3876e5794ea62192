//! The bed state and one iteration of the engine. See the module doc of
//! [`crate::pack`] and `formats/engine.md`.

use super::cache::PairCache;
use super::checkpoint::{self, Checkpoint};
use super::grid::{Grid, Lists};
use super::measure::{self, Measures};
use super::random::{shuffle, Noise, SLOT_TIE, SLOT_VIBRATION};
use super::shape::{separation, shift_bit, PairEntry, Shape, FACE_BITS, REST_BIT};
use super::{BedSpec, ClassCount, Mode, PackParams, PackResult, StopMeasure, StopReason};
use crate::error::{Error, Result};
use crate::grain::MOVES;
use crate::particle::Particle;
use crate::progress::Progress;
use rand::Rng as _;

/// Gap (in voxels, per axis, between bounding boxes) within which two bodies can
/// interact: dilated bodies overlap only if their boxes are at most 2 voxels apart.
const INTERACT_GAP: i32 = 2;
/// Iterations before an isolation test that failed is tried again.
const RETRY: u64 = 8;
/// Widest isolation search (gap between bounding boxes).
const ISO_GAP_MAX: i32 = 40;
/// The narrow isolation search tried first (see `Bed::horizon_gaps`).
const HORIZON_GAP_NARROW: i32 = 8;

/// The longest horizon a search of gap `gap` can certify: a body beyond it is at a
/// separation of `gap + 1` or more on some axis, clear for `(gap + 1 - 3) / 2 + 1`
/// iterations or more (`clear_for`).
#[inline]
fn horizon_cap(gap: i32) -> u64 {
    ((gap + 1 - 3) / 2 + 1) as u64
}
/// Neighbour lists: a particle's list is rebuilt when it has moved more than this many
/// voxels (Chebyshev) from where the list was built.
const SKIN: i32 = 2;
/// Neighbour lists hold every body within this bounding-box gap at the time of a
/// rebuild: between two rebuilds of either member the gap of a pair shrinks by at most
/// `3 * SKIN` (see `refresh`), so every pair within `INTERACT_GAP` is listed.
const LIST_GAP: i32 = INTERACT_GAP + 3 * SKIN;
/// The list gap of beds on several workers ([`Bed::sweep`]), whose lists are rebuilt
/// only at the end of an iteration: a particle can then be `SKIN + 1` from its list's
/// place while the list is used, and the other member of a pair move `2 SKIN + 1`
/// since the last rebuild of either list (see `refresh`).
const SWEEP_LIST_GAP: i32 = INTERACT_GAP + 3 * SKIN + 2;

/// One entry of a neighbour list: the other particle, its shape, and the periodic
/// shift to add to the difference of the unwrapped positions; and a hint, `rev`, of
/// where the other particle's list holds the entry back to this one (see
/// `refresh_one`; `NO_REV` when unknown). The hint is checked before it is used and
/// never decides what a list holds.
#[derive(Debug, Clone, Copy)]
struct Nb {
    j: u32,
    shape: u16,
    rev: u16,
    sx: i32,
    sy: i32,
}

/// [`Nb::rev`] of an entry whose back entry's place is not known.
const NO_REV: u16 = u16::MAX;

impl Nb {
    /// The entry's identity (all fields but the hint) as one number: equal keys, the
    /// same body at the same periodic shift.
    #[inline(always)]
    fn key(&self) -> u128 {
        (self.j as u128)
            | (self.shape as u128) << 32
            | (self.sx as u32 as u128) << 64
            | (self.sy as u32 as u128) << 96
    }

    /// The entry that lists particle `i` (of shape `shape`) in `self.j`'s list, with the
    /// hint `rev`: the opposite shift.
    #[inline(always)]
    fn back(&self, i: usize, shape: usize, rev: u16) -> Nb {
        Nb {
            j: i as u32,
            shape: shape as u16,
            rev,
            sx: -self.sx,
            sy: -self.sy,
        }
    }
}

/// The place of the entry of key `key` in `list`: at `hint` if it is there (one read),
/// else by a scan.
#[inline(always)]
fn find_entry(list: &[Nb], key: u128, hint: u16) -> Option<usize> {
    let h = hint as usize;
    if list.get(h).is_some_and(|e| e.key() == key) {
        Some(h)
    } else {
        list.iter().position(|e| e.key() == key)
    }
}

/// A list position as a [`Nb::rev`] hint.
#[inline(always)]
fn rev_of(q: usize) -> u16 {
    u16::try_from(q).unwrap_or(NO_REV)
}

/// What one iteration did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepStats {
    /// The iteration just completed (1-based).
    pub iteration: u64,
    /// Particles that moved.
    pub moved: usize,
    /// Particles that were in provable free fall (their move was not computed).
    pub falling: usize,
    /// Bulk packing fraction after the iteration (window rule of [`Measures`]).
    pub phi_bulk: f64,
    /// Mean reference-voxel height.
    pub mean_height: f64,
}

/// A bed of grains in the packing box, advanced one iteration at a time.
#[derive(Debug)]
pub struct Bed {
    params: PackParams,
    spec: BedSpec,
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
    pool: Option<std::sync::Arc<rayon::ThreadPool>>,
    crew: Option<Crew>,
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
    /// Diagnostic counters of the free-fall bookkeeping: isolation tests, failed at a
    /// wall, failed near a falling body, failed near an active body, succeeded, and the
    /// sum of the horizons granted; of the slab schedule: iterations, particles near a
    /// slab edge, checks of a particle of another slab that must be done first, and
    /// particles put off.
    pub diag: [u64; 10],
}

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

/// Beds with fewer particles run on one worker (small in debug builds, so that the
/// tests run several slabs).
const PAR_MIN: usize = if cfg!(debug_assertions) { 16 } else { 256 };
/// Fewer free-fall candidates than this have their horizons computed on the calling
/// thread (about 135 an iteration on the benchmark: in parallel they took 1.56 s
/// against 1.06 s here, the pool's wake-ups and spinning costing more than the work).
const PAR_HORIZONS_MIN: usize = if cfg!(debug_assertions) { 4 } else { 1024 };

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
struct Pace {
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
    fn pick(&self, t: u64) -> (bool, bool) {
        if self.alternate {
            return (t % 2 == 0, false);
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
    fn record(&mut self, slab: bool, tried: bool, secs: f64) {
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

/// A horizon computed in parallel: the horizon, the partners and the diagnostic counts.
#[derive(Debug)]
struct Horizon {
    h: u64,
    partners: Vec<(u32, u32, u64)>,
    diag: [u64; 6],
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

/// Threads kept between iterations for the slab schedule's workers 1..k (worker 0 is
/// the calling thread): a spawn and join per iteration cost ~120 us, a wake-up ~7 us.
struct Crew {
    shared: std::sync::Arc<CrewShared>,
    handles: Vec<std::thread::JoinHandle<()>>,
}

type Job = *const (dyn Fn(usize) + Sync + 'static);

struct CrewShared {
    job: std::sync::Mutex<(u64, Option<SendJob>)>,
    wake: std::sync::Condvar,
    pending: std::sync::atomic::AtomicUsize,
    /// The first panic of a helper in this run, handed on to the caller.
    panic: std::sync::Mutex<Option<Box<dyn std::any::Any + Send>>>,
    /// A run is going on (runs must not overlap: the job's lifetime is erased).
    busy: std::sync::atomic::AtomicBool,
    caller: std::sync::Mutex<Option<std::thread::Thread>>,
    quit: std::sync::atomic::AtomicBool,
}

#[derive(Clone, Copy)]
struct SendJob(Job);
unsafe impl Send for SendJob {}

impl std::fmt::Debug for Crew {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Crew({})", self.handles.len())
    }
}

impl Crew {
    fn new(helpers: usize) -> Result<Crew> {
        use std::sync::atomic::Ordering;
        let shared = std::sync::Arc::new(CrewShared {
            job: std::sync::Mutex::new((0, None)),
            wake: std::sync::Condvar::new(),
            pending: std::sync::atomic::AtomicUsize::new(0),
            panic: std::sync::Mutex::new(None),
            busy: std::sync::atomic::AtomicBool::new(false),
            caller: std::sync::Mutex::new(None),
            quit: std::sync::atomic::AtomicBool::new(false),
        });
        let mut crew = Crew {
            shared: shared.clone(),
            handles: Vec::with_capacity(helpers),
        };
        for w in 1..=helpers {
            let sh = shared.clone();
            let handle = std::thread::Builder::new()
                .name(format!("cempack-slab-{w}"))
                .spawn(move || {
                    let mut seen = 0u64;
                    loop {
                        let job = {
                            let mut g = sh.job.lock().unwrap();
                            while g.0 == seen && !sh.quit.load(Ordering::Acquire) {
                                g = sh.wake.wait(g).unwrap();
                            }
                            if sh.quit.load(Ordering::Acquire) {
                                return;
                            }
                            seen = g.0;
                            g.1.expect("a job with the new epoch")
                        };
                        // SAFETY: `run` waits until `pending` is 0 before the job ends.
                        let f = unsafe { &*job.0 };
                        if let Err(e) =
                            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(w)))
                        {
                            sh.panic.lock().unwrap().get_or_insert(e);
                        }
                        if sh.pending.fetch_sub(1, Ordering::AcqRel) == 1 {
                            if let Some(t) = sh.caller.lock().unwrap().as_ref() {
                                t.unpark();
                            }
                        }
                    }
                })
                // A crew that could not start all its threads ends the ones it started
                // (its Drop).
                .map_err(|e| {
                    Error::invalid("threads", format!("cannot start a worker thread: {e}"))
                })?;
            crew.handles.push(handle);
        }
        Ok(crew)
    }

    /// `f(0)` on the calling thread and `f(w)` on helper `w`, all at once; returns when
    /// every call has returned (panics after them if one of the helpers' did).
    fn run(&self, f: &(dyn Fn(usize) + Sync)) {
        use std::sync::atomic::Ordering;
        struct WaitAll<'a>(&'a CrewShared);
        impl Drop for WaitAll<'_> {
            fn drop(&mut self) {
                while self.0.pending.load(Ordering::Acquire) != 0 {
                    std::thread::park();
                }
                self.0.job.lock().unwrap().1 = None;
                self.0.busy.store(false, Ordering::Release);
            }
        }
        let sh = &*self.shared;
        assert!(
            !sh.busy.swap(true, Ordering::AcqRel),
            "Crew::run called while another run is going on"
        );
        *sh.caller.lock().unwrap() = Some(std::thread::current());
        sh.pending.store(self.handles.len(), Ordering::Release);
        // SAFETY: the lifetime is erased only until `WaitAll` has seen every helper done.
        let job: Job = unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync), Job>(f) };
        {
            let mut g = sh.job.lock().unwrap();
            g.0 += 1;
            g.1 = Some(SendJob(job));
        }
        sh.wake.notify_all();
        let wait = WaitAll(sh);
        f(0);
        drop(wait);
        // (Taken first: the lock must not be held while the panic unwinds.)
        let panic = sh.panic.lock().unwrap().take();
        if let Some(e) = panic {
            std::panic::resume_unwind(e);
        }
    }
}

impl Drop for Crew {
    fn drop(&mut self) {
        self.shared
            .quit
            .store(true, std::sync::atomic::Ordering::Release);
        {
            let _g = self.shared.job.lock().unwrap();
        }
        self.shared.wake.notify_all();
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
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

/// Binned areas with a tabulated force factor (`Bed::force_factor`).
const FORCE_FACTORS: usize = 4096;

/// `C_E sqrt(A / 6) s_v` (Eq. 5-6) for the binned area `a` (1/6 voxel units), in this
/// order of operations (the force is this times the Maxwell speed).
#[inline]
fn force_factor(ce: f64, sv: f64, a: usize) -> f64 {
    ce * (a as f64 / 6.0).sqrt() * sv
}

/// Mask of all 26 moves.
const ALL_MOVES: u32 = (1 << 26) - 1;

/// True when the mask blocks every move.
#[inline(always)]
fn caged(blocked: u32) -> bool {
    blocked & ALL_MOVES == ALL_MOVES
}

/// Index of the move `-z` in `MOVES`.
const DOWN: usize = 12;
/// Mask bits that can turn a grain's move away from `-z`: contacts on the x and y faces
/// (sideways forces, friction on z) and on the `-z` face (blocks `-z`, pushes up). A
/// contact on `+z` only pushes down; blocked diagonal moves matter only when the best
/// move is blocked.
const DISTURB: u32 = FACE_BITS[0] | FACE_BITS[1] | FACE_BITS[2] | FACE_BITS[3] | FACE_BITS[5];

/// Per axis, the mask of the moves with a component along it.
const AXIS_MOVES: [u32; 3] = axis_moves();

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
const MOVES_F64: [[f64; 3]; 26] = {
    let mut out = [[0.0; 3]; 26];
    let mut k = 0;
    while k < 26 {
        out[k] = [MOVES[k][0] as f64, MOVES[k][1] as f64, MOVES[k][2] as f64];
        k += 1;
    }
    out
};

/// `1 / |n|` of each move of `MOVES`.
const INV_NORMS: [f64; 26] = {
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

/// Neighbour-list entries per batch of [`for_candidates`].
const CANDIDATE_BATCH: usize = 32;

/// How many particles ahead a worker prefetches neighbour lists.
const PREFETCH_AHEAD: usize = 2;

/// Offset of a listed body's reference voxel from `up` (the listing particle's
/// unwrapped position), given the body's unwrapped position `q`.
#[inline(always)]
fn listed_offset(nb: &Nb, q: [i32; 3], up: [i32; 3]) -> [i32; 3] {
    [q[0] - up[0] + nb.sx, q[1] - up[1] + nb.sy, q[2] - up[2]]
}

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
    // Not zeroed: filling 512 bytes for every contact analysis took ~3 % of the
    // benchmark's run time (a `memset` call each).
    let mut batch = [std::mem::MaybeUninit::<(u32, [i32; 3])>::uninit(); CANDIDATE_BATCH];
    for chunk in list.chunks(CANDIDATE_BATCH) {
        let mut n = 0;
        for nb in chunk {
            let d = listed_offset(nb, upos(nb.j as usize), up);
            let (off, bound, _) = touch[nb.shape as usize];
            // `n <= ` the entries before this one in the chunk, so `n < CANDIDATE_BATCH`.
            batch[n].write((nb.shape as u32, d));
            n += (centre_r2(d, off) <= bound) as usize;
        }
        for e in &batch[..n] {
            // SAFETY: slots 0..n were written in this chunk (slot `n` is written before
            // `n` grows past it).
            let (b, d) = unsafe { e.assume_init() };
            f(b as usize, d)?;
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
fn list_contacts(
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

/// `|2 v|^2` for the centre offset `v` of a body at reference offset `d` with the
/// doubled centre shift `off` of [`touch_bounds`] (compared with its bounds).
#[inline(always)]
fn centre_r2(d: [i32; 3], off: i32) -> i64 {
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
fn touch_bounds(shapes: &[Shape]) -> Vec<(i32, i64, i64)> {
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

/// The best of the `eligible` moves with the scores `sc` (Eq. 8): the highest score if
/// it is positive, and among moves of equal score the one with the highest tie key
/// (`tie(k)`; the first of equal keys); none when the first eligible score is NaN.
/// Keys are drawn only for exact ties. The same choice as a running comparison in move
/// order.
#[inline(always)]
fn best_move(sc: &[f64; 26], eligible: u32, tie: impl Fn(usize) -> u64) -> Option<usize> {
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

/// Two co-falling bodies are at Chebyshev distance 3 or more.
#[inline]
fn static_clear(a: &Shape, b: &Shape, d: [i32; 3]) -> bool {
    separation(a, b, d).iter().any(|&v| v >= 3) || slack(a, b, d) > 1e-9
}

impl Bed {
    /// Check the box against the grains and place them by RSA, largest first, in the
    /// whole box (the paper's initial state). In `rsa` mode a class that cannot be
    /// placed ends the placement (saturation); in the other modes it is an error.
    ///
    /// ```
    /// use cempack::pack::{Bed, BedSpec, GrainClass, PackParams};
    /// let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0,
    ///     digitisation: cempack::grain::Digitisation::Paper,
    ///     classes: vec![GrainClass { size: 3, count: 10 }] };
    /// let bed = Bed::from_rsa(&PackParams::default(), &spec).unwrap();
    /// assert_eq!(bed.len(), 10);
    /// ```
    pub fn from_rsa(params: &PackParams, spec: &BedSpec) -> Result<Bed> {
        let (mut bed, counts) = Bed::empty(params, spec)?;
        bed.place_rsa(&counts)?;
        bed.ready();
        Ok(bed)
    }

    /// A bed with grains at given reference voxels (x and y are wrapped into the box);
    /// `spec.classes` is ignored. Fails when a grain crosses a wall or two overlap.
    ///
    /// ```
    /// use cempack::pack::{Bed, BedSpec, PackParams};
    /// let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0,
    ///     digitisation: cempack::grain::Digitisation::Paper, classes: vec![] };
    /// let bed = Bed::from_grains(&PackParams::default(), &spec, &[(3, [5, 5, 10]), (3, [5, 5, 17])]).unwrap();
    /// assert_eq!(bed.len(), 2);
    /// assert!(Bed::from_grains(&PackParams::default(), &spec, &[(3, [5, 5, 10]), (3, [5, 5, 15])]).is_err());
    /// ```
    pub fn from_grains(
        params: &PackParams,
        spec: &BedSpec,
        grains: &[(u32, [i32; 3])],
    ) -> Result<Bed> {
        let mut spec = spec.clone();
        spec.classes.clear();
        for &(size, _) in grains {
            match spec.classes.iter_mut().find(|c| c.size == size) {
                Some(c) => c.count += 1,
                None => spec.classes.push(super::GrainClass { size, count: 1 }),
            }
        }
        let (mut bed, counts) = Bed::empty(params, &spec)?;
        let mut nb = Vec::new();
        for (k, &(size, p)) in grains.iter().enumerate() {
            let s = bed
                .cache
                .shapes
                .iter()
                .position(|sh| sh.size == size)
                .expect("shape");
            let sh = &bed.cache.shapes[s];
            let p = [
                p[0].rem_euclid(bed.dims[0]),
                p[1].rem_euclid(bed.dims[1]),
                p[2],
            ];
            if p[2] + sh.lo[2] < 0 || p[2] + sh.hi[2] >= bed.dims[2] {
                return Err(Error::invalid(
                    "grains",
                    format!("grain {k} crosses a wall"),
                ));
            }
            if let Some(j) = bed.overlapped_by(s, p, &mut nb) {
                return Err(Error::invalid(
                    "grains",
                    format!("grains {j} and {k} overlap"),
                ));
            }
            bed.push_grain(s, p);
        }
        bed.all_placed(&counts);
        bed.ready();
        Ok(bed)
    }

    /// A grain already in the bed that a grain of shape `s` at `p` would overlap
    /// (found with the cell grid and the pair tables: memory of the bed, not the box).
    fn overlapped_by(
        &mut self,
        s: usize,
        p: [i32; 3],
        nb: &mut Vec<(u32, [i32; 3])>,
    ) -> Option<u32> {
        nb.clear();
        self.gather(Lists::All, s, p, 0, nb, None);
        nb.iter()
            .copied()
            .find(|&(j, d)| {
                self.cache
                    .get(s, self.shape_of[j as usize], d)
                    .is_some_and(|e| e.mask & REST_BIT != 0)
            })
            .map(|(j, _)| j)
    }

    /// Per-class counts of a bed in which every requested grain (`counts`, per shape)
    /// is placed.
    fn all_placed(&mut self, counts: &[usize]) {
        self.classes = self
            .cache
            .shapes
            .iter()
            .zip(counts)
            .map(|(sh, &c)| ClassCount {
                diameter: sh.diameter,
                size: sh.size,
                voxels_each: sh.volume,
                requested: c,
                placed: c,
            })
            .collect();
    }

    /// The state of the bed between two iterations, for [`Bed::restore`]; `seconds`:
    /// the wall time the run has taken so far.
    ///
    /// ```
    /// use cempack::pack::{Bed, BedSpec, GrainClass, PackParams};
    /// let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0,
    ///     digitisation: cempack::grain::Digitisation::Paper,
    ///     classes: vec![GrainClass { size: 3, count: 10 }] };
    /// let mut bed = Bed::from_rsa(&PackParams::default(), &spec).unwrap();
    /// bed.step();
    /// let ck = bed.checkpoint(1.5);
    /// assert_eq!((ck.iteration, ck.grains.len(), ck.history.len()), (1, 10, 1));
    /// ```
    pub fn checkpoint(&self, seconds: f64) -> Checkpoint {
        Checkpoint {
            format: checkpoint::FORMAT.into(),
            version: checkpoint::VERSION,
            engine: crate::calibrate::engine_id(),
            fingerprint: checkpoint::fingerprint(&self.params, &self.spec),
            seed: self.params.seed,
            iteration: self.t,
            moves: self.moves,
            seconds,
            grains: self
                .pos
                .iter()
                .zip(&self.shape_of)
                .map(|(p, &s)| [s as i64, p[0] as i64, p[1] as i64, p[2] as i64])
                .collect(),
            history: self
                .history
                .iter()
                .map(|h| [h.0.to_bits(), h.1.to_bits(), h.2 as u64, h.3.to_bits()])
                .collect(),
        }
    }

    /// The bed of a checkpoint written by [`Bed::checkpoint`] for the same parameters
    /// and bed (`params.threads` may differ): it goes on exactly as the bed that wrote
    /// it would have. Fails, saying why, when the checkpoint is of another run, another
    /// engine revision, or does not fit the bed (a class or a grain outside the box,
    /// class counts that differ, two grains that overlap).
    ///
    /// ```
    /// use cempack::pack::{Bed, BedSpec, GrainClass, PackParams};
    /// let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0,
    ///     digitisation: cempack::grain::Digitisation::Paper,
    ///     classes: vec![GrainClass { size: 3, count: 10 }] };
    /// let params = PackParams::default();
    /// let mut bed = Bed::from_rsa(&params, &spec).unwrap();
    /// bed.step();
    /// let ck = bed.checkpoint(0.0);
    /// let mut again = Bed::restore(&params, &spec, &ck).unwrap();
    /// bed.step();
    /// again.step();
    /// assert_eq!(bed.centres(), again.centres());
    /// let mut other = params.clone();
    /// other.cof = 0.7;
    /// assert!(Bed::restore(&other, &spec, &ck).is_err());
    /// ```
    pub fn restore(params: &PackParams, spec: &BedSpec, ck: &Checkpoint) -> Result<Bed> {
        let bad = |m: String| Error::invalid("checkpoint", m);
        let engine = crate::calibrate::engine_id();
        if ck.engine != engine {
            return Err(bad(format!(
                "written by {}, this build is {engine}",
                ck.engine
            )));
        }
        if ck.fingerprint != checkpoint::fingerprint(params, spec) {
            return Err(bad(
                "of another run (its parameters or bed differ from these)".into(),
            ));
        }
        let (mut bed, counts) = Bed::empty(params, spec)?;
        let total: usize = counts.iter().sum();
        if ck.grains.len() != total {
            return Err(bad(format!(
                "holds {} grains, the bed {total}",
                ck.grains.len()
            )));
        }
        let mut seen = vec![0usize; counts.len()];
        let mut nb = Vec::new();
        for (k, g) in ck.grains.iter().enumerate() {
            let s = usize::try_from(g[0])
                .ok()
                .filter(|&s| s < counts.len())
                .ok_or_else(|| bad(format!("grain {k}: no size class {}", g[0])))?;
            let sh = &bed.cache.shapes[s];
            let inside = |v: i64, n: i32| (0..n as i64).contains(&v);
            let p = [g[1], g[2], g[3]];
            if !inside(p[0], bed.dims[0])
                || !inside(p[1], bed.dims[1])
                || !inside(p[2].saturating_add(sh.lo[2] as i64), bed.dims[2])
                || !inside(p[2].saturating_add(sh.hi[2] as i64), bed.dims[2])
            {
                return Err(bad(format!("grain {k} at {p:?} is outside the box")));
            }
            let p = p.map(|v| v as i32);
            if let Some(j) = bed.overlapped_by(s, p, &mut nb) {
                return Err(bad(format!("grains {j} and {k} overlap")));
            }
            seen[s] += 1;
            bed.push_grain(s, p);
        }
        if seen != counts {
            return Err(bad(format!(
                "grains per class {seen:?}, the bed {counts:?}"
            )));
        }
        bed.all_placed(&counts);
        bed.t = ck.iteration;
        bed.moves = ck.moves;
        bed.history = ck
            .history
            .iter()
            .map(|h| {
                (
                    f64::from_bits(h[0]),
                    f64::from_bits(h[1]),
                    h[2] as usize,
                    f64::from_bits(h[3]),
                )
            })
            .collect();
        if bed.history.len() as u64 != bed.t {
            return Err(bad(format!(
                "{} history rows for {} iterations",
                bed.history.len(),
                bed.t
            )));
        }
        bed.ready();
        Ok(bed)
    }

    fn push_grain(&mut self, s: usize, p: [i32; 3]) {
        let id = self.pos.len() as u32;
        self.pos.push(p);
        self.shape_of.push(s);
        self.grid.insert(id, s, p);
        self.add_profile(s, p[2], 1);
        self.height_sum += p[2] as i64;
    }

    fn ready(&mut self) {
        let (mut vd, mut v) = (0.0, 0.0);
        for &s in &self.shape_of {
            let sh = &self.cache.shapes[s];
            vd += sh.volume as f64 * sh.diameter as f64;
            v += sh.volume as f64;
        }
        self.mean_diameter = if v > 0.0 { vd / v } else { 1.0 };
        let n = self.pos.len();
        self.falling = vec![false; n];
        self.fall_until = vec![0; n];
        self.next_try = vec![0; n];
        self.lonely = vec![true; n];
        self.cand = vec![false; n];
        self.rank = vec![0; n];
        self.order = (0..n as u32).collect();
        self.upos = self.pos.clone();
        self.anchor = self.pos.clone();
        self.nbrs = vec![Vec::new(); n];
        self.nbr_base = vec![0; n];
        self.old_seen = vec![0; n];
        self.old_at = vec![0; n];
        for i in 0..n {
            self.refresh(i);
        }
        self.update_horizons(self.workers > 1);
    }

    /// Rebuild the neighbour list of particle `i` from the cell grid: every other body
    /// (and periodic image) within the list gap of it now; enter `i` in the lists of
    /// those bodies and remove it from the lists of the bodies it no longer finds.
    /// Invariant: whenever two bodies, neither of them in provable free fall, are
    /// within `INTERACT_GAP` of each other, each is in the other's list.
    /// Proof, one worker: let `T` be the last rebuild of either list; every particle not
    /// falling stays within `SKIN` of the position of its last rebuild (it is rebuilt
    /// right after the move that takes it further), so since `T` the rebuilt one moved
    /// at most `SKIN` and the other at most `2 SKIN`; the gap of the pair at `T` was at
    /// most `INTERACT_GAP + 3 SKIN = LIST_GAP`, so `T`'s query found it, and the lists
    /// are symmetric (a rebuild enters the particle in the lists of the bodies it finds
    /// and removes it from the lists of those it no longer finds), so `T` put the pair
    /// in both. Several workers ([`Bed::sweep`]): lists
    /// are rebuilt after all moves of an iteration, so a particle is at most `SKIN + 1`
    /// from its list's place while the list is used, and at `T` the other was within
    /// `SKIN` of its own (every list further away is rebuilt in the same pass): the gap
    /// shrinks by at most `(SKIN + 1) + (2 SKIN + 1)`, hence `SWEEP_LIST_GAP`. A falling
    /// particle is not rebuilt while it falls (nothing active comes near it) and is
    /// rebuilt when it stops. Lists may hold bodies that moved away since (they cost a
    /// touch test). A list that grew much since its rebuild is rebuilt.
    fn refresh(&mut self, i: usize) {
        self.refresh_one(i);
        while let Some(j) = self.pending.pop() {
            let j = j as usize;
            if self.nbrs[j].len() > self.nbr_cap(j) {
                self.refresh_one(j);
            }
        }
    }

    #[inline]
    fn nbr_cap(&self, j: usize) -> usize {
        2 * self.nbr_base[j] + 32
    }

    fn refresh_one(&mut self, i: usize) {
        self.anchor[i] = self.upos[i];
        let s = self.shape_of[i];
        let p = self.pos[i];
        let mut old = std::mem::take(&mut self.nbrs[i]);
        let mut list = std::mem::take(&mut self.spare_list);
        list.clear();
        {
            let shapes = &self.cache.shapes;
            let upos = &self.upos;
            let a = &shapes[s];
            let ui = upos[i];
            let id = i as u32;
            let gap = self.list_gap;
            self.grid.query(&self.pos, p, a.ext, gap, |r, d| {
                if r.id == id {
                    return;
                }
                let sep = separation(a, &shapes[r.shape as usize], d);
                if sep[0] <= gap && sep[1] <= gap && sep[2] <= gap {
                    let uj = upos[r.id as usize];
                    list.push(Nb {
                        j: r.id,
                        shape: r.shape as u16,
                        rev: NO_REV,
                        sx: d[0] - (uj[0] - ui[0]),
                        sy: d[1] - (uj[1] - ui[1]),
                    });
                }
            });
        }
        // The lists are symmetric: `j` (at a shift) is in `i`'s list exactly when `i`
        // (at the opposite shift) is in `j`'s. So the back entries of the old list are
        // where its hints say (checked; else found by a scan), a new neighbour's list
        // has no back entry and gets one without a scan, and a neighbour that left has
        // its back entry removed. Old entries by particle: `old_at[j]` is the place of
        // `j` in `old` (`MANY` for a particle listed at several periodic shifts, then
        // looked for in `old` by key), valid when `old_seen[j]` is this rebuild's stamp.
        const MANY: u32 = u32::MAX;
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.old_seen.fill(0);
            self.stamp = 1;
        }
        let stamp = self.stamp;
        for (o, nb) in old.iter().enumerate() {
            let j = nb.j as usize;
            if self.old_seen[j] == stamp {
                self.old_at[j] = MANY;
            } else {
                self.old_seen[j] = stamp;
                self.old_at[j] = o as u32;
            }
        }
        // The new list is the old one with the neighbours that left taken out and the
        // new ones put in: a neighbour that stays keeps its place, so its back entry
        // (whose hint points at that place) is not touched. Most neighbours stay, and
        // each touch of another list is a cache miss.
        let mut kept = std::mem::take(&mut self.kept);
        kept.clear();
        kept.resize(old.len(), false);
        let mut fresh = std::mem::take(&mut self.fresh);
        fresh.clear();
        for nb in &list {
            let j = nb.j as usize;
            let o = if self.old_seen[j] != stamp {
                None
            } else if self.old_at[j] != MANY {
                let o = self.old_at[j] as usize;
                (old[o].key() == nb.key()).then_some(o)
            } else {
                old.iter().position(|e| e.key() == nb.key())
            };
            match o {
                Some(o) => kept[o] = true,
                None => fresh.push(*nb),
            }
        }
        // Neighbours that left: remove `i`'s back entry from their lists.
        for (o, nb) in old.iter().enumerate() {
            if !kept[o] {
                self.remove_entry(nb.j as usize, nb.back(i, s, NO_REV).key(), nb.rev);
            }
        }
        // New neighbours: into the places of those that left, then at the end; each
        // gets a back entry at the end of its list.
        let mut holes = (0..old.len()).filter(|&o| !kept[o]).collect::<Vec<_>>();
        holes.reverse();
        for nb in fresh.drain(..) {
            let j = nb.j as usize;
            let q = holes.pop().unwrap_or(old.len());
            let back = nb.back(i, s, rev_of(q));
            let other = &mut self.nbrs[j];
            debug_assert!(
                !other.iter().any(|e| e.key() == back.key()),
                "lists of {i} and {j} are not symmetric"
            );
            other.push(back);
            let entry = Nb {
                rev: rev_of(other.len() - 1),
                ..nb
            };
            if other.len() > 2 * self.nbr_base[j] + 32 {
                self.pending.push(j as u32);
            }
            if q == old.len() {
                old.push(entry);
            } else {
                old[q] = entry;
            }
        }
        // More left than came: close the places left, the highest first (so the last
        // entry, which moves into the place, is never a place still to close), and
        // point the moved entry's back entry at its new place.
        for &q in &holes {
            old.swap_remove(q);
            if let Some(&m) = old.get(q) {
                // (`m.j != i`: the query leaves `i`'s own images out.)
                let j = m.j as usize;
                let key = m.back(i, s, NO_REV).key();
                let b =
                    find_entry(&self.nbrs[j], key, m.rev).expect("neighbour lists are symmetric");
                self.nbrs[j][b].rev = rev_of(q);
                old[q].rev = rev_of(b);
            }
        }
        self.kept = kept;
        self.fresh = fresh;
        self.nbr_base[i] = old.len();
        self.nbrs[i] = old;
        self.spare_list = list;
    }

    /// Remove the entry of key `key` from particle `j`'s list (it is there: the lists
    /// are symmetric), looked for at `hint` first; the last entry takes its place, and
    /// the back entry of the moved one gets the new place as its hint.
    fn remove_entry(&mut self, j: usize, key: u128, hint: u16) {
        let list = &mut self.nbrs[j];
        let q = find_entry(list, key, hint).expect("neighbour lists are symmetric");
        list.swap_remove(q);
        if let Some(&m) = list.get(q) {
            // `m` moved from the end to `q`: its back entry, in `m.j`'s list, points there.
            let key = m.back(j, self.shape_of[j], NO_REV).key();
            if let Some(e) = self.nbrs[m.j as usize].get_mut(m.rev as usize) {
                if e.key() == key {
                    e.rev = rev_of(q);
                }
            }
        }
    }

    /// Ask the memory system for the start of particle `i`'s neighbour list, which a
    /// later contact analysis reads (no effect on results).
    #[inline(always)]
    fn prefetch_list(&self, i: usize) {
        #[cfg(not(target_arch = "x86_64"))]
        let _ = i;
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            let list = &self.nbrs[i];
            let lines = (list.len() * std::mem::size_of::<Nb>()).div_ceil(64).min(4);
            let base = list.as_ptr() as *const i8;
            for l in 0..lines {
                // SAFETY: a prefetch is a hint; it never faults nor reads into the
                // program, whatever the address (here inside the list's allocation).
                unsafe { _mm_prefetch::<_MM_HINT_T0>(base.wrapping_add(64 * l)) };
            }
        }
    }

    /// Particle `i` leaves provable free fall.
    fn stop_falling(&mut self, i: usize) {
        self.falling[i] = false;
        self.grid
            .set_falling(i as u32, self.shape_of[i], self.pos[i], false);
        self.refresh(i);
    }

    fn empty(params: &PackParams, spec: &BedSpec) -> Result<(Bed, Vec<usize>)> {
        params.validate()?;
        if spec.dims.iter().any(|&d| d == 0 || d > 1 << 24) {
            return Err(Error::invalid(
                "box",
                format!("{:?} must be positive", spec.dims),
            ));
        }
        let dims = spec.dims.map(|d| d as i32);
        let mut classes: Vec<(Shape, usize)> = Vec::new();
        for c in &spec.classes {
            if c.count == 0 {
                continue;
            }
            if c.size == 0 {
                return Err(Error::invalid("size", "grain size must be at least 1"));
            }
            match classes.iter_mut().find(|(s, _)| s.size == c.size) {
                Some(e) => e.1 += c.count,
                None => classes.push((Shape::new(spec.digitisation, c.size), c.count)),
            }
        }
        classes.sort_by_key(|c| std::cmp::Reverse(c.0.volume));
        if classes.len() > u16::MAX as usize {
            return Err(Error::invalid(
                "classes",
                format!(
                    "{} grain sizes; at most {} are supported",
                    classes.len(),
                    u16::MAX
                ),
            ));
        }
        for (s, _) in &classes {
            let w = s.hi[0] - s.lo[0] + 1;
            let h = s.hi[2] - s.lo[2] + 1;
            if dims[0] < 2 * s.ext + 4 || dims[1] < 2 * s.ext + 4 {
                return Err(Error::invalid(
                    "box",
                    format!(
                        "{}x{} is too narrow for grains of diameter {} voxels: x and y need at least {}",
                        dims[0], dims[1], s.diameter, 2 * s.ext + 4
                    ),
                ));
            }
            if dims[2] < h + 1 || w > dims[0] {
                return Err(Error::invalid(
                    "box",
                    format!(
                        "height {} is too low for grains of diameter {}",
                        dims[2], s.diameter
                    ),
                ));
            }
        }
        let ext_max = classes.iter().map(|c| c.0.ext).max().unwrap_or(1);
        let iso_gap = ISO_GAP_MAX.min(dims[0].min(dims[1]) - 2 * ext_max);
        let shapes: Vec<Shape> = classes.iter().map(|c| c.0.clone()).collect();
        let gforce = shapes
            .iter()
            .map(|s| params.gravity_force(s.diameter))
            .collect();
        let exts: Vec<i32> = shapes.iter().map(|s| s.ext).collect();
        let counts: Vec<usize> = classes.iter().map(|c| c.1).collect();
        let touch = touch_bounds(&shapes);
        let mut bed = Bed {
            params: params.clone(),
            spec: spec.clone(),
            dims,
            cache: PairCache::new(shapes),
            grid: Grid::new(dims, &exts),
            shape_of: Vec::new(),
            pos: Vec::new(),
            upos: Vec::new(),
            anchor: Vec::new(),
            nbrs: Vec::new(),
            nbr_base: Vec::new(),
            spare_list: Vec::new(),
            fresh: Vec::new(),
            stamp: 0,
            old_seen: Vec::new(),
            old_at: Vec::new(),
            kept: Vec::new(),
            pending: Vec::new(),
            touch: Vec::new(),
            rank: Vec::new(),
            pool: None,
            crew: None,
            workers: 1,
            pace: Pace::default(),
            list_gap: LIST_GAP,
            falling: Vec::new(),
            fall_until: Vec::new(),
            next_try: Vec::new(),
            lonely: Vec::new(),
            cand: Vec::new(),
            profile: vec![0; dims[2] as usize],
            rise: Vec::new(),
            height_sum: 0,
            t: 0,
            order: Vec::new(),
            noise: Noise::new(params.seed),
            gforce,
            force_factor: {
                let (ce, sv) = params.effective_ce_sv();
                (0..FORCE_FACTORS)
                    .map(|a| force_factor(ce, sv, a))
                    .collect()
            },
            skip: params.free_fall_skip
                && params.mode != Mode::Rsa
                && params.vibration < 0.4
                && iso_gap >= 3,
            iso_gap,
            moves: 0,
            classes: Vec::new(),
            history: Vec::new(),
            stop: None,
            scratch: Vec::new(),
            mean_diameter: 0.0,
            tops: Vec::new(),
            diag: [0; 10],
        };
        bed.touch = touch;
        match params.threads {
            0 => bed.workers = rayon::current_num_threads(),
            1 => {}
            k => {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(k)
                    .build()
                    .map_err(|e| Error::invalid("threads", e.to_string()))?;
                bed.pool = Some(std::sync::Arc::new(pool));
                bed.workers = k;
            }
        }
        if bed.workers > 1 {
            bed.list_gap = SWEEP_LIST_GAP;
            bed.crew = Some(Crew::new(bed.workers - 1)?);
        }
        bed.rise = bed
            .cache
            .shapes
            .iter()
            .map(|sh| {
                let c = |k: usize| sh.slices.get(k).map_or(0, |&v| v as i64);
                (0..=sh.slices.len())
                    .map(|k| k.checked_sub(1).map_or(0, c) - c(k))
                    .collect()
            })
            .collect();
        Ok((bed, counts))
    }

    fn place_rsa(&mut self, counts: &[usize]) -> Result<()> {
        let mut rng = crate::rng::stream(self.params.seed, "pack-rsa");
        let mut nb = Vec::new();
        for (s, &count) in counts.iter().enumerate() {
            let sh = self.cache.shapes[s].clone();
            let zlo = -sh.lo[2];
            let zhi = self.dims[2] - 1 - sh.hi[2];
            let mut placed = 0;
            'grains: for _ in 0..count {
                for _ in 0..self.params.rsa_tries.max(1) {
                    let p = [
                        rng.random_range(0..self.dims[0]),
                        rng.random_range(0..self.dims[1]),
                        rng.random_range(zlo..=zhi),
                    ];
                    nb.clear();
                    self.gather(Lists::All, s, p, 0, &mut nb, None);
                    let free = nb.iter().all(|&(j, d)| {
                        self.cache
                            .get(s, self.shape_of[j as usize], d)
                            .map_or(true, |e| e.mask & REST_BIT == 0)
                    });
                    if free {
                        self.push_grain(s, p);
                        placed += 1;
                        continue 'grains;
                    }
                }
                if self.params.mode == Mode::Rsa {
                    break;
                }
                let solid: u64 = self.profile.iter().map(|&v| v as u64).sum();
                let total = self.dims.iter().map(|&d| d as u64).product::<u64>();
                return Err(Error::Placement {
                    phase: "grain".into(),
                    diameter: sh.diameter,
                    placed,
                    count,
                    tries: self.params.rsa_tries,
                    reached: solid as f64 / total as f64,
                    target: (solid + ((count - placed) as u64) * sh.volume as u64) as f64
                        / total as f64,
                });
            }
            self.classes.push(ClassCount {
                diameter: sh.diameter,
                size: sh.size,
                voxels_each: sh.volume,
                requested: count,
                placed,
            });
        }
        Ok(())
    }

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

    /// Sphere centres in voxel coordinates, in particle order.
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

    /// The exact free-fall skip of both schedules: a grain certified to fall this
    /// iteration moves -z without its contact analysis (debug builds compute it and
    /// check that the move would be -z). Returns whether it fell.
    fn fall_skipped(&mut self, i: usize) -> bool {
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

    /// Contacts, forces, friction and the move of one particle. Returns true if it moved.
    fn process(&mut self, i: usize) -> bool {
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
    fn check_contacts(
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
        self.grid.query(&self.pos, p, ext, INTERACT_GAP, |r, d| {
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
    fn wall_mask(&self, s: usize, z: i32) -> u32 {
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
    fn decide(&self, i: usize, mut blocked: u32, mut area: [u64; 6]) -> (Option<usize>, bool) {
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
            f[dir / 2] += if dir % 2 == 0 { vib } else { -vib };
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
        // Friction (Eq. 7), "stick-perp".
        let ptot = psum[0] + psum[1] + psum[2];
        let mut stuck = [false; 3];
        for a in 0..3 {
            let budget = self.params.cof * (ptot - psum[a]);
            if f[a].abs() <= budget {
                f[a] = 0.0;
                stuck[a] = true;
            }
        }
        // The move (Eq. 8): argmax of F.n, random ties; guarded next best if blocked.
        let mut sc = [0.0f64; 26];
        for k in 0..26 {
            let m = &MOVES_F64[k];
            sc[k] = (f[0] * m[0] + f[1] * m[1] + f[2] * m[2]) * INV_NORMS[k];
        }
        let pick =
            |eligible: u32| best_move(&sc, eligible, |k| noise.bits(id, SLOT_TIE + k as u32));
        let mut chosen = pick(ALL_MOVES);
        if let Some(k) = chosen {
            if blocked & (1 << k) != 0 {
                let mut eligible = ALL_MOVES & !blocked;
                for a in 0..3 {
                    if stuck[a] {
                        eligible &= !AXIS_MOVES[a];
                    }
                }
                chosen = pick(eligible);
            }
        }
        (chosen, !disturbed && !wall && chosen == Some(DOWN))
    }

    /// `out[k] = f(items[k])` for every `k`, computed in parallel (at least `min_len`
    /// items per task) on the engine's pool, or rayon's global pool without one.
    fn par_map_into<T: Send>(
        &self,
        items: &[u32],
        min_len: usize,
        f: impl Fn(usize) -> T + Sync + Send,
        out: &mut Vec<T>,
    ) {
        let mut run = || {
            use rayon::prelude::*;
            items
                .par_iter()
                .with_min_len(min_len)
                .map(|&i| f(i as usize))
                .collect_into_vec(out);
        };
        match &self.pool {
            Some(p) => p.install(run),
            None => run(),
        }
    }

    /// One iteration's contact analyses and moves on one worker: each particle in rank
    /// order is computed and moved at once (lists rebuilt right after the move).
    /// Returns the particles moved and those of them that fell without a computation.
    fn sequential(&mut self) -> (usize, usize) {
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
    fn sweep(&mut self) -> (usize, usize) {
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
            self.diag[8] += slab.checks;
            self.diag[9] += slab.put_off;
        }
        self.diag[6] += 1;
        self.diag[7] += near_edge.iter().filter(|&&e| e).count() as u64;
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

    /// [`Bed::contacts_by_grid`] by a scan of every particle and its periodic images at
    /// the positions `view` (debug checks of the sweep, whose cell grid lags).
    #[cfg(debug_assertions)]
    fn contacts_by_scan(&self, i: usize, view: &[[i32; 3]]) -> (u32, [u64; 6]) {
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

    /// Run one iteration.
    ///
    /// ```
    /// use cempack::pack::{Bed, BedSpec, GrainClass, PackParams};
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

    /// Bulk phi by the window rule, the mean reference height and the deep phi, from
    /// the running z-profile.
    fn quick_measures(&mut self) -> (f64, f64, f64) {
        let top = self.bed_top();
        let area = (self.dims[0] as i64 * self.dims[1] as i64) as f64;
        let phi_in = |w: measure::Window| {
            let solid: i64 = self.profile[w.z0..w.z1].iter().sum();
            solid as f64 / (area * (w.z1 - w.z0).max(1) as f64)
        };
        let phi = phi_in(measure::bulk_window(top, self.mean_diameter, 2.0));
        let deep = phi_in(measure::bulk_window(top, self.mean_diameter, 4.0));
        let h = self.height_sum as f64 / self.pos.len().max(1) as f64;
        (phi, h, deep)
    }

    /// Top of the bed: one above the 98th percentile of the grains' highest voxels,
    /// weighted by grain volume (robust to a few loose grains on top; for one size it is
    /// the plain percentile, for a PSD the large grains count by their volume).
    fn bed_top(&mut self) -> usize {
        if self.pos.is_empty() {
            return 1;
        }
        let mono = self.cache.shapes.len() == 1;
        self.tops.clear();
        for (p, &s) in self.pos.iter().zip(&self.shape_of) {
            self.tops.push(p[2] + self.cache.shapes[s].hi[2]);
        }
        let n = self.tops.len();
        if mono {
            let k = ((n as f64 * 0.98).floor() as usize).min(n - 1);
            let (_, v, _) = self.tops.select_nth_unstable(k);
            return (*v + 1) as usize;
        }
        let mut w: Vec<(i32, u64)> = self
            .tops
            .iter()
            .zip(&self.shape_of)
            .map(|(&t, &s)| (t, self.cache.shapes[s].volume as u64))
            .collect();
        w.sort_unstable();
        let total: u64 = w.iter().map(|v| v.1).sum();
        let limit = (total as f64 * 0.98).floor() as u64;
        let mut acc = 0u64;
        for &(t, v) in &w {
            acc += v;
            if acc > limit {
                return (t + 1) as usize;
            }
        }
        (w[w.len() - 1].0 + 1) as usize
    }

    /// Check that no two bodies share a voxel and every body is inside the walls.
    ///
    /// ```
    /// # use cempack::pack::*;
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
        diag: &mut [u64; 6],
    ) -> u64 {
        let s = self.shape_of[i];
        let p = self.pos[i];
        let t = self.t;
        let sh = &self.cache.shapes[s];
        let zb = p[2] + sh.lo[2];
        let zt = p[2] + sh.hi[2];
        diag[0] += 1;
        if zb < 2 || zt > self.dims[2] - 2 {
            diag[1] += 1;
            return 0;
        }
        if self.listed_blocker(i) {
            diag[3] += 1;
            return 0;
        }
        let start = partners.len();
        let mut h = 0;
        for gap in self.horizon_gaps() {
            let cap = horizon_cap(gap);
            h = ((zb - 1) as u64).min(cap);
            let mut why = 4;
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
                        why = 2;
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
                            why = 3;
                            break;
                        }
                    }
                }
            }
            if h < cap || gap == self.iso_gap {
                diag[why] += 1;
                if h >= 1 {
                    diag[5] += h;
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
            diag: [0; 6],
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
            let mut diag = [0; 6];
            let h = self.horizon_scan(i, &mut nb, partners, &mut missing, &mut diag);
            if missing.is_empty() {
                for q in 0..6 {
                    self.diag[q] += diag[q];
                }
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
    /// candidates are computed on the engine's pool.
    fn update_horizons(&mut self, parallel: bool) {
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
        if parallel && cands.len() >= PAR_HORIZONS_MIN {
            // Read-only horizons in parallel; one that needs a missing pair entry is
            // recomputed here (same result, fills the cache).
            let mut res: Vec<Option<Horizon>> = Vec::new();
            self.par_map_into(&cands, 32, |i| self.horizon_ro(i), &mut res);
            for (k, r) in res.into_iter().enumerate() {
                let i = cands[k] as usize;
                match r {
                    Some(r) => {
                        hs[i] = r.h;
                        partners.extend(r.partners);
                        for q in 0..6 {
                            self.diag[q] += r.diag[q];
                        }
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

    /// The stop rule: window means of bulk (or, with `stop.measure = deep`, deep) phi
    /// and of the mean height over two consecutive windows, or the iteration cap.
    fn check_stop(&self) -> Option<StopReason> {
        let w = self.params.stop.window as usize;
        let n = self.history.len();
        if n >= 2 * w {
            let deep = self.params.stop.measure == StopMeasure::Deep;
            let mean = |r: &[(f64, f64, usize, f64)], k: usize| {
                r.iter()
                    .map(|v| match k {
                        0 if deep => v.3,
                        0 => v.0,
                        _ => v.1,
                    })
                    .sum::<f64>()
                    / r.len() as f64
            };
            let (a, b) = (&self.history[n - 2 * w..n - w], &self.history[n - w..]);
            let (p1, p2) = (mean(a, 0), mean(b, 0));
            let (h1, h2) = (mean(a, 1), mean(b, 1));
            let rel = |x: f64, y: f64| (y - x).abs() / x.abs().max(1e-12);
            if rel(p1, p2) < self.params.stop.phi_rel_tol
                && rel(h1, h2) < self.params.stop.height_rel_tol
            {
                return Some(StopReason::Settled);
            }
        }
        if self.t >= self.params.stop.max_iterations {
            return Some(StopReason::IterationCap);
        }
        None
    }

    /// True when the stop rule (window means or the cap) would stop the run now.
    pub fn settled(&self) -> bool {
        self.check_stop().is_some()
    }

    /// Iterate until the stop rule fires (at once in `rsa` mode). Reports progress as
    /// stage `pack`, iterations of the cap, with the moving count and the bulk phi.
    pub fn run(&mut self, progress: &dyn Progress) -> StopReason {
        match self.run_with(progress, |_| Ok::<(), std::convert::Infallible>(())) {
            Ok(r) => r,
            Err(never) => match never {},
        }
    }

    /// [`Bed::run`], calling `each` after every iteration (to write checkpoints, say):
    /// the first error it returns stops the run and is returned, the bed left as it
    /// is (a later `run_with` goes on from there).
    ///
    /// ```
    /// use cempack::pack::{Bed, BedSpec, GrainClass, PackParams};
    /// let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0,
    ///     digitisation: cempack::grain::Digitisation::Paper,
    ///     classes: vec![GrainClass { size: 3, count: 10 }] };
    /// let mut params = PackParams::default();
    /// params.stop.max_iterations = 50;
    /// let mut bed = Bed::from_rsa(&params, &spec).unwrap();
    /// let mut seen = 0;
    /// let stop = bed.run_with(&cempack::progress::Silent, |b| {
    ///     seen += 1;
    ///     if b.iteration() == 20 { Err("interrupted") } else { Ok(()) }
    /// });
    /// assert_eq!((stop, seen, bed.iteration()), (Err("interrupted"), 20, 20));
    /// ```
    pub fn run_with<E>(
        &mut self,
        progress: &dyn Progress,
        mut each: impl FnMut(&Bed) -> std::result::Result<(), E>,
    ) -> std::result::Result<StopReason, E> {
        if self.params.mode == Mode::Rsa {
            self.stop = Some(StopReason::RsaOnly);
            return Ok(StopReason::RsaOnly);
        }
        if let Some(r) = self.stop {
            return Ok(r);
        }
        let cap = self.params.stop.max_iterations;
        loop {
            if let Some(r) = self.check_stop() {
                self.stop = Some(r);
                progress.update("pack", self.t, cap, "done");
                return Ok(r);
            }
            let st = self.step();
            each(self)?;
            if st.iteration % 10 == 0 || st.iteration == 1 {
                progress.update(
                    "pack",
                    st.iteration,
                    cap,
                    &format!(
                        "moving {} (free fall {}) phi {:.4}",
                        st.moved, st.falling, st.phi_bulk
                    ),
                );
            }
        }
    }

    /// Per particle: (bodies meeting its Moore shell, bodies blocking one of its 6 face
    /// moves, walls it touches).
    ///
    /// ```
    /// use cempack::pack::{Bed, BedSpec, PackParams};
    /// let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0,
    ///     digitisation: cempack::grain::Digitisation::Paper, classes: vec![] };
    /// let mut bed = Bed::from_grains(&PackParams::default(), &spec, &[(3, [5, 5, 3]), (3, [5, 5, 10])]).unwrap();
    /// assert_eq!(bed.contacts(), vec![(1, 1, 1), (1, 1, 0)]);
    /// ```
    pub fn contacts(&mut self) -> Vec<(u32, u32, u32)> {
        let (m, f, w) = self.contact_counts();
        (0..m.len()).map(|i| (m[i], f[i], w[i])).collect()
    }

    fn contact_counts(&mut self) -> (Vec<u32>, Vec<u32>, Vec<u32>) {
        let n = self.pos.len();
        let mut moore = vec![0u32; n];
        let mut face = vec![0u32; n];
        let mut walls = vec![0u32; n];
        let mut nb = Vec::new();
        for i in 0..n {
            let s = self.shape_of[i];
            let p = self.pos[i];
            nb.clear();
            self.gather(Lists::All, s, p, INTERACT_GAP, &mut nb, Some(i as u32));
            for &(j, d) in &nb {
                if let Some(e) = self.cache.get(s, self.shape_of[j as usize], d) {
                    if e.mask != 0 {
                        moore[i] += 1;
                    }
                    if FACE_BITS.iter().any(|&b| e.mask & b != 0) {
                        face[i] += 1;
                    }
                }
            }
            let sh = &self.cache.shapes[s];
            if p[2] + sh.lo[2] == 0 {
                walls[i] += 1;
            }
            if p[2] + sh.hi[2] == self.dims[2] - 1 {
                walls[i] += 1;
            }
        }
        (moore, face, walls)
    }

    /// The measures of the current bed.
    pub fn measures(&mut self) -> Measures {
        let top = self.bed_top();
        let (moore, face, walls) = self.contact_counts();
        let centres_z: Vec<f64> = self.centres().iter().map(|c| c[2]).collect();
        measure::compute(measure::Input {
            dims: self.spec.dims,
            profile: &self.profile,
            top,
            mean_diameter: self.mean_diameter,
            centres_z: &centres_z,
            moore: &moore,
            face: &face,
            walls: &walls,
        })
    }

    /// Measure the bed and hand it over as a [`PackResult`].
    pub fn finish(mut self) -> PackResult {
        let measures = self.measures();
        let particles = self
            .centres()
            .into_iter()
            .enumerate()
            .map(|(k, c)| {
                let sh = &self.cache.shapes[self.shape_of[k]];
                Particle {
                    id: k as u32 + 2,
                    phase: self.params.phase,
                    centre: c,
                    diameter: sh.diameter,
                    voxels: sh.volume,
                }
            })
            .collect();
        let bodies = self
            .cache
            .shapes
            .iter()
            .map(|s| {
                let mut v = Vec::with_capacity(s.volume as usize);
                s.for_each_voxel(|o| v.push(o));
                (v, s.hi[2])
            })
            .collect();
        let w = self.params.stop.window as usize;
        let last = &self.history[self.history.len().saturating_sub(w)..];
        let moving_fraction = if last.is_empty() || self.pos.is_empty() {
            0.0
        } else {
            last.iter().map(|h| h.2 as f64).sum::<f64>() / (last.len() * self.pos.len()) as f64
        };
        PackResult {
            particles,
            measures,
            classes: self.classes.clone(),
            iterations: self.t,
            stop_reason: self.stop.unwrap_or(StopReason::IterationCap),
            moves: self.moves,
            moving_fraction,
            pair_entries: self.cache.computed,
            dims: self.spec.dims,
            resolution_um: self.spec.resolution_um,
            phase: self.params.phase,
            bodies,
            refs: self
                .pos
                .iter()
                .copied()
                .zip(self.shape_of.iter().copied())
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grain::Digitisation;
    use crate::pack::GrainClass;

    /// The crew runs every call at once (each waits for the others), hands a helper's
    /// panic, with its message, to the caller, and works on after it.
    #[test]
    fn crew_runs_every_worker_at_once_and_reports_a_panic() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        let crew = Crew::new(2).unwrap();
        for round in 0..200 {
            // Every worker waits for the others: this returns only if all three run at
            // once.
            let arrived = AtomicUsize::new(0);
            let sum = AtomicUsize::new(0);
            crew.run(&|w| {
                arrived.fetch_add(1, Ordering::AcqRel);
                while arrived.load(Ordering::Acquire) < 3 {
                    std::thread::yield_now();
                }
                sum.fetch_add(w + round, Ordering::Relaxed);
            });
            assert_eq!(sum.load(Ordering::Relaxed), 3 + 3 * round);
        }
        let hit = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            crew.run(&|w| assert!(w != 2, "worker 2 fails"));
        }));
        let message = hit.expect_err("a helper's panic reaches the caller");
        assert_eq!(
            message.downcast_ref::<&str>().copied(),
            Some("worker 2 fails")
        );
        // The crew still works after it, and dropping it ends its threads.
        let ran = AtomicUsize::new(0);
        crew.run(&|_| {
            ran.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(ran.load(Ordering::Relaxed), 3);
        drop(crew);
    }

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

    /// A bed of paper-rule grains at 1 um/voxel: (size, count) per class.
    fn paper_spec(dims: [usize; 3], classes: &[(u32, usize)]) -> BedSpec {
        BedSpec {
            dims,
            resolution_um: 1.0,
            digitisation: Digitisation::Paper,
            classes: classes
                .iter()
                .map(|&(size, count)| GrainClass { size, count })
                .collect(),
        }
    }

    /// The neighbour lists stay symmetric through rebuilds, periodic images included (a
    /// box narrow enough that a grain meets two images of another), and every entry's
    /// key appears once; on one worker and on two, whose rebuilds come after the moves
    /// (with debug assertions, as `cargo test` runs: without them `PAR_MIN` puts beds
    /// this small on one worker).
    #[test]
    fn neighbour_lists_stay_symmetric() {
        let spec = paper_spec([14, 14, 60], &[(4, 6), (2, 20), (1, 30)]);
        for threads in [1, 2] {
            let params = PackParams {
                seed: 3,
                threads,
                ..Default::default()
            };
            let mut bed = Bed::from_rsa(&params, &spec).unwrap();
            let (mut rebuilds, mut multi) = (0usize, false);
            for _ in 0..400 {
                let before: Vec<[i32; 3]> = bed.anchor.clone();
                bed.step();
                rebuilds += before
                    .iter()
                    .zip(&bed.anchor)
                    .filter(|(a, b)| a != b)
                    .count();
                for (i, list) in bed.nbrs.iter().enumerate() {
                    let mut keys: Vec<u128> = list.iter().map(Nb::key).collect();
                    keys.sort_unstable();
                    let n = keys.len();
                    keys.dedup();
                    assert_eq!(keys.len(), n, "list of {i} holds a key twice");
                    for nb in list {
                        let back = nb.back(i, bed.shape_of[i], NO_REV).key();
                        let count = bed.nbrs[nb.j as usize]
                            .iter()
                            .filter(|e| e.key() == back)
                            .count();
                        assert_eq!(count, 1, "{i} lists {} but not back", nb.j);
                        multi |= list.iter().filter(|e| e.j == nb.j).count() > 1;
                    }
                }
            }
            assert!(rebuilds > 100, "{rebuilds} rebuilds");
            assert!(multi, "no grain listed another at two periodic shifts");
        }
    }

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

    /// A bed whose history has a flat bulk phi and a deep phi still rising by 1 % per
    /// window: the bulk rule stops it, the deep rule does not until the deep phi is flat.
    #[test]
    fn stop_rule_watches_the_window_it_is_given() {
        let spec = paper_spec([20, 20, 40], &[]);
        let history = |deep_step: f64| -> Vec<(f64, f64, usize, f64)> {
            (0..20)
                .map(|k| (0.6, 10.0, 1, 0.55 + deep_step * (k / 10) as f64))
                .collect()
        };
        for (measure, deep_step, settled) in [
            (StopMeasure::Bulk, 0.0055, true),
            (StopMeasure::Deep, 0.0055, false),
            (StopMeasure::Deep, 0.0, true),
        ] {
            let mut params = PackParams::default();
            params.stop.window = 10;
            params.stop.measure = measure;
            let mut bed = Bed::from_grains(&params, &spec, &[(2, [5, 5, 10])]).unwrap();
            bed.history = history(deep_step);
            let got = bed.check_stop();
            assert_eq!(
                got == Some(StopReason::Settled),
                settled,
                "{measure:?}, deep step {deep_step}: {got:?}"
            );
        }
    }
}
