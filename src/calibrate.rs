//! Calibration tables: the bulk packing fraction the engine reaches at each friction
//! coefficient, for one PSD, resolution and box, and the monotone lookup from a target
//! packing fraction back to `cof`. Specification: `formats/calibration.md`.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Version of the table layout: 2 records the engine settings as typed data
/// ([`EngineSettings`]); tables of schema 1 (option strings) are still read.
pub const SCHEMA_VERSION: u32 = 2;

/// The engine settings a table was made with: those that move the packing fraction
/// reached at a given `cof` (mode, C_E, s_v, gravity and its exponent, vibration, the
/// stop rule's window) and the stop rule's window length and cap.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct EngineSettings {
    /// Engine mode.
    pub mode: crate::engine::Mode,
    /// C_E (Eq. 5).
    pub ce: f64,
    /// s_v (Eq. 6).
    pub sv: f64,
    /// Dimensionless gravity on a grain of 18 voxels.
    pub gravity: f64,
    /// Gravity's size exponent.
    pub gravity_exponent: f64,
    /// Vibration as a fraction of gravity.
    pub vibration: f64,
    /// The window the stop rule watches.
    pub stop_on: crate::engine::StopMeasure,
    /// Iterations per stop-rule window.
    pub window: u64,
    /// Iteration cap.
    pub max_iterations: u64,
    /// The compression protocol of a table made in the periodic cell.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cell: Option<CellSettings>,
}

/// The compression protocol of the periodic cell ([`crate::engine::cell::CellParams`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct CellSettings {
    /// Iterations between two cut attempts.
    pub cut_every: u32,
    /// Failed cuts in a row on every axis that make the cell jammed.
    pub patience: u32,
    /// Solid fraction of the RSA start.
    pub start_fraction: f64,
}

/// The id of the periodic cell's results: the engine's revision and the cell's
/// ([`crate::engine::cell::CELL_REVISION`]).
///
/// ```
/// assert!(cempack::calibrate::cell_id().starts_with("cempack-cell r"));
/// ```
pub fn cell_id() -> String {
    format!(
        "cempack-cell r{} (engine r{})",
        crate::engine::cell::CELL_REVISION,
        crate::engine::ENGINE_REVISION
    )
}

impl EngineSettings {
    /// The settings of `params`.
    ///
    /// ```
    /// let s = cempack::calibrate::EngineSettings::of(&cempack::engine::PackParams::default());
    /// assert_eq!(s.sv, 3.0);
    /// ```
    pub fn of(params: &crate::engine::PackParams) -> Self {
        EngineSettings {
            mode: params.mode,
            ce: params.ce,
            sv: params.sv,
            gravity: params.gravity,
            gravity_exponent: params.gravity_exponent,
            vibration: params.vibration,
            stop_on: params.stop.measure,
            window: params.stop.window,
            max_iterations: params.stop.max_iterations,
            cell: None,
        }
    }

    /// The settings of a schema-1 table's option strings (`--sv=2` or `--sv 2`); an
    /// option it does not name is `cempack pack`'s default.
    fn from_options(options: &[String]) -> Result<Self> {
        let d = Self::of(&crate::engine::PackParams {
            stop: crate::engine::StopRule {
                max_iterations: 20_000,
                ..Default::default()
            },
            ..Default::default()
        });
        let num = |key: &str, default: f64| -> Result<f64> {
            match option_value(options, key) {
                None => Ok(default),
                Some(v) => v.parse().map_err(|_| {
                    Error::invalid(
                        "calibration",
                        format!("schema-1 option --{key}={v} is not a number"),
                    )
                }),
            }
        };
        let mode = match option_value(options, "mode") {
            None | Some("contact") => crate::engine::Mode::Contact,
            Some("gravity") => crate::engine::Mode::Gravity,
            Some("rsa") => crate::engine::Mode::Rsa,
            Some(other) => {
                return Err(Error::invalid(
                    "calibration",
                    format!("schema-1 option --mode={other} is unknown"),
                ))
            }
        };
        let stop_on = match option_value(options, "stop-on") {
            None | Some("bulk") => crate::engine::StopMeasure::Bulk,
            Some("deep") => crate::engine::StopMeasure::Deep,
            Some(other) => {
                return Err(Error::invalid(
                    "calibration",
                    format!("schema-1 option --stop-on={other} is unknown"),
                ))
            }
        };
        Ok(EngineSettings {
            mode,
            ce: num("ce", d.ce)?,
            sv: num("sv", d.sv)?,
            gravity: num("gravity", d.gravity)?,
            gravity_exponent: num("gravity-exponent", d.gravity_exponent)?,
            vibration: num("vibration", d.vibration)?,
            stop_on,
            window: num("window", d.window as f64)? as u64,
            max_iterations: num("max-iterations", d.max_iterations as f64)? as u64,
            cell: None,
        })
    }
}

