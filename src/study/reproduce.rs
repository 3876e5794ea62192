//! `reproduce-paper`: reduced-but-faithful versions of the paper's studies, one
//! Markdown table beside the paper's values (and the same rows as JSON).
//!
//! Studies (paper section): Fig. 7 phi and Z vs cof (3.3), Fig. 8 with and without the
//! contact step (3.4), Fig. 5 phi vs L/d (3.2), Fig. 6 REV size (3.2), Fig. 9 log-normal
//! and Weibull PSDs of increasing spread (3.5), the wall-effect thickness (3.4). Every run
//! is independent and seeded, so the runs go in parallel and the table is the same for
//! any thread count. Output files and the sizes of each scale: `formats/reproduce-paper.md`.
//!
//! [`Plan::new`] lists the runs of the chosen studies, [`Plan::run`] runs them (keeping
//! each finished run in `DIR/runs/` for `--resume`) and returns the [`Report`], which
//! [`Report::write`] writes as `reproduce-paper.md` and `reproduce-paper.json`.

use crate::analysis;
use crate::engine::{self, BedSpec, GrainClass, Mode, PackParams, StopMeasure};
use crate::error::{Error, Result};
use crate::generate::example_job;
use crate::grain::Digitisation;
use crate::psd::PsdModel;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How big the studies are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    /// r = 3 spheres in small boxes: a smoke test of every study.
    Tiny,
    /// r = 9 spheres with L/d = 11, PSD beds 100x100.
    #[default]
    Reduced,
    /// The paper's sizes: 6000 spheres r = 9 in 400x400x2300, L/d up to 25, PSD beds
    /// with L/d = 20, three seeds (Fig. 9 is long: run it in pieces with --resume; run
    /// times in docs/benchmarks.md).
    Full,
}

/// One of the paper's studies (Fig. 6, the REV, and the wall effect are measured on the
/// Fig. 7 bed at cof 0 of the first seed, so they come with `fig7`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Study {
    /// phi and Z vs cof (with Fig. 6, the REV, and the wall effect).
    Fig7,
    /// With and without the contact step: the gravity mode and RSA.
    Fig8,
    /// phi vs L/d.
    Fig5,
    /// Log-normal and Weibull PSDs of increasing spread.
    Fig9,
}

impl Study {
    /// The name on the command line and in the report's title.
    ///
    /// ```
    /// assert_eq!(cempack::study::reproduce::Study::Fig7.name(), "fig7");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Study::Fig7 => "fig7",
            Study::Fig8 => "fig8",
            Study::Fig5 => "fig5",
            Study::Fig9 => "fig9",
        }
    }
}

/// What to reproduce, and how.
#[derive(Debug, Clone)]
pub struct Options {
    /// Size of the studies.
    pub scale: Scale,
    /// Master seed (run k of a study uses seed + k).
    pub seed: u64,
    /// The window whose phi the engine's stop rule watches in every run.
    pub stop_on: StopMeasure,
    /// Iteration cap of every run (`None`: the scale's).
    pub max_iterations: Option<u64>,
    /// Iterations per window of the stop rule (`None`: the scale's); at least 1.
    pub window: Option<u64>,
    /// Only these studies (empty: all).
    pub studies: Vec<Study>,
    /// Only the runs whose case contains one of these texts (empty: every run).
    pub cases: Vec<String>,
    /// Worker threads for the independent runs (`None`: all cores).
    pub threads: Option<usize>,
    /// Reuse the runs an earlier invocation finished, and go on with the unfinished
    /// ones from their checkpoints.
    pub resume: bool,
    /// Wall seconds between two checkpoints of a run in progress.
    pub checkpoint_every: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            scale: Scale::Reduced,
            seed: 1,
            stop_on: StopMeasure::Deep,
            max_iterations: None,
            window: None,
            studies: Vec::new(),
            cases: Vec::new(),
            threads: None,
            resume: false,
            checkpoint_every: 300.0,
        }
    }
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The study (`Fig. 7`, ..., `Wall effect`).
    pub study: String,
    /// What the run is (the table's second column).
    pub case: String,
    /// Bulk-window phi of an engine run.
    pub phi_bulk: Option<f64>,
    /// Deep-window phi (from 4 d above the floor) of an engine run.
    pub phi_deep: Option<f64>,
    /// The friction coefficient of a Fig. 7 run.
    pub cof: Option<f64>,
    /// Mean coordination number (Moore rule) of an engine run.
    pub coordination: Option<f64>,
    /// The measured value of the row, as text.
    pub value: Option<String>,
    /// The paper's value.
    pub paper: String,
    /// Iterations of an engine run.
    pub iterations: Option<u64>,
    /// Why an engine run stopped.
    pub stop: Option<String>,
    /// Run time in seconds.
    pub seconds: f64,
}

