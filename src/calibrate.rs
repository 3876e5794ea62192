//! Calibration tables: the bulk packing fraction the engine reaches at each friction
//! coefficient, for one PSD, resolution and box, and the monotone lookup from a target
//! packing fraction back to `cof`. Specification: `formats/calibration.md`.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Version of the table layout.
pub const SCHEMA_VERSION: u32 = 1;

/// What a table was made with that decides whether it still holds: the engine's
/// result revision ([`crate::pack::ENGINE_REVISION`]); the digitisation rule is checked
/// beside it. A new cempack release whose engine gives the same beds keeps its tables.
///
/// ```
/// assert_eq!(cempack::calibrate::engine_id(), format!("cempack-engine r{}", cempack::pack::ENGINE_REVISION));
/// ```
pub fn engine_id() -> String {
    format!("cempack-engine r{}", crate::pack::ENGINE_REVISION)
}

/// One friction coefficient of a calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationPoint {
    /// The friction coefficient.
    pub cof: f64,
    /// Seeds run.
    pub seeds: Vec<u64>,
    /// Bulk packing fraction of each seed.
    pub packing_fraction: Vec<f64>,
    /// Their mean.
    pub packing_fraction_mean: f64,
    /// Their sample standard deviation (0 for one seed).
    pub packing_fraction_std: f64,
    /// Mean coordination (the paper's Moore rule) over the seeds.
    pub coordination_mean: f64,
    /// Iterations of each run, and why each stopped.
    pub iterations: Vec<u64>,
    /// Stop reasons.
    pub stop_reasons: Vec<String>,
}

/// A calibration table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationTable {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// [`engine_id`] of the engine that made it.
    pub engine: String,
    /// Digitisation rule (`paper` or `genmic`).
    pub digitisation: String,
    /// Micrometres per voxel.
    pub resolution_um: f64,
    /// What the grains were (PSD name or file, or the mono size).
    pub grains: String,
    /// Every option of the packing runs (the `cempack pack` arguments).
    pub pack_options: Vec<String>,
    /// Points in ascending `cof`.
    pub points: Vec<CalibrationPoint>,
}

/// Mean and sample standard deviation.
fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n.max(1.0);
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, var.sqrt())
}

impl CalibrationPoint {
    /// A point from the runs of one `cof`: `(seed, packing fraction, coordination,
    /// iterations, stop reason)` each.
    ///
    /// ```
    /// let p = cempack::calibrate::CalibrationPoint::from_runs(0.7, &[(1, 0.55, 5.0, 100, "settled".into()), (2, 0.57, 5.2, 90, "settled".into())]);
    /// assert!((p.packing_fraction_mean - 0.56).abs() < 1e-12);
    /// ```
    pub fn from_runs(cof: f64, runs: &[(u64, f64, f64, u64, String)]) -> Self {
        let phis: Vec<f64> = runs.iter().map(|r| r.1).collect();
        let (m, s) = mean_std(&phis);
        CalibrationPoint {
            cof,
            seeds: runs.iter().map(|r| r.0).collect(),
            packing_fraction: phis,
            packing_fraction_mean: m,
            packing_fraction_std: s,
            coordination_mean: mean_std(&runs.iter().map(|r| r.2).collect::<Vec<_>>()).0,
            iterations: runs.iter().map(|r| r.3).collect(),
            stop_reasons: runs.iter().map(|r| r.4.clone()).collect(),
        }
    }
}

impl CalibrationTable {
    /// Refuse a table made by another engine or for another digitisation rule.
    ///
    /// ```
    /// # let mut t = cempack::calibrate::CalibrationTable { schema_version: 1, engine: cempack::calibrate::engine_id(), digitisation: "paper".into(), resolution_um: 1.0, grains: "r4".into(), pack_options: vec![], points: vec![] };
    /// assert!(t.check_current("paper").is_ok());
    /// t.engine = "cempack-engine r0".into();
    /// assert!(t.check_current("paper").unwrap_err().to_string().contains("stale"));
    /// ```
    pub fn check_current(&self, digitisation: &str) -> Result<()> {
        if self.schema_version != SCHEMA_VERSION {
            return Err(Error::invalid(
                "calibration",
                format!(
                    "table schema {} is not {SCHEMA_VERSION}",
                    self.schema_version
                ),
            ));
        }
        if self.engine != engine_id() {
            return Err(Error::invalid(
                "calibration",
                format!(
                    "the table is stale: made by `{}`, this is `{}`; run `cempack calibrate` again",
                    self.engine,
                    engine_id()
                ),
            ));
        }
        if self.digitisation != digitisation {
            return Err(Error::invalid(
                "calibration",
                format!(
                    "the table is for the `{}` digitisation, not `{digitisation}`",
                    self.digitisation
                ),
            ));
        }
        Ok(())
    }