/// Points below this mean packing fraction are left out of the lookups: no bed formed
/// (at high `cof` a cloud of large grains in a narrow box hangs on friction arches and
/// the "bulk" is the RSA cloud itself, e.g. 0.067 for cement140 at cof 3 on 100x100).
pub const MIN_BED_PACKING_FRACTION: f64 = 0.15;

pub use crate::engine::engine_id;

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
#[serde(try_from = "TableFile")]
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
    /// The engine settings of the runs.
    pub engine_settings: EngineSettings,
    /// Points in ascending `cof`.
    pub points: Vec<CalibrationPoint>,
    /// The packed grains as [`grains_key`] spells them: what `generate --method pack`
    /// matches a table by (absent in tables written by `cempack calibrate`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grains_key: Option<String>,
    /// The bed box of the runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dims: Option<[usize; 3]>,
    /// Smallest packed nominal diameter (voxels), for a PSD.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_diameter: Option<u32>,
    /// The packing protocol: `cell` for the periodic cell; absent for the paper's walled
    /// bed (every table before the cell).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub protocol: Option<String>,
}

/// A table as stored: schema 2, or schema 1 with the engine settings as option strings.
#[derive(Deserialize)]
struct TableFile {
    schema_version: u32,
    engine: String,
    digitisation: String,
    resolution_um: f64,
    grains: String,
    #[serde(default)]
    engine_settings: Option<EngineSettings>,
    #[serde(default)]
    pack_options: Option<Vec<String>>,
    points: Vec<CalibrationPoint>,
    #[serde(default)]
    grains_key: Option<String>,
    #[serde(default)]
    dims: Option<[usize; 3]>,
    #[serde(default)]
    min_diameter: Option<u32>,
    #[serde(default)]
    protocol: Option<String>,
}

impl TryFrom<TableFile> for CalibrationTable {
    type Error = Error;
    fn try_from(f: TableFile) -> Result<Self> {
        let engine_settings = match (f.schema_version, f.engine_settings, f.pack_options) {
            (2, Some(s), _) => s,
            (1, _, Some(options)) => EngineSettings::from_options(&options)?,
            (v, _, _) => {
                return Err(Error::invalid(
                    "calibration",
                    format!(
                    "table schema {v}: this cempack reads schema 2 (and 1, with `pack_options`)"
                ),
                ))
            }
        };
        Ok(CalibrationTable {
            schema_version: SCHEMA_VERSION,
            engine: f.engine,
            digitisation: f.digitisation,
            resolution_um: f.resolution_um,
            grains: f.grains,
            engine_settings,
            points: f.points,
            grains_key: f.grains_key,
            dims: f.dims,
            min_diameter: f.min_diameter,
            protocol: f.protocol,
        })
    }
}