/// What one run is.
#[derive(Debug, Clone, Serialize)]
pub struct RunSpec {
    /// The study it belongs to (`Fig. 7`, ...).
    pub study: &'static str,
    /// What the run is: the text `--case` matches.
    pub case: String,
    /// The paper's value.
    pub paper: String,
    /// The bed.
    pub spec: BedSpec,
    /// The engine's parameters.
    pub params: PackParams,
    /// Also measure the REV and the wall effect of this bed.
    pub rev_and_wall: bool,
}

#[derive(Debug)]
struct Sizes {
    radius: u32,
    fig7_l: usize,
    fig7_count: usize,
    fig7_lz: Option<usize>,
    cap: u64,
    /// Iterations per window of the stop rule.
    window: u64,
    /// The window whose phi the stop rule watches.
    measure: StopMeasure,
    seeds: u64,
    fig5_ld: Vec<usize>,
    psd_l: usize,
    psd_median_um: f64,
    sigmas: Vec<f64>,
    weibull_n: Vec<f64>,
    psd_cofs: Vec<f64>,
}

fn sizes(scale: Scale) -> Sizes {
    match scale {
        Scale::Tiny => Sizes {
            radius: 3,
            fig7_l: 30,
            fig7_count: 260,
            fig7_lz: None,
            cap: 1500,
            window: 500,
            measure: StopMeasure::Deep,
            seeds: 1,
            fig5_ld: vec![3, 5],
            psd_l: 30,
            psd_median_um: 5.0,
            sigmas: vec![0.1, 0.3],
            weibull_n: vec![4.0],
            psd_cofs: vec![0.0],
        },
        Scale::Reduced => Sizes {
            radius: 9,
            fig7_l: 200,
            fig7_count: 1400,
            fig7_lz: None,
            cap: 8000,
            window: 500,
            measure: StopMeasure::Deep,
            seeds: 1,
            fig5_ld: vec![5, 10, 15],
            psd_l: 100,
            psd_median_um: 16.0,
            sigmas: vec![0.1, 0.25, 0.45],
            weibull_n: vec![4.0, 2.5, 1.5],
            psd_cofs: vec![0.0],
        },
        Scale::Full => Sizes {
            radius: 9,
            fig7_l: 400,
            fig7_count: 6000,
            fig7_lz: Some(2300),
            cap: 20000,
            window: 1000,
            measure: StopMeasure::Deep,
            seeds: 3,
            fig5_ld: vec![5, 10, 15, 20, 25],
            psd_l: 320,
            psd_median_um: 16.0,
            sigmas: vec![0.1, 0.25, 0.45, 0.65],
            weibull_n: vec![4.0, 2.5, 1.5, 1.2],
            psd_cofs: vec![0.0, 0.7],
        },
    }
}

/// A mono-sized bed of radius `r` (paper rule), `l x l`, `count` grains, the RSA cloud at
/// a solid fraction of 0.05 (as `cempack pack`).
fn mono_spec(r: u32, l: usize, count: usize, lz: Option<usize>) -> BedSpec {
    let lib = crate::GrainLibrary::new();
    let v = lib.volume(Digitisation::Paper, r) as f64;
    let lz = lz.unwrap_or(((count as f64 * v) / (l * l) as f64 / 0.05).ceil() as usize);
    BedSpec {
        dims: [l, l, lz],
        resolution_um: 1.0,
        digitisation: Digitisation::Paper,
        classes: vec![GrainClass { size: r, count }],
    }
}

/// Grains for a mono bed about 10 diameters tall at phi 0.6.
fn mono_count(r: u32, l: usize) -> usize {
    let lib = crate::GrainLibrary::new();
    let v = lib.volume(Digitisation::Paper, r) as f64;
    ((l * l) as f64 * 20.0 * r as f64 * 0.6 / v).round() as usize
}