    /// The range of packing fractions the table spans: (loosest, densest).
    ///
    /// ```
    /// # let p = |c: f64, f: f64| cempack::calibrate::CalibrationPoint::from_runs(c, &[(1, f, 6.0, 1, String::new())]);
    /// # let t = cempack::calibrate::CalibrationTable { schema_version: 1, engine: String::new(), digitisation: String::new(), resolution_um: 1.0, grains: String::new(), pack_options: vec![], points: vec![p(0.0, 0.62), p(1.0, 0.52)] };
    /// assert_eq!(t.range(), (0.52, 0.62));
    /// ```
    pub fn range(&self) -> (f64, f64) {
        let v: Vec<f64> = self
            .points
            .iter()
            .map(|p| p.packing_fraction_mean)
            .collect();
        (
            v.iter().copied().fold(f64::INFINITY, f64::min),
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    }

    /// The friction coefficient that gives packing fraction `phi`, by linear
    /// interpolation between the two points that bracket it. The table must fall
    /// strictly with `cof`; a target outside the calibrated range is an error that says
    /// what is reachable.
    ///
    /// ```
    /// # let p = |c: f64, f: f64| cempack::calibrate::CalibrationPoint::from_runs(c, &[(1, f, 6.0, 1, String::new())]);
    /// # let t = cempack::calibrate::CalibrationTable { schema_version: 1, engine: String::new(), digitisation: String::new(), resolution_um: 1.0, grains: String::new(), pack_options: vec![], points: vec![p(0.0, 0.62), p(0.7, 0.55), p(1.0, 0.52)] };
    /// assert!((t.cof_for(0.585).unwrap() - 0.35).abs() < 1e-12);
    /// assert!(t.cof_for(0.64).unwrap_err().to_string().contains("densest"));
    /// ```
    pub fn cof_for(&self, phi: f64) -> Result<f64> {
        let pts = &self.points;
        if pts.len() < 2 {
            return Err(Error::invalid(
                "calibration",
                "the table needs at least two friction coefficients",
            ));
        }
        for w in pts.windows(2) {
            if !(w[1].cof > w[0].cof && w[1].packing_fraction_mean < w[0].packing_fraction_mean) {
                return Err(Error::invalid(
                    "calibration",
                    format!(
                        "the table is not monotone: phi {:.4} at cof {} and {:.4} at cof {}; run more seeds or a larger box",
                        w[0].packing_fraction_mean, w[0].cof, w[1].packing_fraction_mean, w[1].cof
                    ),
                ));
            }
        }
        let (lo, hi) = self.range();
        if phi > hi {
            return Err(Error::invalid(
                "target",
                format!("packing fraction {phi:.4} is denser than the densest calibrated packing ({hi:.4} at cof {}); reachable: {lo:.4} to {hi:.4}", pts[0].cof),
            ));
        }
        if phi < lo {
            return Err(Error::invalid(
                "target",
                format!("packing fraction {phi:.4} is looser than the loosest calibrated packing ({lo:.4}); reachable: {lo:.4} to {hi:.4}"),
            ));
        }
        let k = pts
            .windows(2)
            .position(|w| phi <= w[0].packing_fraction_mean && phi >= w[1].packing_fraction_mean)
            .unwrap_or(0);
        let (a, b) = (&pts[k], &pts[k + 1]);
        let t =
            (a.packing_fraction_mean - phi) / (a.packing_fraction_mean - b.packing_fraction_mean);
        Ok(a.cof + t * (b.cof - a.cof))
    }
}