/// The canonical spelling of a bed's grains: digitisation, resolution and every class's
/// size and share of the packed voxels (6 decimals). Two beds with the same key hold the
/// same grains in the same proportions, whatever their size.
///
/// ```
/// use cempack::engine::GrainClass;
/// use cempack::grain::Digitisation::Paper;
/// let a = cempack::calibrate::grains_key(Paper, 1.0, &[GrainClass { size: 9, count: 10 }]);
/// let b = cempack::calibrate::grains_key(Paper, 1.0, &[GrainClass { size: 9, count: 600 }]);
/// assert_eq!(a, b);
/// assert_eq!(a, "paper 1um 9:1.000000");
/// ```
pub fn grains_key(
    rule: crate::grain::Digitisation,
    resolution_um: f64,
    classes: &[crate::engine::GrainClass],
) -> String {
    let lib = crate::grain::GrainLibrary::new();
    let vox: Vec<(u32, f64)> = classes
        .iter()
        .filter(|c| c.count > 0)
        .map(|c| (c.size, c.count as f64 * lib.volume(rule, c.size) as f64))
        .collect();
    grains_key_of_shares(rule, resolution_um, &vox, 6)
}

/// The grains key from each class's shape size and volume share (normalised here),
/// shares written with `decimals` digits. `generate --method pack` keys its tables by the
/// PSD's requested shares to 4 decimals, which do not depend on the box or the counts.
///
/// ```
/// use cempack::grain::Digitisation::Genmic;
/// let k = cempack::calibrate::grains_key_of_shares(Genmic, 1.0, &[(9, 3.0), (5, 1.0)], 4);
/// assert_eq!(k, "genmic 1um 9:0.7500 5:0.2500");
/// ```
pub fn grains_key_of_shares(
    rule: crate::grain::Digitisation,
    resolution_um: f64,
    shares: &[(u32, f64)],
    decimals: usize,
) -> String {
    let total: f64 = shares.iter().map(|v| v.1).sum::<f64>();
    let total = if total > 0.0 { total } else { 1.0 };
    let mut key = format!("{} {}um", rule.name(), resolution_um);
    for &(s, v) in shares.iter().filter(|v| v.1 > 0.0) {
        key.push_str(&format!(" {s}:{:.decimals$}", v / total));
    }
    key
}

/// One run of a grid: cof, seed, bulk packing fraction, coordination, iterations, stop.
type GridRun = (f64, u64, f64, f64, u64, String);

/// Run the engine at every `cof` and seed on `spec` and build the table. `params` gives
/// everything but `cof` and `seed`; its `threads` is the budget: that many runs at a
/// time on a pool of their own, each on one engine thread (the runs are independent,
/// so the table is the same for any count).
///
/// ```no_run
/// use cempack::engine::{BedSpec, GrainClass, PackParams};
/// let spec = BedSpec { dims: [24, 24, 300], resolution_um: 1.0, digitisation: cempack::grain::Digitisation::Paper, classes: vec![GrainClass { size: 3, count: 120 }] };
/// let t = cempack::calibrate::run_grid(&PackParams::default(), &spec, &[0.0, 2.0], &[1], "radius 3").unwrap();
/// assert_eq!(t.points.len(), 2);
/// ```
pub fn run_grid(
    params: &crate::engine::PackParams,
    spec: &crate::engine::BedSpec,
    cofs: &[f64],
    seeds: &[u64],
    grains: &str,
) -> Result<CalibrationTable> {
    use rayon::prelude::*;
    let mut cofs = cofs.to_vec();
    cofs.sort_by(|a, b| a.total_cmp(b));
    cofs.dedup();
    let jobs: Vec<(f64, u64)> = cofs
        .iter()
        .flat_map(|&c| seeds.iter().map(move |&s| (c, s)))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(params.threads.max(1))
        .build()
        .map_err(|e| Error::invalid("threads", e.to_string()))?;
    let runs: Vec<Result<GridRun>> = pool.install(|| {
        jobs.par_iter()
            .map(|&(cof, seed)| {
                let mut p = params.clone();
                p.cof = cof;
                p.seed = seed;
                p.threads = 1;
                let r = crate::engine::run(&p, spec, &crate::progress::Silent)?;
                Ok((
                    cof,
                    seed,
                    r.measures.packing_fraction_bulk,
                    r.measures.coordination_mean,
                    r.iterations,
                    r.stop_reason.name().to_string(),
                ))
            })
            .collect()
    });
    let runs: Vec<_> = runs.into_iter().collect::<Result<_>>()?;
    let points = cofs
        .iter()
        .map(|&c| {
            let of: Vec<_> = runs
                .iter()
                .filter(|r| r.0 == c)
                .map(|r| (r.1, r.2, r.3, r.4, r.5.clone()))
                .collect();
            CalibrationPoint::from_runs(c, &of)
        })
        .collect();

    Ok(CalibrationTable {
        schema_version: SCHEMA_VERSION,
        engine: engine_id(),
        digitisation: spec.digitisation.name().into(),
        resolution_um: spec.resolution_um,
        grains: grains.into(),
        engine_settings: EngineSettings::of(params),
        points,
        grains_key: Some(grains_key(
            spec.digitisation,
            spec.resolution_um,
            &spec.classes,
        )),
        dims: Some(spec.dims),
        min_diameter: None,
        protocol: None,
    })
}

