//! The stop rule, the run loop, and the measures of a bed.

use super::{Bed, INTERACT_GAP};
use crate::engine::grid::Lists;
use crate::engine::measure::{self, Measures};
use crate::engine::shape::FACE_BITS;
use crate::engine::{Mode, PackResult, StopMeasure, StopReason};
use crate::particle::Particle;
use crate::progress::Progress;

impl Bed {
    /// Bulk phi by the window rule, the mean reference height and the deep phi, from
    /// the running z-profile.
    pub(super) fn quick_measures(&mut self) -> (f64, f64, f64) {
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
    /// use cempack::engine::{Bed, BedSpec, GrainClass, PackParams};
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
            if st.iteration.is_multiple_of(10) || st.iteration == 1 {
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
    /// use cempack::engine::{Bed, BedSpec, PackParams};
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
            shape_bodies: self.cache.shapes.iter().map(|s| s.body.clone()).collect(),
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
    use crate::engine::bed::paper_spec;
    use crate::engine::PackParams;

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