/// A polydisperse bed (genmic rule, 1 um/voxel, every class of 2 voxels and more; the
/// tail beyond 0.6 L folded in), `l x l` and about 10 volume-mean diameters tall.
fn psd_spec(model: PsdModel, l: usize) -> Result<BedSpec> {
    let mut job = example_job([l, l, l], 0.4);
    job.max_diameter_um = Some((0.6 * l as f64).floor());
    job.phases[0].psd = model.to_psd(1.0, 400.0)?;
    job.target = crate::mix::Target::SolidFraction(0.5);
    let plan = crate::generate::plan(&job, &crate::GrainLibrary::new())?;
    let b = crate::pack_method::bed_for(&job, &plan, 2, 0.0, 1)?;
    Ok(b.spec)
}

fn base_params(seed: u64, s: &Sizes) -> PackParams {
    let mut p = PackParams {
        seed,
        ..PackParams::default()
    };
    p.stop.max_iterations = s.cap;
    p.stop.window = s.window;
    p.stop.measure = s.measure;
    p
}

fn plan(s: &Sizes, seed: u64, studies: &[Study]) -> Result<Vec<RunSpec>> {
    let mut runs = Vec::new();
    let wants = |st: Study| studies.is_empty() || studies.contains(&st);
    let r = s.radius;
    let d = 2 * r;
    let paper7 = |cof: f64| {
        if cof == 0.0 {
            "0.64, Z 6.4"
        } else if (cof - 0.7).abs() < 1e-9 {
            "0.55, Z 4.7"
        } else {
            "falls with cof"
        }
    };
    for k in 0..s.seeds {
        for cof in [0.0, 0.3, 0.7, 1.0, 2.0] {
            if !wants(Study::Fig7) {
                break;
            }
            let mut p = base_params(seed + k, s);
            p.cof = cof;
            runs.push(RunSpec {
                study: "Fig. 7",
                case: format!("cof {cof}, seed {}", seed + k),
                paper: paper7(cof).into(),
                spec: mono_spec(r, s.fig7_l, s.fig7_count, s.fig7_lz),
                params: p,
                rev_and_wall: cof == 0.0 && k == 0,
            });
        }
        if !wants(Study::Fig8) {
            continue;
        }
        let mut p = base_params(seed + k, s);
        p.mode = Mode::Gravity;
        runs.push(RunSpec {
            study: "Fig. 8",
            case: format!("without contact (gravity mode), seed {}", seed + k),
            paper: "below the contact run".into(),
            spec: mono_spec(r, s.fig7_l, s.fig7_count, s.fig7_lz),
            params: p,
            rev_and_wall: false,
        });
        let mut p = base_params(seed + k, s);
        p.mode = Mode::Rsa;
        p.rsa_tries = 20_000;
        let rsa_count = mono_count(r, s.fig7_l) * 2;
        runs.push(RunSpec {
            study: "Fig. 8",
            case: format!("RSA only, seed {}", seed + k),
            paper: "~0.4".into(),
            spec: mono_spec(r, s.fig7_l, rsa_count, Some(10 * d as usize)),
            params: p,
            rev_and_wall: false,
        });
    }
    for &ld in s.fig5_ld.iter().filter(|_| wants(Study::Fig5)) {
        let l = ld * d as usize;
        runs.push(RunSpec {
            study: "Fig. 5",
            case: format!("L/d {ld} (L = {l}), cof 0"),
            paper: "~0.64 for L/d > 20".into(),
            spec: mono_spec(r, l, mono_count(r, l), None),
            params: base_params(seed, s),
            rev_and_wall: false,
        });
    }
    for &cof in s.psd_cofs.iter().filter(|_| wants(Study::Fig9)) {
        for &sigma in &s.sigmas {
            let mut p = base_params(seed, s);
            p.cof = cof;
            runs.push(RunSpec {
                study: "Fig. 9",
                case: format!(
                    "log-normal, median {} um, sd {sigma}, cof {cof}",
                    s.psd_median_um
                ),
                paper: "rises with sd above 0.1".into(),
                spec: psd_spec(
                    PsdModel::LogNormal {
                        median_um: s.psd_median_um,
                        sigma,
                    },
                    s.psd_l,
                )?,
                params: p,
                rev_and_wall: false,
            });
        }
        for &n in &s.weibull_n {
            let mut p = base_params(seed, s);
            p.cof = cof;
            // x0 so that the volume-median diameter is the log-normal's.
            let x0 = s.psd_median_um / std::f64::consts::LN_2.powf(1.0 / n);
            runs.push(RunSpec {
                study: "Fig. 9",
                case: format!("Weibull, median {} um, n {n}, cof {cof}", s.psd_median_um),
                paper: "rises with spread".into(),
                spec: psd_spec(PsdModel::RosinRammler { x0_um: x0, n }, s.psd_l)?,
                params: p,
                rev_and_wall: false,
            });
        }
    }
    Ok(runs)
}