/// The built-in tables, embedded in the binary: `(name, JSON)`.
const BUILTIN: &[(&str, &str)] = &[
    ("mono-r9", include_str!("tables/mono-r9.json")),
    ("cement140", include_str!("tables/cement140.json")),
    ("cement141", include_str!("tables/cement141.json")),
    ("cement152", include_str!("tables/cement152.json")),
    ("cell-mono-r9", include_str!("tables/cell-mono-r9.json")),
    ("cell-cement140", include_str!("tables/cell-cement140.json")),
    ("cell-cement141", include_str!("tables/cell-cement141.json")),
    ("cell-cement152", include_str!("tables/cell-cement152.json")),
    (
        "cell-cement140-200",
        include_str!("tables/cell-cement140-200.json"),
    ),
];

/// The value of option `--key` in `options`, given as `--key=value` or `--key value`
/// (how schema-1 tables spell their engine settings).
///
/// ```
/// let o: Vec<String> = ["--radius", "4", "--sv=2"].iter().map(|s| s.to_string()).collect();
/// assert_eq!(cempack::calibrate::option_value(&o, "radius"), Some("4"));
/// assert_eq!(cempack::calibrate::option_value(&o, "sv"), Some("2"));
/// assert_eq!(cempack::calibrate::option_value(&o, "ce"), None);
/// ```
pub fn option_value<'a>(options: &'a [String], key: &str) -> Option<&'a str> {
    let flag = format!("--{key}");
    options.iter().enumerate().find_map(|(k, o)| {
        if let Some(v) = o.strip_prefix(&flag).and_then(|r| r.strip_prefix('=')) {
            Some(v)
        } else if *o == flag {
            options.get(k + 1).map(|v| v.as_str())
        } else {
            None
        }
    })
}

/// The engine settings that move the packing fraction reached at a given `cof`, as
/// `(option, value)` in the spelling of a table's `pack_options` (`--option=value`):
/// mode, C_E, s_v, gravity and its exponent, vibration, and which window the stop rule
/// watches.
///
/// ```
/// let o = cempack::calibrate::physics_options(&cempack::engine::PackParams::default());
/// assert_eq!(o[0], ("mode", "contact".to_string()));
/// assert_eq!(o.last().unwrap(), &("stop-on", "bulk".to_string()));
/// ```
pub fn physics_options(params: &crate::engine::PackParams) -> Vec<(&'static str, String)> {
    vec![
        ("mode", params.mode.name().to_string()),
        ("ce", params.ce.to_string()),
        ("sv", params.sv.to_string()),
        ("gravity", params.gravity.to_string()),
        ("gravity-exponent", params.gravity_exponent.to_string()),
        ("vibration", params.vibration.to_string()),
        ("stop-on", params.stop.measure.name().to_string()),
    ]
}

/// The names of the built-in tables.
///
/// ```
/// assert!(cempack::calibrate::builtin_names().contains(&"mono-r9"));
/// ```
pub fn builtin_names() -> Vec<&'static str> {
    BUILTIN.iter().map(|b| b.0).collect()
}

