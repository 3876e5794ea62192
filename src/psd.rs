//! Particle-size distributions and their conversion to voxel size classes.
//!
//! A [`Psd`] is a list of diameters (um) with the **volume** (= mass, for one phase)
//! fraction at each, summing to 1. It comes from a model ([`PsdModel`]: mono-sized,
//! log-normal, Rosin-Rammler) or a measured table ([`crate::io::psd_table`]).
//!
//! [`Psd::classes`] turns it into integer voxel classes for a digitisation rule and a
//! resolution: each diameter is rounded to the nearest class the rule can draw (any
//! integer diameter for `genmic`, even diameters 2r for `paper`), fractions are summed,
//! and what rounds below the smallest drawable grain becomes one-voxel fines.
//! [`plan_counts`] then gives the particle count per class from the digitised voxel
//! counts, carrying the voxel deficit down to smaller classes as genmic does.

use crate::error::{Error, Result};
use crate::grain::{Digitisation, GrainLibrary};
use serde::{Deserialize, Serialize};

/// A normalised size distribution: diameters in um, volume fractions summing to 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Psd {
    /// `(diameter_um, volume_fraction)` points, ascending in diameter.
    pub points: Vec<(f64, f64)>,
}

/// The name of a parametric PSD model (`--psd-model`, the `psd-model` key).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum PsdModelName {
    /// All particles of one diameter (--diameter-um).
    Mono,
    /// Log-normal by volume (--median-um, --sigma).
    Lognormal,
    /// Rosin-Rammler / Weibull by volume (--x0-um, --n).
    RosinRammler,
}

/// A parametric PSD. All parameters in um; every model is a distribution of the
/// volume (mass) of particles over their diameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum PsdModel {
    /// Every particle has diameter `diameter_um`.
    Mono {
        /// Diameter in um.
        diameter_um: f64,
    },
    /// ln(D) normal with median `median_um` and standard deviation `sigma`.
    LogNormal {
        /// Median diameter (by volume) in um.
        median_um: f64,
        /// Standard deviation of ln(D).
        sigma: f64,
    },
    /// Rosin-Rammler (Weibull): cumulative volume passing 1 - exp(-(D/x0)^n).
    RosinRammler {
        /// Characteristic diameter in um (63.2 % passing).
        x0_um: f64,
        /// Spread (uniformity) exponent.
        n: f64,
    },
}

fn erf(x: f64) -> f64 {
    // Abramowitz & Stegun 7.1.26 is too coarse for bookkeeping; use a series/continued
    // fraction via erfc of high accuracy (W. J. Cody's rational approximation would be
    // overkill here): |error| < 1.2e-7 (Numerical Recipes erfcc).
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        1.0 - r
    } else {
        r - 1.0
    }
}