/// How a run's stop column spells the iteration cap.
const CAPPED: &str = "IterationCap";

/// Run `run`, keeping its state in the checkpoint file `ck` (every `every`; with
/// `resume`, going on from the one an interrupted invocation left).
fn execute(
    run: &RunSpec,
    ck: &std::path::Path,
    every: std::time::Duration,
    resume: bool,
) -> Result<(Vec<Row>, Option<u64>)> {
    let done = engine::checkpoint::run(
        &run.params,
        &run.spec,
        &crate::progress::Silent,
        ck,
        every,
        resume,
    )
    .map_err(|e| Error::invalid(format!("{} {}", run.study, run.case), e.to_string()))?;
    let (r, secs, resumed) = (done.result, done.seconds, done.resumed_from);
    let m = &r.measures;
    let stop = match r.stop_reason {
        engine::StopReason::Settled => "Settled",
        engine::StopReason::IterationCap => CAPPED,
        engine::StopReason::RsaOnly => "RsaOnly",
    }
    .to_string();
    let mut rows = vec![Row {
        study: run.study.into(),
        case: format!(
            "{} ({} grains, box {}x{})",
            run.case,
            r.particles.len(),
            r.dims[0],
            r.dims[1]
        ),
        phi_bulk: Some(m.packing_fraction_bulk),
        phi_deep: Some(m.packing_fraction_deep),
        cof: (run.study == "Fig. 7").then_some(run.params.cof),
        coordination: Some(m.coordination_mean),
        value: Some(format!("deep phi {:.4}", m.packing_fraction_deep)),
        paper: run.paper.clone(),
        iterations: Some(r.iterations),
        stop: Some(stop),
        seconds: secs,
    }];
    if run.rev_and_wall {
        let (img, _) = r.bed_images();
        let w = &m.bulk_window;
        let [nx, ny, _] = img.lattice.dims;
        let region = [[0, nx], [0, ny], [w.z0, w.z1]];
        let extent = nx.min(ny).min(w.z1.saturating_sub(w.z0));
        let step = (extent / 12).max(2);
        let sizes: Vec<usize> = (1..=12)
            .map(|k| k * step)
            .filter(|&l| l <= extent)
            .collect();
        let rev = analysis::rev::rev(&img, &sizes, region, analysis::rev::PAPER_CRITERION);
        rows.push(Row {
            study: "Fig. 6".into(),
            case: format!(
                "REV of the cof-0 bed's bulk ({}x{}x{}), 8 corner cubes per size",
                nx,
                ny,
                w.z1 - w.z0
            ),
            phi_bulk: None,
            phi_deep: None,
            cof: None,
            coordination: None,
            value: Some(match rev.rev_size {
                Some(l) => format!("REV {l}^3 (chi^2 < 0.03 %)"),
                None => format!("no size up to {extent} meets chi^2 < 0.03 %"),
            }),
            paper: "140^3 (universal); RSA 80-140".into(),
            iterations: None,
            stop: None,
            seconds: 0.0,
        });
        let porosity: Vec<f64> = m.profile.iter().map(|s| 1.0 - s).collect();
        let wall = analysis::profile::wall_effect(&porosity, 2, 0.02, 3, 1.0);
        rows.push(Row {
            study: "Wall effect".into(),
            case: "thickness above the floor of the cof-0 bed (porosity > bulk + 0.02, 3-slice smoothing)".into(),
            phi_bulk: None,
            phi_deep: None,
            cof: None,
            coordination: None,
            value: Some(match wall.thickness_low {
                Some(t) => format!("{t} um ({:.1} d)", t as f64 / (2 * run.spec.classes[0].size) as f64),
                None => "not resolved".into(),
            }),
            paper: "20 um (r = 9 lu)".into(),
            iterations: None,
            stop: None,
            seconds: 0.0,
        });
    }
    Ok((rows, resumed))
}