/// A built-in table by name.
///
/// ```
/// let t = cempack::calibrate::builtin("mono-r9").unwrap();
/// assert_eq!(t.digitisation, "paper");
/// ```
pub fn builtin(name: &str) -> Option<CalibrationTable> {
    BUILTIN
        .iter()
        .find(|b| b.0 == name)
        .and_then(|b| serde_json::from_str(b.1).ok())
}

/// The built-in table for a bed's grains key and smallest packed diameter, if one was
/// made for them: `(name, table)`.
///
/// ```
/// let t = cempack::calibrate::builtin("mono-r9").unwrap();
/// let key = t.grains_key.clone().unwrap();
/// assert_eq!(cempack::calibrate::builtin_for(&key, Some(5)).unwrap().0, "mono-r9");
/// assert!(cempack::calibrate::builtin_for("paper 1um 3:1.0000", Some(5)).is_none());
/// ```
pub fn builtin_for(
    key: &str,
    min_diameter: Option<u32>,
) -> Option<(&'static str, CalibrationTable)> {
    builtin_for_protocol(key, min_diameter, false)
}

/// [`builtin_for`] among the tables of the periodic cell (`cell`) or of the bed.
///
/// ```
/// let t = cempack::calibrate::builtin("mono-r9").unwrap();
/// let key = t.grains_key.clone().unwrap();
/// assert_eq!(cempack::calibrate::builtin_for_protocol(&key, Some(5), false).unwrap().0, "mono-r9");
/// ```
pub fn builtin_for_protocol(
    key: &str,
    min_diameter: Option<u32>,
    cell: bool,
) -> Option<(&'static str, CalibrationTable)> {
    builtin_for_box(key, min_diameter, cell, None)
}

