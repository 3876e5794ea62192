//! Building a bed (RSA cloud, given grains, a checkpoint) and the state between two
//! iterations that a checkpoint holds.

use super::crew::Crew;
use super::horizons::ISO_GAP_MAX;
use super::kernel::{force_factor, touch_bounds, FORCE_FACTORS};
use super::neighbours::{LIST_GAP, SWEEP_LIST_GAP};
use super::slabs::Pace;
use super::{Bed, Diag};
use crate::engine::cache::PairCache;
use crate::engine::checkpoint::{self, Checkpoint};
use crate::engine::grid::{Grid, Lists};
use crate::engine::random::Noise;
use crate::engine::shape::{Shape, REST_BIT};
use crate::engine::{BedSpec, BodyClass, ClassCount, GrainClass, Mode, PackParams};
use crate::error::{Error, Result};
use rand::Rng as _;

impl Bed {
    /// Check the box against the grains and place them by RSA, largest first, in the
    /// whole box (the paper's initial state). In `rsa` mode a class that cannot be
    /// placed ends the placement (saturation); in the other modes it is an error.
    ///
    /// ```
    /// use cempack::engine::{Bed, BedSpec, GrainClass, PackParams};
    /// let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0,
    ///     digitisation: cempack::grain::Digitisation::Paper,
    ///     classes: vec![GrainClass { size: 3, count: 10 }] };
    /// let bed = Bed::from_rsa(&PackParams::default(), &spec).unwrap();
    /// assert_eq!(bed.len(), 10);
    /// ```
    pub fn from_rsa(params: &PackParams, spec: &BedSpec) -> Result<Bed> {
        Bed::from_rsa_with_bodies(params, spec, &[])
    }

    /// [`Bed::from_rsa`] with grains of given bodies beside the sphere classes of
    /// `spec` (see [`crate::engine::run_with_bodies`]): every grain placed by RSA without
    /// overlap (exact pair tests of the bodies).
    ///
    /// ```
    /// use std::sync::Arc;
    /// use cempack::engine::{Bed, BedSpec, BodyClass, GrainClass, PackParams};
    /// use cempack::shape::{Ellipsoid, Rotation};
    /// let body = Arc::new(Ellipsoid { axes: [3.0, 2.0, 1.0] }.body(1.0, &Rotation::identity()));
    /// let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0,
    ///     digitisation: cempack::grain::Digitisation::Paper,
    ///     classes: vec![GrainClass { size: 2, count: 5 }] };
    /// let bodies = [BodyClass { body, diameter: 4, count: 8 }];
    /// let bed = Bed::from_rsa_with_bodies(&PackParams::default(), &spec, &bodies).unwrap();
    /// assert_eq!(bed.len(), 13);
    /// ```
    pub fn from_rsa_with_bodies(
        params: &PackParams,
        spec: &BedSpec,
        bodies: &[BodyClass],
    ) -> Result<Bed> {
        let (mut bed, counts) = Bed::empty(params, spec, bodies)?;
        bed.place_rsa(&counts)?;
        bed.ready();
        Ok(bed)
    }