/// The Fig. 7 rows summarised per cof over the seeds (empty with one seed): mean and
/// range of bulk and deep phi, mean Z and iterations.
fn fig7_over_seeds(rows: &[Row]) -> String {
    let mut cofs: Vec<f64> = rows.iter().filter_map(|r| r.cof).collect();
    cofs.sort_by(f64::total_cmp);
    cofs.dedup();
    let per: Vec<(f64, Vec<&Row>)> = cofs
        .iter()
        .map(|&c| (c, rows.iter().filter(|r| r.cof == Some(c)).collect()))
        .collect();
    if per.iter().all(|(_, v)| v.len() < 2) {
        return String::new();
    }
    let stats = |v: &[&Row], f: fn(&Row) -> Option<f64>| {
        let x: Vec<f64> = v.iter().filter_map(|r| f(r)).collect();
        let mean = x.iter().sum::<f64>() / x.len().max(1) as f64;
        let lo = x.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (mean, lo, hi)
    };
    let mut md = String::from(
        "\nFig. 7 over the seeds (mean, min-max):\n\n| cof | seeds | at the cap | bulk phi | deep phi | Z (Moore) | iterations |\n|---|---|---|---|---|---|---|\n",
    );
    for (c, v) in &per {
        let b = stats(v, |r| r.phi_bulk);
        let d = stats(v, |r| r.phi_deep);
        let z = stats(v, |r| r.coordination);
        let it = stats(v, |r| r.iterations.map(|i| i as f64));
        let capped = v
            .iter()
            .filter(|r| r.stop.as_deref() == Some(CAPPED))
            .count();
        md.push_str(&format!(
            "| {c} | {} | {capped} | {:.4} ({:.4}-{:.4}) | {:.4} ({:.4}-{:.4}) | {:.2} | {:.0} |\n",
            v.len(),
            b.0,
            b.1,
            b.2,
            d.0,
            d.1,
            d.2,
            z.0,
            it.0
        ));
    }
    md
}

/// Revision of what a run measures and how its rows read (the bulk window, Z, the REV,
/// the wall effect, the row text): bumped by any change of them, so that `--resume`
/// never mixes rows of two revisions.
const ROWS_REVISION: u32 = 1;

/// The file that keeps the rows of a finished run: `runs/<16 hex digits>.json`, the
/// digits from SHA-256 of the cempack version, [`ROWS_REVISION`], the engine id and the
/// whole run (study, case, bed, parameters), so that a run with other settings or
/// measures never matches.
fn run_file(out: &std::path::Path, run: &RunSpec) -> PathBuf {
    use sha2::Digest;
    let key = (
        crate::VERSION,
        ROWS_REVISION,
        crate::calibrate::engine_id(),
        run,
    );
    let text = serde_json::to_string(&key).unwrap_or_default();
    let hash = sha2::Sha256::digest(text.as_bytes());
    let hex: String = hash[..8].iter().map(|b| format!("{b:02x}")).collect();
    out.join("runs").join(format!("{hex}.json"))
}

/// The checkpoint of an unfinished run beside its run file: `runs/<key>.ckpt.json`
/// (`formats/checkpoint.md`), removed once the run file is written.
fn checkpoint_file(run_file: &std::path::Path) -> PathBuf {
    run_file.with_extension("ckpt.json")
}

/// A run file: the rows, and the bits of their numbers (`phi_bulk`, `phi_deep`, `cof`,
/// `coordination`, `seconds`), which JSON numbers do not bring back exactly.
#[derive(Serialize, Deserialize)]
struct RunFile {
    rows: Vec<Row>,
    bits: Vec<[Option<u64>; 5]>,
}

impl RunFile {
    fn new(rows: Vec<Row>) -> Self {
        let bits = rows
            .iter()
            .map(|r| {
                [
                    r.phi_bulk,
                    r.phi_deep,
                    r.cof,
                    r.coordination,
                    Some(r.seconds),
                ]
                .map(|v| v.map(f64::to_bits))
            })
            .collect();
        RunFile { rows, bits }
    }

    /// Read `file`; an error names it and says what to do.
    fn read(file: &Path) -> Result<Vec<Row>> {
        let bad = |why: Option<String>| {
            let mut m = "not a run file of this reproduction (delete it, or run without --resume)"
                .to_string();
            if let Some(w) = why {
                m = format!("{m}: {w}");
            }
            Error::invalid(file.display().to_string(), m)
        };
        let bytes = std::fs::read(file).map_err(|e| bad(Some(e.to_string())))?;
        let f: RunFile = serde_json::from_slice(&bytes).map_err(|e| bad(Some(e.to_string())))?;
        if f.bits.len() != f.rows.len() {
            return Err(bad(None));
        }
        let mut rows = f.rows;
        for (r, b) in rows.iter_mut().zip(f.bits) {
            let v = b.map(|x| x.map(f64::from_bits));
            (r.phi_bulk, r.phi_deep, r.cof, r.coordination) = (v[0], v[1], v[2], v[3]);
            r.seconds = v[4].ok_or_else(|| bad(None))?;
        }
        Ok(rows)
    }
}