impl PsdModel {
    /// Check the parameters.
    ///
    /// ```
    /// assert!(cempack::psd::PsdModel::Mono { diameter_um: -1.0 }.validate().is_err());
    /// ```
    pub fn validate(&self) -> Result<()> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(
                    name,
                    format!("{v} must be a positive number"),
                ))
            }
        };
        match *self {
            PsdModel::Mono { diameter_um } => pos("diameter-um", diameter_um),
            PsdModel::LogNormal { median_um, sigma } => {
                pos("median-um", median_um)?;
                pos("sigma", sigma)
            }
            PsdModel::RosinRammler { x0_um, n } => {
                pos("x0-um", x0_um)?;
                pos("n", n)
            }
        }
    }

    /// Cumulative volume fraction passing diameter `d_um`.
    ///
    /// ```
    /// let m = cempack::psd::PsdModel::RosinRammler { x0_um: 10.0, n: 1.0 };
    /// assert!((m.cdf(10.0) - (1.0 - (-1.0f64).exp())).abs() < 1e-12);
    /// ```
    pub fn cdf(&self, d_um: f64) -> f64 {
        if d_um <= 0.0 {
            return 0.0;
        }
        match *self {
            PsdModel::Mono { diameter_um } => {
                if d_um >= diameter_um {
                    1.0
                } else {
                    0.0
                }
            }
            PsdModel::LogNormal { median_um, sigma } => {
                0.5 * (1.0 + erf((d_um / median_um).ln() / (sigma * std::f64::consts::SQRT_2)))
            }
            PsdModel::RosinRammler { x0_um, n } => 1.0 - (-(d_um / x0_um).powf(n)).exp(),
        }
    }

    /// Discretise at `step_um` (use the voxel size): one point per step, up to the
    /// diameter passing `1 - 1e-6` of the volume (or `max_um`, whichever is smaller);
    /// the tail beyond is folded into the last point so no volume is lost.
    ///
    /// ```
    /// let p = cempack::psd::PsdModel::LogNormal { median_um: 10.0, sigma: 0.5 }.to_psd(1.0, 200.0).unwrap();
    /// let total: f64 = p.points.iter().map(|x| x.1).sum();
    /// assert!((total - 1.0).abs() < 1e-12);
    /// ```
    pub fn to_psd(&self, step_um: f64, max_um: f64) -> Result<Psd> {
        self.validate()?;
        if let PsdModel::Mono { diameter_um } = *self {
            return Ok(Psd {
                points: vec![(diameter_um, 1.0)],
            });
        }
        let mut hi = step_um;
        while self.cdf(hi) < 1.0 - 1e-6 && hi < max_um {
            hi += step_um;
        }
        let mut points = Vec::new();
        let mut prev = 0.0;
        let mut k = 1.0;
        loop {
            let upper = (k + 0.5) * step_um;
            let last = upper >= hi;
            let c = if last { 1.0 } else { self.cdf(upper) };
            if c - prev > 0.0 {
                points.push((k * step_um, c - prev));
            }
            prev = c;
            if last {
                break;
            }
            k += 1.0;
        }
        Psd::new(points)
    }
}

impl Psd {
    /// Normalise `(diameter_um, fraction)` points; errors on negative, NaN or zero-sum input.
    ///
    /// ```
    /// let p = cempack::psd::Psd::new(vec![(2.0, 1.0), (1.0, 3.0)]).unwrap();
    /// assert_eq!(p.points, vec![(1.0, 0.75), (2.0, 0.25)]);
    /// assert!(cempack::psd::Psd::new(vec![(1.0, 0.0)]).is_err());
    /// let huge = cempack::psd::Psd::new(vec![(1.0, 1e308), (2.0, 1e308)]).unwrap();
    /// assert_eq!(huge.points, vec![(1.0, 0.5), (2.0, 0.5)]);
    /// ```
    pub fn new(mut points: Vec<(f64, f64)>) -> Result<Self> {
        for &(d, f) in &points {
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::invalid(
                    "psd",
                    format!("diameter {d} um must be a positive number"),
                ));
            }
            if !(f.is_finite() && f >= 0.0) {
                return Err(Error::invalid(
                    "psd",
                    format!("fraction {f} at {d} um must be non-negative"),
                ));
            }
        }
        // Scaled by the largest first, so that huge fractions (1e308) cannot sum to
        // infinity: only the proportions matter.
        let top = points.iter().map(|p| p.1).fold(0.0f64, f64::max);
        if top <= 0.0 {
            return Err(Error::invalid("psd", "the fractions sum to zero"));
        }
        let total: f64 = points.iter().map(|p| p.1 / top).sum();
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        for p in &mut points {
            p.1 = p.1 / top / total;
        }
        Ok(Psd { points })
    }

    /// Fold the volume of every point above `max_um` into a point at `max_um`; returns
    /// the PSD and the fraction that was moved.
    ///
    /// ```
    /// let p = cempack::psd::Psd::new(vec![(1.0, 0.5), (10.0, 0.3), (50.0, 0.2)]).unwrap();
    /// let (q, moved) = p.truncated(20.0);
    /// assert_eq!(q.points, vec![(1.0, 0.5), (10.0, 0.3), (20.0, 0.2)]);
    /// assert_eq!(moved, 0.2);
    /// ```
    pub fn truncated(&self, max_um: f64) -> (Psd, f64) {
        let moved: f64 = self
            .points
            .iter()
            .filter(|p| p.0 > max_um)
            .map(|p| p.1)
            .sum();
        let mut points: Vec<(f64, f64)> = self
            .points
            .iter()
            .copied()
            .filter(|p| p.0 <= max_um)
            .collect();
        if moved > 0.0 {
            match points.iter_mut().find(|p| p.0 == max_um) {
                Some(p) => p.1 += moved,
                None => points.push((max_um, moved)),
            }
        }
        (Psd { points }, moved)
    }

    /// Volume-weighted median diameter in um.
    ///
    /// ```
    /// let p = cempack::psd::Psd::new(vec![(1.0, 0.2), (5.0, 0.5), (9.0, 0.3)]).unwrap();
    /// assert_eq!(p.median_um(), 5.0);
    /// ```
    pub fn median_um(&self) -> f64 {
        let mut c = 0.0;
        for &(d, f) in &self.points {
            c += f;
            if c >= 0.5 {
                return d;
            }
        }
        self.points.last().map(|p| p.0).unwrap_or(0.0)
    }

    /// Volume fraction per voxel class for `rule` at `resolution_um`, largest first.
    /// The class of diameter 1 holds the one-voxel fines.
    ///
    /// ```
    /// use cempack::grain::Digitisation;
    /// let p = cempack::psd::Psd::new(vec![(0.4, 0.1), (3.2, 0.4), (9.0, 0.5)]).unwrap();
    /// let c = p.classes(Digitisation::Genmic, 1.0);
    /// assert_eq!(c, vec![(9, 0.5), (3, 0.4), (1, 0.1)]);
    /// ```
    pub fn classes(&self, rule: Digitisation, resolution_um: f64) -> Vec<(u32, f64)> {
        let mut out: Vec<(u32, f64)> = Vec::new();
        for &(d_um, f) in &self.points {
            // Capped so that the voxel classes stay integers (a grain this size never fits
            // a box; the plan refuses it by name).
            let d = (d_um / resolution_um).min(1e7);
            let class = match rule {
                Digitisation::Genmic => d.round().max(1.0) as u32,
                Digitisation::Paper => {
                    let r = (d / 2.0).round();
                    if r < 1.0 {
                        1
                    } else {
                        // Saturating: a diameter past u32::MAX voxels is refused later
                        // against the box, never wrapped here.
                        2 * (r.min((u32::MAX / 2) as f64) as u32)
                    }
                }
            };
            match out.iter_mut().find(|c| c.0 == class) {
                Some(c) => c.1 += f,
                None => out.push((class, f)),
            }
        }
        out.retain(|c| c.1 > 0.0);
        out.sort_by_key(|c| std::cmp::Reverse(c.0));
        out
    }
}