    /// A bed with grains at given reference voxels (x and y are wrapped into the box);
    /// `spec.classes` is ignored. Fails when a grain crosses a wall or two overlap.
    ///
    /// ```
    /// use cempack::engine::{Bed, BedSpec, PackParams};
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
                None => spec.classes.push(GrainClass { size, count: 1 }),
            }
        }
        let (mut bed, counts) = Bed::empty(params, &spec, &[])?;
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
    /// use cempack::engine::{Bed, BedSpec, GrainClass, PackParams};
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
            engine: crate::engine::engine_id(),
            fingerprint: checkpoint::fingerprint_with_bodies(
                &self.params,
                &self.spec,
                &self.bodies,
            ),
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
    /// use cempack::engine::{Bed, BedSpec, GrainClass, PackParams};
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
        Bed::restore_with_bodies(params, spec, &[], ck)
    }

    /// [`Bed::restore`] for a bed made by [`Bed::from_rsa_with_bodies`] (the same body
    /// classes are given again: the checkpoint's fingerprint covers them).
    ///
    /// ```
    /// use std::sync::Arc;
    /// use cempack::engine::{Bed, BedSpec, BodyClass, PackParams};
    /// use cempack::shape::{Ellipsoid, Rotation};
    /// let body = Arc::new(Ellipsoid { axes: [3.0, 2.0, 1.0] }.body(1.0, &Rotation::identity()));
    /// let spec = BedSpec { dims: [20, 20, 40], resolution_um: 1.0,
    ///     digitisation: cempack::grain::Digitisation::Paper, classes: vec![] };
    /// let bodies = [BodyClass { body, diameter: 4, count: 8 }];
    /// let params = PackParams::default();
    /// let mut bed = Bed::from_rsa_with_bodies(&params, &spec, &bodies).unwrap();
    /// bed.step();
    /// let ck = bed.checkpoint(0.0);
    /// let mut again = Bed::restore_with_bodies(&params, &spec, &bodies, &ck).unwrap();
    /// bed.step();
    /// again.step();
    /// assert_eq!(bed.centres(), again.centres());
    /// assert!(Bed::restore(&params, &spec, &ck).is_err());
    /// ```
    pub fn restore_with_bodies(
        params: &PackParams,
        spec: &BedSpec,
        bodies: &[BodyClass],
        ck: &Checkpoint,
    ) -> Result<Bed> {
        let bad = |m: String| Error::invalid("checkpoint", m);
        let engine = crate::engine::engine_id();
        if ck.engine != engine {
            return Err(bad(format!(
                "written by {}, this build is {engine}",
                ck.engine
            )));
        }
        if ck.fingerprint != checkpoint::fingerprint_with_bodies(params, spec, bodies) {
            return Err(bad(
                "of another run (its parameters or bed differ from these)".into(),
            ));
        }
        let (mut bed, counts) = Bed::empty(params, spec, bodies)?;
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

    fn empty(
        params: &PackParams,
        spec: &BedSpec,
        bodies: &[BodyClass],
    ) -> Result<(Bed, Vec<usize>)> {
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
        add_body_classes(&mut classes, bodies)?;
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
            bodies: bodies.to_vec(),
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
            diag: Diag::default(),
        };
        bed.touch = touch;
        bed.workers = match params.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            k => k,
        };
        if bed.workers > 1 {
            bed.list_gap = SWEEP_LIST_GAP;
            bed.crew = Some(Crew::new(bed.workers)?);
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
                            .is_none_or(|e| e.mask & REST_BIT == 0)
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
                let [x, y, z] = self.dims;
                return Err(Error::invalid(
                    "size",
                    format!(
                        "the bed's RSA start placed {placed} of {count} grains of diameter {} voxels in {x}x{y}x{z} (solid fraction {:.4}) and found no room for the next after {} tries; give a taller box (a larger LZ in --size, or LXxLY alone to size it from the grains) or fewer grains",
                        sh.diameter,
                        solid as f64 / total as f64,
                        self.params.rsa_tries
                    ),
                ));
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
}

/// The shape of body class `k`, checked.
pub(in crate::engine) fn body_shape(k: usize, c: &BodyClass) -> Result<Shape> {
    if c.diameter == 0 {
        return Err(Error::invalid(
            "bodies",
            format!("body class {k}: the nominal diameter must be at least 1 voxel"),
        ));
    }
    Shape::from_body(c.body.clone(), c.diameter).ok_or_else(|| {
        Error::invalid(
            "bodies",
            format!(
                "body class {k}: the body has no voxel, or one more than {} voxels from its centre",
                crate::engine::shape::MAX_BODY_EXT
            ),
        )
    })
}

/// Append the shapes of the body classes to `classes` (one shape per distinct body and
/// diameter, counts summed), checking them.
fn add_body_classes(classes: &mut Vec<(Shape, usize)>, bodies: &[BodyClass]) -> Result<()> {
    for (k, c) in bodies.iter().enumerate() {
        if c.count == 0 {
            continue;
        }
        let sh = body_shape(k, c)?;
        match classes.iter_mut().find(|(s, _)| s.same(&sh)) {
            Some(e) => e.1 += c.count,
            None => classes.push((sh, c.count)),
        }
    }
    if !bodies.is_empty() && classes.len() > crate::engine::cache::MAX_SHAPES {
        return Err(Error::invalid(
            "classes",
            format!(
                "{} distinct grain shapes; at most {} are supported (bound the orientations per shape)",
                classes.len(),
                crate::engine::cache::MAX_SHAPES
            ),
        ));
    }
    Ok(())
}