/// The rows of a run, and where they came from.
type RunRows = Result<(Vec<Row>, Outcome)>;

/// Where the rows of a finished run come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Its run file (`--resume`).
    Loaded,
    /// The run, from the start or (`Some(iteration)`) from its checkpoint.
    Ran {
        /// The checkpoint's iteration the run went on from.
        resumed_from: Option<u64>,
    },
    /// The run failed (its error ends [`Plan::run`]).
    Failed,
}

/// What [`Plan::run`] reports while it runs (from the worker threads).
#[derive(Debug)]
pub enum Event<'a> {
    /// With `resume`, a run goes on from the checkpoint an interrupted invocation left.
    Resuming {
        /// The run.
        run: &'a RunSpec,
        /// Its checkpoint file.
        checkpoint: &'a Path,
    },
    /// A run is over.
    Finished {
        /// How many runs are over, this one included.
        done: usize,
        /// How many runs there are.
        total: usize,
        /// The run.
        run: &'a RunSpec,
        /// How it ended.
        outcome: Outcome,
        /// Wall seconds since the runs started.
        elapsed_seconds: f64,
    },
}

/// The progress line of an event: `<study> <case> goes on from its checkpoint <file>`,
/// or `<done>/<total> done (<study> <case>), <elapsed> s[, resumed from ...]`.
impl std::fmt::Display for Event<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Event::Resuming { run, checkpoint } => write!(
                f,
                "{} {} goes on from its checkpoint {}",
                run.study,
                run.case,
                checkpoint.display()
            ),
            Event::Finished {
                done,
                total,
                run,
                outcome,
                elapsed_seconds,
            } => {
                let (how, from) = match outcome {
                    Outcome::Loaded => ("loaded", String::new()),
                    Outcome::Ran { resumed_from } => (
                        "done",
                        resumed_from.map_or(String::new(), |i| {
                            format!(", resumed from its checkpoint at iteration {i}")
                        }),
                    ),
                    Outcome::Failed => ("failed", String::new()),
                };
                write!(
                    f,
                    "{done}/{total} {how} ({} {}), {elapsed_seconds:.0} s{from}",
                    run.study, run.case
                )
            }
        }
    }
}

/// The rows of `run`: `earlier` (read from its run file by `--resume`) when given, else
/// computed and written to `file`.
fn rows_of(
    run: &RunSpec,
    file: &Path,
    earlier: Option<Vec<Row>>,
    opts: &Options,
    events: &(dyn Fn(Event) + Sync),
) -> RunRows {
    if let Some(rows) = earlier {
        return Ok((rows, Outcome::Loaded));
    }
    let every = engine::checkpoint::interval(opts.checkpoint_every)?;
    let ck = checkpoint_file(file);
    if opts.resume && ck.exists() {
        events(Event::Resuming {
            run,
            checkpoint: &ck,
        });
    }
    let (rows, resumed_from) = execute(run, &ck, every, opts.resume)?;
    let stored = RunFile::new(rows);
    crate::io::atomic::write_file(file, |w| {
        serde_json::to_writer_pretty(&mut *w, &stored)
            .map_err(|e| Error::invalid("reproduce-paper", e.to_string()))?;
        Ok(())
    })?;
    // The run file is written: the checkpoint is no longer needed.
    engine::checkpoint::remove(&ck)?;
    Ok((stored.rows, Outcome::Ran { resumed_from }))
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "-".into())
}

/// The runs of a reproduction, before they run.
#[derive(Debug)]
pub struct Plan {
    opts: Options,
    sizes: Sizes,
    /// Every run of the chosen studies (`--case` not applied).
    pub runs: Vec<RunSpec>,
}