/// One voxel size class with its particle count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassPlan {
    /// Nominal diameter in voxels (1 = one-voxel fines).
    pub diameter: u32,
    /// Shape size parameter (radius for `paper`, diameter for `genmic`; 0 for fines).
    pub size: u32,
    /// Voxels of one digitised particle.
    pub voxels_each: u32,
    /// Particles to place.
    pub count: usize,
    /// Requested volume fraction of this phase's solids.
    pub requested_fraction: f64,
    /// What the counts deliver: `count * voxels_each / target_voxels`.
    pub achieved_fraction: f64,
}

/// Particle counts per class for `target_voxels` of one phase.
///
/// Classes are taken largest first; the ideal count `(target * fraction + carry) /
/// voxels_each` is rounded and the voxel deficit (or surplus) carried to the next
/// smaller class, no class taking more grains than the voxels still unplanned hold; the
/// one-voxel fines take whatever is left, so the total matches `target_voxels` exactly.
///
/// ```
/// use cempack::grain::{Digitisation, GrainLibrary};
/// let lib = GrainLibrary::new();
/// let plan = cempack::psd::plan_counts(&[(3, 0.5), (1, 0.5)], Digitisation::Genmic, 1000, &lib);
/// assert_eq!(plan[0].count, 26); // 500 / 19 = 26.3
/// assert_eq!(plan[1].count, 1000 - 26 * 19);
/// // A small phase: the carry never rounds up past the target.
/// let plan = cempack::psd::plan_counts(&[(9, 0.6), (7, 0.3), (1, 0.1)], Digitisation::Genmic, 150, &lib);
/// assert_eq!(plan.iter().map(|c| c.count * c.voxels_each as usize).sum::<usize>(), 150);
/// ```
pub fn plan_counts(
    classes: &[(u32, f64)],
    rule: Digitisation,
    target_voxels: u64,
    lib: &GrainLibrary,
) -> Vec<ClassPlan> {
    let mut plans = Vec::new();
    let mut carry = 0.0f64;
    let mut used: i64 = 0;
    let mut fines_fraction = 0.0;
    for &(d, f) in classes {
        match rule.size_for_diameter(d) {
            Some(size) => {
                let v = lib.volume(rule, size) as u32;
                let want = target_voxels as f64 * f + carry;
                // Never past the phase's target: a small phase whose carry rounds up to
                // one more grain than it has voxels left would overshoot for good, as the
                // smaller classes cannot give voxels back.
                let left = (target_voxels as i64 - used).max(0) as usize / v as usize;
                let n = ((want / v as f64).round().max(0.0) as usize).min(left);
                carry = want - (n as f64) * v as f64;
                used += n as i64 * v as i64;
                plans.push(ClassPlan {
                    diameter: d,
                    size,
                    voxels_each: v,
                    count: n,
                    requested_fraction: f,
                    achieved_fraction: 0.0,
                });
            }
            None => fines_fraction += f,
        }
    }
    let fines = (target_voxels as i64 - used).max(0) as usize;
    if fines > 0 || fines_fraction > 0.0 {
        plans.push(ClassPlan {
            diameter: 1,
            size: 0,
            voxels_each: 1,
            count: fines,
            requested_fraction: fines_fraction,
            achieved_fraction: 0.0,
        });
    }
    for p in &mut plans {
        p.achieved_fraction = if target_voxels > 0 {
            (p.count as f64 * p.voxels_each as f64) / target_voxels as f64
        } else {
            0.0
        };
    }
    plans
}