/// [`builtin_for_protocol`] for a job's box: among the tables for the same grains, the
/// one made in a box of `dims` if there is one (the jam of a finite cell depends on its
/// size against the largest grains), else the first.
///
/// ```
/// let t = cempack::calibrate::builtin("cell-cement140").unwrap();
/// let key = t.grains_key.clone().unwrap();
/// let pick = |d| cempack::calibrate::builtin_for_box(&key, Some(5), true, Some(d)).unwrap().0;
/// assert_eq!(pick([100, 100, 100]), "cell-cement140");
/// assert_eq!(pick([200, 200, 200]), "cell-cement140-200");
/// assert_eq!(pick([150, 150, 150]), "cell-cement140");
/// ```
pub fn builtin_for_box(
    key: &str,
    min_diameter: Option<u32>,
    cell: bool,
    dims: Option<[usize; 3]>,
) -> Option<(&'static str, CalibrationTable)> {
    let found: Vec<(&'static str, CalibrationTable)> = BUILTIN
        .iter()
        .filter_map(|b| {
            let t: CalibrationTable = serde_json::from_str(b.1).ok()?;
            let same_min = t.min_diameter.is_none() || t.min_diameter == min_diameter;
            (t.grains_key.as_deref() == Some(key) && same_min && t.is_cell() == cell)
                .then_some((b.0, t))
        })
        .collect();
    let k = dims
        .and_then(|d| found.iter().position(|(_, t)| t.dims == Some(d)))
        .unwrap_or(0);
    found.into_iter().nth(k)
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
    /// # let mut t = cempack::calibrate::CalibrationTable { schema_version: 2, engine: cempack::calibrate::engine_id(), digitisation: "paper".into(), resolution_um: 1.0, grains: "r4".into(), engine_settings: cempack::calibrate::EngineSettings::of(&Default::default()), points: vec![], grains_key: None, dims: None, min_diameter: None, protocol: None };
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
        let current = if self.is_cell() {
            cell_id()
        } else {
            engine_id()
        };
        if self.engine != current {
            return Err(Error::invalid(
                "calibration",
                format!(
                    "the table is stale: made by `{}`, this is `{}`; run `cempack calibrate` again",
                    self.engine, current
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

    /// Refuse a table whose runs used other engine settings ([`physics_options`]: mode,
    /// C_E, s_v, gravity, its exponent, vibration, the stop rule's window) than `params`:
    /// its packing fractions would not be the ones these settings reach.
    ///
    /// ```
    /// use cempack::engine::{PackParams, StopMeasure};
    /// let t = cempack::calibrate::builtin("mono-r9").unwrap();
    /// let mut p = PackParams::default();
    /// assert!(t.check_settings(&p).is_ok());
    /// p.stop.measure = StopMeasure::Deep;
    /// assert!(t.check_settings(&p).unwrap_err().to_string().contains("--stop-on=bulk"));
    /// p = PackParams::default();
    /// p.sv = 1.0;
    /// assert!(t.check_settings(&p).unwrap_err().to_string().contains("--sv=3"));
    /// ```
    pub fn check_settings(&self, params: &crate::engine::PackParams) -> Result<()> {
        let mut table_params = params.clone();
        let s = &self.engine_settings;
        table_params.mode = s.mode;
        table_params.ce = s.ce;
        table_params.sv = s.sv;
        table_params.gravity = s.gravity;
        table_params.gravity_exponent = s.gravity_exponent;
        table_params.vibration = s.vibration;
        table_params.stop.measure = s.stop_on;
        for ((key, table), (_, run)) in physics_options(&table_params)
            .into_iter()
            .zip(physics_options(params))
        {
            if table != run {
                return Err(Error::invalid(
                    "calibration",
                    format!(
                        "the table was calibrated with --{key}={table}, this run packs with \
                         --{key}={run}: use a table calibrated with this run's engine settings"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// True for a table of the periodic cell (`protocol` = `cell`).
    ///
    /// ```
    /// assert!(!cempack::calibrate::builtin("mono-r9").unwrap().is_cell());
    /// ```
    pub fn is_cell(&self) -> bool {
        self.protocol.as_deref() == Some("cell")
    }

    /// Refuse a table made with another protocol than `cell` (true: the periodic cell)
    /// or, for the cell, with other cell settings than `settings`.
    ///
    /// ```
    /// let t = cempack::calibrate::builtin("mono-r9").unwrap();
    /// assert!(t.check_protocol(false, None).is_ok());
    /// assert!(t.check_protocol(true, None).unwrap_err().to_string().contains("walled bed"));
    /// ```
    pub fn check_protocol(&self, cell: bool, settings: Option<&CellSettings>) -> Result<()> {
        let name = |c: bool| {
            if c {
                "the periodic cell"
            } else {
                "the paper's walled bed"
            }
        };
        if self.is_cell() != cell {
            return Err(Error::invalid(
                "calibration",
                format!(
                    "the table was made in {}, this run packs in {}: use a table of {}",
                    name(self.is_cell()),
                    name(cell),
                    name(cell)
                ),
            ));
        }
        if cell && self.engine_settings.cell.as_ref() != settings {
            return Err(Error::invalid(
                "calibration",
                format!(
                    "the table's cell settings {:?} are not this run's {:?}",
                    self.engine_settings.cell, settings
                ),
            ));
        }
        Ok(())
    }

    /// The range of packing fractions the table spans: (loosest, densest).
    ///
    /// ```
    /// # let p = |c: f64, f: f64| cempack::calibrate::CalibrationPoint::from_runs(c, &[(1, f, 6.0, 1, String::new())]);
    /// # let t = cempack::calibrate::CalibrationTable { schema_version: 2, engine: String::new(), digitisation: String::new(), resolution_um: 1.0, grains: String::new(), engine_settings: cempack::calibrate::EngineSettings::of(&Default::default()), points: vec![p(0.0, 0.62), p(1.0, 0.52)], grains_key: None, dims: None, min_diameter: None, protocol: None };
    /// assert_eq!(t.range(), (0.52, 0.62));
    /// ```
    pub fn range(&self) -> (f64, f64) {
        let m = self.monotone();
        match (m.first(), m.last()) {
            (Some(a), Some(b)) => (b.1, a.1),
            _ => (f64::NAN, f64::NAN),
        }
    }

    /// The table made monotone: the mean packing fractions fitted by a non-increasing
    /// sequence in `cof` (isotonic regression, pool-adjacent-violators, weighted by the
    /// seeds), each pooled block of points merged into one point at its mean `cof`;
    /// points below [`MIN_BED_PACKING_FRACTION`] are left out. A
    /// table whose seeds' noise crosses its trend between neighbouring `cof`s stays
    /// usable; the blocks are strictly falling. `(cof, packing fraction)` pairs.
    ///
    /// ```
    /// # let p = |c: f64, f: f64| cempack::calibrate::CalibrationPoint::from_runs(c, &[(1, f, 6.0, 1, String::new())]);
    /// # let t = cempack::calibrate::CalibrationTable { schema_version: 2, engine: String::new(), digitisation: String::new(), resolution_um: 1.0, grains: String::new(), engine_settings: cempack::calibrate::EngineSettings::of(&Default::default()), points: vec![p(0.0, 0.630), p(0.3, 0.634), p(1.0, 0.52)], grains_key: None, dims: None, min_diameter: None, protocol: None };
    /// let m = t.monotone();
    /// assert_eq!(m.len(), 2);
    /// assert!((m[0].0 - 0.15).abs() < 1e-12 && (m[0].1 - 0.632).abs() < 1e-12);
    /// ```
    pub fn monotone(&self) -> Vec<(f64, f64)> {
        // Blocks of (sum cof * w, sum phi * w, w, points).
        let mut blocks: Vec<(f64, f64, f64, usize)> = Vec::new();
        for p in self
            .points
            .iter()
            .filter(|p| p.packing_fraction_mean >= MIN_BED_PACKING_FRACTION)
        {
            let w = p.seeds.len().max(1) as f64;
            blocks.push((p.cof * w, p.packing_fraction_mean * w, w, 1));
            while blocks.len() >= 2 {
                let b = blocks[blocks.len() - 1];
                let a = blocks[blocks.len() - 2];
                if b.1 / b.2 < a.1 / a.2 {
                    break;
                }
                blocks.pop();
                let last = blocks.len() - 1;
                blocks[last] = (a.0 + b.0, a.1 + b.1, a.2 + b.2, a.3 + b.3);
            }
        }
        blocks.iter().map(|b| (b.0 / b.2, b.1 / b.2)).collect()
    }

    /// The friction coefficient that gives packing fraction `phi`, by linear
    /// interpolation between the two points of [`CalibrationTable::monotone`] that
    /// bracket it. A target outside the calibrated range is an error that says what is
    /// reachable.
    ///
    /// ```
    /// # let p = |c: f64, f: f64| cempack::calibrate::CalibrationPoint::from_runs(c, &[(1, f, 6.0, 1, String::new())]);
    /// # let t = cempack::calibrate::CalibrationTable { schema_version: 2, engine: String::new(), digitisation: String::new(), resolution_um: 1.0, grains: String::new(), engine_settings: cempack::calibrate::EngineSettings::of(&Default::default()), points: vec![p(0.0, 0.62), p(0.7, 0.55), p(1.0, 0.52)], grains_key: None, dims: None, min_diameter: None, protocol: None };
    /// assert!((t.cof_for(0.585).unwrap() - 0.35).abs() < 1e-12);
    /// assert!(t.cof_for(0.64).unwrap_err().to_string().contains("densest"));
    /// ```
    pub fn cof_for(&self, phi: f64) -> Result<f64> {
        let pts = self.monotone();
        if pts.len() < 2 {
            return Err(Error::invalid(
                "calibration",
                "the table needs at least two friction coefficients with different packing fractions",
            ));
        }
        let (lo, hi) = self.range();
        if phi > hi {
            return Err(Error::invalid(
                "target",
                format!("packing fraction {phi:.4} is denser than the densest calibrated packing ({hi:.4} at cof {:.3}); reachable: {lo:.4} to {hi:.4}", pts[0].0),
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
            .position(|w| phi <= w[0].1 && phi >= w[1].1)
            .unwrap_or(0);
        let (a, b) = (pts[k], pts[k + 1]);
        let t = (a.1 - phi) / (a.1 - b.1);
        Ok(a.0 + t * (b.0 - a.0))
    }
}