impl Plan {
    /// Check `opts` and list every run of its studies (all cases).
    pub fn new(opts: Options) -> Result<Plan> {
        let mut s = sizes(opts.scale);
        if let Some(n) = opts.max_iterations {
            s.cap = n;
        }
        if let Some(w) = opts.window {
            if w == 0 {
                return Err(Error::invalid("window", "must be at least 1"));
            }
            s.window = w;
        }
        s.measure = opts.stop_on;
        engine::checkpoint::interval(opts.checkpoint_every)?;
        let runs = plan(&s, opts.seed, &opts.studies)?;
        Ok(Plan {
            opts,
            sizes: s,
            runs,
        })
    }

    /// The first of the options' `cases` that no run's case contains.
    pub fn unmatched_case(&self) -> Option<&str> {
        self.opts
            .cases
            .iter()
            .find(|c| !self.runs.iter().any(|r| r.case.contains(c.as_str())))
            .map(String::as_str)
    }

    /// Every run as `  <study>: <case>`, one a line.
    pub fn case_list(&self) -> String {
        self.runs
            .iter()
            .map(|r| format!("  {}: {}", r.study, r.case))
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// Run the runs whose case contains one of the options' `cases` (all of them when
    /// there are none), in parallel, keeping each finished run in `out/runs/` (which
    /// must exist), and build the report. `events` hears of each run as it ends.
    pub fn run(self, out: &Path, events: &(dyn Fn(Event) + Sync)) -> Result<Report> {
        let (a, s) = (&self.opts, &self.sizes);
        let runs: Vec<RunSpec> = self
            .runs
            .iter()
            .filter(|r| a.cases.is_empty() || a.cases.iter().any(|c| r.case.contains(c.as_str())))
            .cloned()
            .collect();
        for p in Report::files(out) {
            crate::export::check_writable(&p, true)?;
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(a.threads.unwrap_or(0))
            .build()
            .map_err(|e| Error::invalid("threads", e.to_string()))?;
        let started = std::time::Instant::now();
        let done = std::sync::atomic::AtomicUsize::new(0);
        // The runs start in the order of their grain counts, smallest first, each on the
        // next free thread: an interrupted reproduction has finished (and kept, for
        // `--resume`) as many runs as it could.
        // With --resume, the runs finished before are read first (a bad file stops here,
        // not after hours of runs).
        let mut earlier: Vec<Option<Vec<Row>>> = Vec::with_capacity(runs.len());
        for r in &runs {
            let file = run_file(out, r);
            earlier.push(if a.resume && file.exists() {
                Some(RunFile::read(&file)?)
            } else {
                None
            });
        }
        let mut by_size: Vec<usize> = (0..runs.len()).collect();
        by_size.sort_by_key(|&k| runs[k].spec.classes.iter().map(|c| c.count).sum::<usize>());
        let jobs: Vec<(usize, Option<Vec<Row>>)> = by_size
            .into_iter()
            .map(|k| (k, earlier[k].take()))
            .collect();
        let mut results: Vec<(usize, RunRows)> = pool.install(|| {
            jobs.into_iter()
                .par_bridge()
                .map(|(k, before)| {
                    let r = &runs[k];
                    let rows = rows_of(r, &run_file(out, r), before, a, events);
                    let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    events(Event::Finished {
                        done: n,
                        total: runs.len(),
                        run: r,
                        outcome: match &rows {
                            Ok((_, o)) => *o,
                            Err(_) => Outcome::Failed,
                        },
                        elapsed_seconds: started.elapsed().as_secs_f64(),
                    });
                    (k, rows)
                })
                .collect()
        });
        results.sort_by_key(|r| r.0);
        let mut rows = Vec::new();
        let mut loaded = 0;
        for (_, r) in results {
            let (r, outcome) = r?;
            loaded += matches!(outcome, Outcome::Loaded) as usize;
            rows.extend(r);
        }
        let order = [
            "Fig. 7",
            "Fig. 8",
            "Fig. 5",
            "Fig. 6",
            "Fig. 9",
            "Wall effect",
        ];
        rows.sort_by_key(|r| order.iter().position(|o| *o == r.study).unwrap_or(99));
        let mut md = String::new();
        md.push_str(&format!(
            "# cempack reproduce-paper ({:?} scale, studies {}, seed {}, stop on the {} window, windows of {} iterations, cap {}, cempack {}, engine {})\n\n",
            a.scale,
            if a.studies.is_empty() {
                "all".to_string()
            } else {
                a.studies
                    .iter()
                    .map(|st| st.name())
                    .collect::<Vec<_>>()
                    .join(",")
            },
            a.seed,
            s.measure.name(),
            s.window,
            s.cap,
            crate::VERSION,
            crate::calibrate::engine_id()
        ));
        if !a.cases.is_empty() {
            md.push_str(&format!(
                "Only the runs whose case contains: {} (--case).\n\n",
                a.cases
                    .iter()
                    .map(|c| format!("\"{c}\""))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        md.push_str(
            "| study | case | bulk phi | Z (Moore) | other | paper | iterations | stop | s |\n",
        );
        md.push_str("|---|---|---|---|---|---|---|---|---|\n");
        for r in &rows {
            md.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {:.1} |\n",
                r.study,
                r.case,
                fmt_opt(r.phi_bulk, 4),
                fmt_opt(r.coordination, 2),
                r.value.as_deref().unwrap_or("-"),
                r.paper,
                r.iterations
                    .map(|i| i.to_string())
                    .unwrap_or_else(|| "-".into()),
                r.stop.as_deref().unwrap_or("-"),
                r.seconds
            ));
        }
        md.push_str(&fig7_over_seeds(&rows));
        if loaded > 0 {
            md.push_str(&format!(
                "\n{loaded} of {} runs loaded from an earlier invocation (--resume; their seconds are theirs).\n",
                runs.len()
            ));
        }
        md.push_str(&format!(
            "\nTotal {:.0} s wall. Bulk phi: 2 mean diameters above the floor to 2 below the bed top; deep: from 4 d (formats/engine.md).\n",
            started.elapsed().as_secs_f64()
        ));
        Ok(Report { markdown: md, rows })
    }
}

/// The result of a reproduction.
#[derive(Debug, Clone)]
pub struct Report {
    /// The Markdown report (`reproduce-paper.md`): title, table, Fig. 7 over the seeds.
    pub markdown: String,
    /// The rows of the table (`reproduce-paper.json`).
    pub rows: Vec<Row>,
}

impl Report {
    /// The two files of a report in `out`: `reproduce-paper.md` and `reproduce-paper.json`.
    ///
    /// ```
    /// let [md, json] = cempack::study::reproduce::Report::files("out".as_ref());
    /// assert!(md.ends_with("reproduce-paper.md") && json.ends_with("reproduce-paper.json"));
    /// ```
    pub fn files(out: &Path) -> [PathBuf; 2] {
        [
            out.join("reproduce-paper.md"),
            out.join("reproduce-paper.json"),
        ]
    }

    /// Write [`Report::files`] in `out` (atomically).
    pub fn write(&self, out: &Path) -> Result<()> {
        let [md_path, json_path] = Report::files(out);
        crate::io::atomic::write_file(&md_path, |w| {
            std::io::Write::write_all(w, self.markdown.as_bytes())?;
            Ok(())
        })?;
        crate::io::atomic::write_file(&json_path, |w| {
            serde_json::to_writer_pretty(&mut *w, &self.rows)
                .map_err(|e| Error::invalid("reproduce-paper", e.to_string()))?;
            Ok(())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(cof: f64, bulk: f64, deep: f64, it: u64) -> Row {
        let stop = if it >= 30 { CAPPED } else { "Settled" };
        Row {
            study: "Fig. 7".into(),
            case: String::new(),
            phi_bulk: Some(bulk),
            phi_deep: Some(deep),
            cof: Some(cof),
            coordination: Some(6.0),
            value: None,
            paper: String::new(),
            iterations: Some(it),
            stop: Some(stop.into()),
            seconds: 0.0,
        }
    }

    #[test]
    fn fig7_seed_summary_gives_mean_and_range_per_cof() {
        assert_eq!(fig7_over_seeds(&[row(0.0, 0.6, 0.59, 10)]), "");
        let md = fig7_over_seeds(&[
            row(0.7, 0.55, 0.54, 10),
            row(0.0, 0.62, 0.61, 30),
            row(0.0, 0.60, 0.63, 10),
        ]);
        let lines: Vec<&str> = md.lines().filter(|l| l.starts_with("| 0")).collect();
        assert_eq!(
            lines,
            [
                "| 0 | 2 | 1 | 0.6100 (0.6000-0.6200) | 0.6200 (0.6100-0.6300) | 6.00 | 20 |",
                "| 0.7 | 1 | 0 | 0.5500 (0.5500-0.5500) | 0.5400 (0.5400-0.5400) | 6.00 | 10 |",
            ]
        );
    }
}