/// Names of the measured PSDs built into the binary (from `fixtures/`).
pub const BUILTIN: &[&str] = &["cement140", "cement141", "cement152"];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_is_accurate() {
        assert!((erf(0.5) - 0.520_499_877_813_046_5).abs() < 2e-7);
        assert!((erf(-1.0) + 0.842_700_792_949_714_9).abs() < 2e-7);
    }

    /// Fuzz finding: a diameter past 2^32 voxels made `2 * r as u32` overflow; classes
    /// are capped at 10^7 voxels (a grain that size fits no box: the plan refuses it).
    #[test]
    fn huge_diameters_are_capped() {
        let p = Psd::new(vec![(1.8e19, 0.5), (3.0, 0.5)]).unwrap();
        let c = p.classes(Digitisation::Paper, 0.5);
        assert_eq!(c[0].0, 10_000_000);
        assert_eq!(p.classes(Digitisation::Genmic, 1.0)[0].0, 10_000_000);
    }

    /// Fractions whose sum would be infinite are read by their proportions, not
    /// normalised to zeros.
    #[test]
    fn fractions_summing_to_infinity_keep_their_proportions() {
        let p = Psd::new(vec![(1.0, 1e308), (2.0, 1e308), (3.0, 2e307)]).unwrap();
        let f: Vec<f64> = p.points.iter().map(|q| q.1).collect();
        assert!(
            (f[0] - 1.0 / 2.2).abs() < 1e-12 && (f[2] - 0.2 / 2.2).abs() < 1e-12,
            "{f:?}"
        );
    }

    #[test]
    fn paper_classes_are_even() {
        let p = Psd::new(vec![(0.8, 0.1), (3.0, 0.3), (18.0, 0.6)]).unwrap();
        let c = p.classes(Digitisation::Paper, 1.0);
        assert_eq!(c, vec![(18, 0.6), (4, 0.3), (1, 0.1)]);
    }

    #[test]
    fn plan_is_exact() {
        let lib = GrainLibrary::new();
        let p = PsdModel::RosinRammler {
            x0_um: 12.0,
            n: 1.0,
        }
        .to_psd(1.0, 100.0)
        .unwrap();
        let classes = p.classes(Digitisation::Genmic, 1.0);
        let plan = plan_counts(&classes, Digitisation::Genmic, 400_000, &lib);
        let total: u64 = plan
            .iter()
            .map(|c| c.count as u64 * c.voxels_each as u64)
            .sum();
        assert_eq!(total, 400_000);
    }
}
