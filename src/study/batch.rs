//! Batch studies (`cempack batch PLAN.toml`): parameter studies, resumable, sliceable
//! for SLURM job arrays or GNU parallel. Plan and manifest specs:
//! `formats/batch-plan.md`, `formats/manifest.md`.
//!
//! A plan's `[generate]` or `[pack]` table and its `[sweep]` values are read into the
//! typed options of [`crate::pipeline`] with the same keys; each job calls
//! [`crate::pipeline::generate`] or [`crate::pipeline::pack`] on its own staging folder,
//! renamed into place when complete.

use crate::error::{Error, Result};
use crate::pipeline::{self, GenerateOptions, PackOptions};
use crate::progress::Progress;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// A plan error, or a failure with its context, as text that names the file and line.
macro_rules! bail {
    ($($t:tt)*) => { return Err(Error::Study(format!($($t)*))) };
}

/// `with_context` for results and options inside this module.
trait Context<T> {
    fn with_context<S: std::fmt::Display>(self, f: impl FnOnce() -> S) -> Result<T>;
}

impl<T, E: std::fmt::Display> Context<T> for std::result::Result<T, E> {
    fn with_context<S: std::fmt::Display>(self, f: impl FnOnce() -> S) -> Result<T> {
        self.map_err(|e| Error::Study(format!("{}: {e}", f())))
    }
}

impl<T> Context<T> for Option<T> {
    fn with_context<S: std::fmt::Display>(self, f: impl FnOnce() -> S) -> Result<T> {
        self.ok_or_else(|| Error::Study(f().to_string()))
    }
}

/// Options of a batch run (`cempack batch`).
#[derive(Debug, Clone)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct BatchOptions {
    /// The plan (TOML): a [generate] table of base options, a [sweep] table of arrays,
    /// `replicates`, the master `seed`, or `jobs = "FILE.csv"`.
    pub plan: PathBuf,
    /// Folder holding one sub-folder per job and the manifest.
    #[cfg_attr(
        feature = "cli",
        arg(long, value_name = "DIR", default_value = "cempack-batch")
    )]
    pub out: PathBuf,
    /// Jobs run in parallel.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1))]
    pub jobs: usize,
    /// Threads given to each job.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1))]
    pub threads_per_job: usize,
    /// Run only slice I of --task-count slices (jobs I, I+N, I+2N, ... in plan order).
    #[cfg_attr(
        feature = "cli",
        arg(long, value_name = "I", env = "SLURM_ARRAY_TASK_ID")
    )]
    pub task_index: Option<usize>,
    /// Number of slices.
    #[cfg_attr(
        feature = "cli",
        arg(long, value_name = "N", env = "SLURM_ARRAY_TASK_COUNT")
    )]
    pub task_count: Option<usize>,
    /// Gather the per-slice manifests into manifest.csv and manifest.json.
    #[cfg_attr(feature = "cli", arg(long))]
    pub merge: bool,
    /// Print an sbatch job-array script for the plan (one array task per slice).
    #[cfg_attr(feature = "cli", arg(long))]
    pub emit_slurm: bool,
    /// List the jobs with their seeds and estimated memory and time; run nothing.
    #[cfg_attr(feature = "cli", arg(long))]
    pub dry_run: bool,
    /// Memory all parallel jobs together may use [default: the memory available now].
    #[cfg_attr(feature = "cli", arg(long, value_name = "SIZE"))]
    pub max_memory: Option<String>,
}

/// Which command the jobs of a plan run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum JobCommand {
    Generate,
    Pack,
}

impl JobCommand {
    fn name(self) -> &'static str {
        match self {
            JobCommand::Generate => "generate",
            JobCommand::Pack => "pack",
        }
    }

    /// The option keys of the command's typed options.
    fn known_flags(self) -> Vec<String> {
        let value = match self {
            JobCommand::Generate => serde_json::to_value(GenerateOptions::default()),
            JobCommand::Pack => serde_json::to_value(PackOptions::default()),
        };
        let mut keys: Vec<String> = value
            .ok()
            .and_then(|v| v.as_object().map(|m| m.keys().cloned().collect()))
            .unwrap_or_default();
        keys.extend(["force".to_string(), "calibration-cache".to_string()]);
        keys
    }
}

/// Keys a plan may not set in [generate] or [sweep]: the batch owns them.
const RESERVED: &[&str] = &[
    "out",
    "config",
    "force",
    "json",
    "dry-run",
    "quiet",
    "threads",
    "seed",
    "max-memory",
];

/// A point of a plan: the options as written (for names and records) and as typed values.
type Point = (BTreeMap<String, Vec<String>>, toml::Table);

/// One planned job.
#[derive(Debug, Clone)]
struct PlannedJob {
    index: usize,
    id: String,
    replicate: u32,
    seed: u64,
    /// Every option of the job (base and sweep), key -> value(s) as written.
    params: BTreeMap<String, Vec<String>>,
    /// The same options as typed TOML values, what the job's options are read from.
    values: toml::Table,
}

/// A parsed plan.
struct Plan {
    command: JobCommand,
    path: PathBuf,
    dir: PathBuf,
    seed: u64,
    replicates: u32,
    jobs: Vec<PlannedJob>,
}

/// The job record `job.json` in each job folder.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
struct JobRecord {
    id: String,
    index: usize,
    replicate: u32,
    seed: u64,
    params: BTreeMap<String, Vec<String>>,
    cempack_version: String,
    command: String,
    solid_fraction: Option<f64>,
    porosity: Option<f64>,
    wc_ratio: Option<f64>,
    cof_used: Option<f64>,
    packing_fraction: Option<f64>,
    coordination: Option<f64>,
    particles: usize,
    seconds: f64,
    outputs: Vec<String>,
    sha256: BTreeMap<String, String>,
}

/// A row of the manifest.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
struct ManifestRow {
    index: usize,
    id: String,
    status: String,
    replicate: u32,
    seed: u64,
    params: BTreeMap<String, Vec<String>>,
    solid_fraction: Option<f64>,
    porosity: Option<f64>,
    wc_ratio: Option<f64>,
    cof_used: Option<f64>,
    packing_fraction: Option<f64>,
    coordination: Option<f64>,
    particles: Option<usize>,
    seconds: Option<f64>,
    outputs: Vec<String>,
    sha256: BTreeMap<String, String>,
    error: Option<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Manifest {
    schema_version: u32,
    cempack_version: String,
    plan: String,
    seed: u64,
    replicates: u32,
    jobs: usize,
    slice: Option<[usize; 2]>,
    rows: Vec<ManifestRow>,
}

fn line_of(text: &str, section: Option<&str>, key: &str) -> usize {
    let mut in_section = section.is_none();
    for (i, l) in text.lines().enumerate() {
        let t = l.trim();
        if t.starts_with('[') {
            in_section = section.map(|s| t == format!("[{s}]")).unwrap_or(false);
            continue;
        }
        if in_section {
            if let Some(rest) = t.strip_prefix(key) {
                if rest.trim_start().starts_with('=') {
                    return i + 1;
                }
            }
        }
    }
    0
}

fn scalar(v: &toml::Value) -> Option<String> {
    match v {
        toml::Value::String(s) => Some(s.clone()),
        toml::Value::Integer(i) => Some(i.to_string()),
        toml::Value::Float(f) => Some(f.to_string()),
        toml::Value::Boolean(b) => Some(b.to_string()),
        _ => None,
    }
}

/// Values of one option: scalars give one value, arrays (repeatable flags) several.
fn values(v: &toml::Value) -> Option<Vec<String>> {
    match v {
        toml::Value::Array(a) => a.iter().map(scalar).collect(),
        other => scalar(other).map(|s| vec![s]),
    }
}

fn slug(s: &str) -> String {
    let t: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                c
            } else {
                '-'
            }
        })
        .collect();
    let t = match t.strip_prefix('-') {
        Some(rest) if rest.starts_with(|c: char| c.is_ascii_digit()) => format!("m{rest}"),
        _ => t.trim_matches('-').to_string(),
    };
    // A path keeps only its file name.
    let base = if s.contains(['/', '\\']) {
        Path::new(s)
            .file_name()
            .map(|f| slug(&f.to_string_lossy()))
            .unwrap_or(t)
    } else {
        t
    };
    base.chars().take(24).collect()
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn canonical(params: &BTreeMap<String, Vec<String>>, replicate: u32) -> String {
    let mut s = String::new();
    for (k, v) in params {
        s.push_str(k);
        s.push('=');
        s.push_str(&v.join("\u{1f}"));
        s.push('\n');
    }
    s.push_str(&format!("replicate={replicate}\n"));
    s
}

/// The arguments of a job for the generate parser.
fn job_argv(params: &BTreeMap<String, Vec<String>>) -> Vec<String> {
    let mut argv = vec!["generate".to_string()];
    for (k, vs) in params {
        for v in vs {
            match v.as_str() {
                "true" => argv.push(format!("--{k}")),
                "false" => {}
                _ => argv.push(format!("--{k}={v}")),
            }
        }
    }
    argv
}

fn read_plan(path: &Path) -> Result<Plan> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the plan", path.display()))?;
    let p = path.display();
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| pipeline::config::toml_error(&e, &text, path))?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let command = if table.contains_key("pack") {
        JobCommand::Pack
    } else {
        JobCommand::Generate
    };
    if table.contains_key("pack") && table.contains_key("generate") {
        bail!("{p}: a plan has either a [generate] or a [pack] table, not both");
    }
    let known = command.known_flags();
    let mut seed = 1u64;
    let mut replicates = 1u32;
    let mut base: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut base_values = toml::Table::new();
    let mut sweep: Vec<(String, Vec<Vec<String>>)> = Vec::new();
    let mut sweep_values: Vec<Vec<toml::Value>> = Vec::new();
    let mut csv_rows: Option<Vec<Point>> = None;
    let check_key = |section: &str, key: &str| -> Result<String> {
        let flag = key.replace('_', "-");
        let line = line_of(&text, Some(section), key);
        if RESERVED.contains(&flag.as_str()) {
            bail!("{p}:{line}: {key}: set by the batch itself and not allowed in [{section}] (the master seed is the top-level `seed`; threads come from --threads-per-job)");
        }
        if !known.contains(&flag) {
            bail!("{p}:{line}: {key}: unknown key in [{section}]; the keys are the flags of `cempack {}` without dashes", command.name());
        }
        Ok(flag)
    };
    for (key, value) in &table {
        let line = line_of(&text, None, key);
        match key.as_str() {
            "seed" => {
                seed = value
                    .as_integer()
                    .filter(|&v| v >= 0)
                    .with_context(|| format!("{p}:{line}: seed: must be a non-negative integer"))? as u64
            }
            "replicates" => {
                replicates = value
                    .as_integer()
                    .filter(|v| (1..=1_000_000).contains(v))
                    .with_context(|| format!("{p}:{line}: replicates: must be a positive integer"))? as u32
            }
            "generate" | "pack" => {
                let sec = key.as_str();
                let t = value.as_table().with_context(|| format!("{p}:{line}: {sec}: must be a table [{sec}]"))?;
                for (k, v) in t {
                    let flag = check_key(sec, k)?;
                    let vs = values(v).with_context(|| format!("{p}:{}: {k}: expected a string, number, boolean or array of them", line_of(&text, Some(sec), k)))?;
                    base_values.insert(flag.clone(), v.clone());
                    base.insert(flag, vs);
                }
            }
            "sweep" => {
                let t = value.as_table().with_context(|| format!("{p}:{line}: sweep: must be a table [sweep]"))?;
                for (k, v) in t {
                    let kl = line_of(&text, Some("sweep"), k);
                    let flag = check_key("sweep", k)?;
                    let arr = v.as_array().with_context(|| format!("{p}:{kl}: {k}: a sweep value must be an array"))?;
                    if arr.is_empty() {
                        bail!("{p}:{kl}: {k}: the sweep is empty");
                    }
                    let vals: Vec<Vec<String>> = arr
                        .iter()
                        .map(values)
                        .collect::<Option<_>>()
                        .with_context(|| format!("{p}:{kl}: {k}: sweep items must be strings, numbers, booleans or arrays of them"))?;
                    sweep.push((flag, vals));
                    sweep_values.push(arr.clone());
                }
            }
            "jobs" => {
                let f = value.as_str().with_context(|| format!("{p}:{line}: jobs: must be the path of a CSV file"))?;
                let csv = dir.join(f);
                csv_rows = Some(read_jobs_csv(&csv, &known)?);
            }
            other => bail!("{p}:{line}: {other}: unknown key; a plan has seed, replicates, jobs, [generate] or [pack], and [sweep]"),
        }
    }
    if csv_rows.is_some() && !sweep.is_empty() {
        bail!("{p}: a plan takes either [sweep] or jobs = \"FILE.csv\", not both");
    }
    for (k, _) in &sweep {
        if base.contains_key(k) {
            bail!(
                "{p}:{}: {k}: set in both [generate] and [sweep]",
                line_of(&text, Some("sweep"), k)
            );
        }
    }
    // The points: cartesian product of the sweep (first key outermost), or CSV rows.
    let mut points: Vec<Point> = vec![(BTreeMap::new(), toml::Table::new())];
    if let Some(rows) = csv_rows {
        points = rows;
    } else {
        for ((k, vals), typed) in sweep.iter().zip(&sweep_values) {
            let mut next = Vec::new();
            for (pt, pv) in &points {
                for (v, tv) in vals.iter().zip(typed) {
                    let mut q = pt.clone();
                    q.insert(k.clone(), v.clone());
                    let mut qv = pv.clone();
                    qv.insert(k.clone(), tv.clone());
                    next.push((q, qv));
                }
            }
            points = next;
        }
    }
    let sweep_keys: Vec<String> = if sweep.is_empty() {
        points
            .first()
            .map(|p| p.0.keys().cloned().collect())
            .unwrap_or_default()
    } else {
        sweep.iter().map(|(k, _)| k.clone()).collect()
    };
    let mut jobs = Vec::new();
    let mut ids = std::collections::HashSet::new();
    for (pt, pv) in points {
        let mut params = base.clone();
        for (k, v) in &pt {
            if params.contains_key(k) && !sweep.is_empty() {
                bail!("{p}: {k} is set twice");
            }
            params.insert(k.clone(), v.clone());
        }
        let mut values = base_values.clone();
        values.extend(pv);
        for r in 1..=replicates {
            let canon = canonical(&params, r);
            let digest = {
                use sha2::Digest;
                sha2::Sha256::digest(canon.as_bytes())
            };
            let mut name: Vec<String> = sweep_keys
                .iter()
                .filter_map(|k| {
                    params
                        .get(k)
                        .map(|v| format!("{}-{}", slug(k), slug(&v.join("+"))))
                })
                .collect();
            name.push(format!("r{r}"));
            let id = format!("{}-{}", name.join("_"), &hex(&digest)[..8]);
            if !ids.insert(id.clone()) {
                bail!("{p}: two jobs have the same parameters ({id})");
            }
            let job_seed = crate::rng::derive_seed(seed, &canon);
            jobs.push(PlannedJob {
                index: jobs.len(),
                id,
                replicate: r,
                seed: job_seed,
                params: params.clone(),
                values: values.clone(),
            });
        }
    }
    // Every job must read and resolve: bad values are plan errors naming the key.
    let section = command.name();
    let locate =
        |key: &str| line_of(&text, Some("sweep"), key).max(line_of(&text, Some(section), key));
    for job in &jobs {
        let checked = match command {
            JobCommand::Pack => pack_options(&dir, job).and_then(|o| o.validate()),
            JobCommand::Generate => generate_options(&dir, job).and_then(|o| {
                let j = pipeline::job_of(&o, Some(&dir))?;
                crate::generate::solid_fraction_of(&j).map(|_| ())
            }),
        };
        if let Err(e) = checked {
            let (key, msg) = match e {
                crate::Error::Invalid { field, message } => {
                    let key = field
                        .trim_start_matches("--")
                        .split([' ', '`'])
                        .next()
                        .unwrap_or("")
                        .to_string();
                    (key, format!("invalid {field}: {message}"))
                }
                crate::Error::Parse { field, message, .. } => (field, message),
                other => (String::new(), other.to_string()),
            };
            bail!("{p}:{}: {key}: job {}: {msg}", locate(&key), job.id);
        }
    }
    if jobs.is_empty() {
        bail!("{p}: the plan has no jobs");
    }
    Ok(Plan {
        command,
        path: path.to_path_buf(),
        dir,
        seed,
        replicates,
        jobs,
    })
}

/// A CSV cell as a typed value: an integer, a number, a boolean, else text; `;`
/// separates the items of a repeatable option.
fn csv_value(cell: &str) -> toml::Value {
    let one = |t: &str| -> toml::Value {
        if let Ok(i) = t.parse::<i64>() {
            toml::Value::Integer(i)
        } else if let Ok(f) = t.parse::<f64>() {
            toml::Value::Float(f)
        } else if let Ok(b) = t.parse::<bool>() {
            toml::Value::Boolean(b)
        } else {
            toml::Value::String(t.to_string())
        }
    };
    if cell.contains(';') {
        toml::Value::Array(cell.split(';').map(one).collect())
    } else {
        one(cell)
    }
}

/// The job's values as options of type `T`: a scalar given for a repeatable option
/// becomes its one item; a wrong type is an error naming the key.
fn options_of<T: serde::de::DeserializeOwned + serde::Serialize + Default>(
    job: &PlannedJob,
    extra: &[(&str, toml::Value)],
) -> crate::Result<T> {
    let defaults = serde_json::to_value(T::default()).unwrap_or_default();
    let mut t = toml::Table::new();
    for (k, v) in job
        .values
        .iter()
        .map(|(k, v)| (k.as_str(), v))
        .chain(extra.iter().map(|(k, v)| (*k, v)))
    {
        let v = match (defaults.get(k), v) {
            (Some(serde_json::Value::Array(_)), toml::Value::Array(_)) | (None, _) => v.clone(),
            (Some(serde_json::Value::Array(_)), other) => toml::Value::Array(vec![other.clone()]),
            _ => v.clone(),
        };
        // Each key alone first, so that a wrong type names its key.
        let mut single = toml::Table::new();
        single.insert(k.to_string(), v.clone());
        if let Err(e) = toml::Value::Table(single).try_into::<T>() {
            return Err(crate::Error::parse(0, k, e.message().trim().to_string()));
        }
        t.insert(k.to_string(), v);
    }
    toml::Value::Table(t)
        .try_into::<T>()
        .map_err(|e| crate::Error::parse(0, "plan", e.message().trim().to_string()))
}

/// The generate options of a job (relative paths resolve against the plan's folder
/// when the job runs).
fn generate_options(_dir: &Path, job: &PlannedJob) -> crate::Result<GenerateOptions> {
    let o: GenerateOptions = options_of(job, &[])?;
    o.validate()?;
    Ok(o)
}

/// The pack options of a job.
fn pack_options(_dir: &Path, job: &PlannedJob) -> crate::Result<PackOptions> {
    options_of(job, &[])
}

fn read_jobs_csv(path: &Path, known: &[String]) -> Result<Vec<Point>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the jobs file", path.display()))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let (_, header) = lines
        .next()
        .with_context(|| format!("{}: the jobs file is empty", path.display()))?;
    let keys: Vec<String> = header
        .split(',')
        .map(|k| k.trim().replace('_', "-"))
        .collect();
    for k in &keys {
        if RESERVED.contains(&k.as_str()) || !known.contains(k) {
            bail!(
                "{}:1: {k}: not a flag of `cempack generate` a job may set",
                path.display()
            );
        }
    }
    let mut rows = Vec::new();
    for (i, l) in lines {
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != keys.len() {
            bail!(
                "{}:{}: row: expected {} fields, found {}",
                path.display(),
                i + 1,
                keys.len(),
                f.len()
            );
        }
        let mut m = BTreeMap::new();
        let mut typed = toml::Table::new();
        for (k, v) in keys.iter().zip(f) {
            if !v.is_empty() {
                m.insert(k.clone(), v.split(';').map(str::to_string).collect());
                typed.insert(k.clone(), csv_value(v));
            }
        }
        rows.push((m, typed));
    }
    if rows.is_empty() {
        bail!("{}: the jobs file has no rows", path.display());
    }
    Ok(rows)
}

fn sha256_file(path: &Path) -> Result<String> {
    use sha2::Digest;
    use std::io::Read;
    let mut f =
        std::fs::File::open(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut h = sha2::Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(hex(&h.finalize()))
}

fn temp_dir_of(out: &Path, id: &str) -> PathBuf {
    out.join(format!(".{id}.tmp-{}", std::process::id()))
}

/// Run one job into a temporary folder, record it, rename it into place.
fn run_job(
    plan: &Plan,
    job: &PlannedJob,
    out: &Path,
    threads: usize,
    max_memory: Option<u64>,
) -> Result<JobRecord> {
    let final_dir = out.join(&job.id);
    let tmp = temp_dir_of(out, &job.id);
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).with_context(|| format!("{}: cannot create", tmp.display()))?;
    let result = (|| -> Result<JobRecord> {
        let start = Instant::now();
        let mut record = JobRecord {
            id: job.id.clone(),
            index: job.index,
            replicate: job.replicate,
            seed: job.seed,
            params: job.params.clone(),
            cempack_version: crate::VERSION.into(),
            command: plan.command.name().into(),
            solid_fraction: None,
            porosity: None,
            wc_ratio: None,
            cof_used: None,
            packing_fraction: None,
            coordination: None,
            particles: 0,
            seconds: 0.0,
            outputs: vec![],
            sha256: BTreeMap::new(),
        };
        match plan.command {
            JobCommand::Generate => {
                let mut o = generate_options(&plan.dir, job)?;
                o.seed = job.seed;
                o.out = tmp.clone();
                o.threads = threads;
                o.force = true;
                if let Some(m) = max_memory {
                    o.max_memory = Some(m.to_string());
                }
                let ctx = pipeline::Context {
                    base: Some(plan.dir.clone()),
                    record_dir: Some(final_dir.clone()),
                    ..pipeline::Context::new(&crate::progress::Silent)
                };
                let summary = pipeline::generate(&o, &ctx)?.summary;
                record.solid_fraction = Some(summary.solid_fraction);
                record.porosity = Some(summary.porosity);
                record.wc_ratio = Some(summary.wc_ratio);
                record.particles = summary.particles;
            }
            JobCommand::Pack => {
                let mut o = pack_options(&plan.dir, job)?;
                o.seed = job.seed;
                o.out = tmp.clone();
                o.threads = threads;
                let bed = pipeline::pack(&o, &crate::progress::Silent)?;
                record.packing_fraction = Some(bed.measures.packing_fraction_bulk);
                record.solid_fraction = record.packing_fraction;
                record.porosity = record.packing_fraction.map(|f| 1.0 - f);
                record.coordination = Some(bed.measures.coordination_mean);
                record.cof_used = Some(bed.params.cof);
                record.particles = bed.particles;
            }
        }
        let mut names: Vec<String> = std::fs::read_dir(&tmp)?
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n != "job.json" && !n.starts_with('.'))
            .collect();
        names.sort();
        for name in names {
            record
                .sha256
                .insert(name.clone(), sha256_file(&tmp.join(&name))?);
            record.outputs.push(format!("{}/{}", job.id, name));
        }
        record.seconds = start.elapsed().as_secs_f64();
        crate::io::atomic::write_file(&tmp.join("job.json"), |w| {
            serde_json::to_writer_pretty(&mut *w, &record)
                .map_err(|e| crate::Error::invalid("job", e.to_string()))?;
            Ok(())
        })?;
        if final_dir.exists() {
            std::fs::remove_dir_all(&final_dir)
                .with_context(|| format!("{}: cannot replace", final_dir.display()))?;
        }
        std::fs::rename(&tmp, &final_dir)
            .with_context(|| format!("{}: cannot rename into place", final_dir.display()))?;
        Ok(record)
    })();
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result
}

/// The record of a complete job folder whose parameters and version match the plan.
fn completed(out: &Path, job: &PlannedJob, command: JobCommand) -> Option<JobRecord> {
    let text = std::fs::read_to_string(out.join(&job.id).join("job.json")).ok()?;
    let r: JobRecord = serde_json::from_str(&text).ok()?;
    (r.params == job.params
        && r.seed == job.seed
        && r.cempack_version == crate::VERSION
        && r.command == command.name())
    .then_some(r)
}

fn failure_path(out: &Path, id: &str) -> PathBuf {
    out.join(format!("{id}.failed.txt"))
}

fn row_of(out: &Path, job: &PlannedJob, command: JobCommand) -> ManifestRow {
    let mut row = ManifestRow {
        index: job.index,
        id: job.id.clone(),
        status: "missing".into(),
        replicate: job.replicate,
        seed: job.seed,
        params: job.params.clone(),
        solid_fraction: None,
        porosity: None,
        wc_ratio: None,
        cof_used: None,
        packing_fraction: None,
        coordination: None,
        particles: None,
        seconds: None,
        outputs: vec![],
        sha256: BTreeMap::new(),
        error: None,
    };
    if let Some(r) = completed(out, job, command) {
        row.status = "done".into();
        row.solid_fraction = r.solid_fraction;
        row.porosity = r.porosity;
        row.wc_ratio = r.wc_ratio;
        row.cof_used = r.cof_used;
        row.packing_fraction = r.packing_fraction;
        row.coordination = r.coordination;
        row.particles = Some(r.particles);
        row.seconds = Some(r.seconds);
        row.outputs = r.outputs;
        row.sha256 = r.sha256;
    } else if let Ok(e) = std::fs::read_to_string(failure_path(out, &job.id)) {
        row.status = "failed".into();
        row.error = Some(e.trim().to_string());
    }
    row
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn write_manifest(out: &Path, stem: &str, m: &Manifest) -> Result<()> {
    let keys: std::collections::BTreeSet<String> = m
        .rows
        .iter()
        .flat_map(|r| r.params.keys().cloned())
        .collect();
    let opt = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
    crate::io::atomic::write_file(&out.join(format!("{stem}.csv")), |w| {
        use std::io::Write;
        let mut head = vec!["index", "id", "status", "replicate", "seed"]
            .into_iter()
            .map(String::from)
            .collect::<Vec<_>>();
        head.extend(keys.iter().cloned());
        head.extend(
            [
                "solid_fraction",
                "porosity",
                "wc_ratio",
                "cof_used",
                "packing_fraction",
                "coordination",
                "particles",
                "seconds",
                "outputs",
                "sha256",
                "error",
            ]
            .map(String::from),
        );
        writeln!(w, "{}", head.join(","))?;
        for r in &m.rows {
            let mut f = vec![
                r.index.to_string(),
                r.id.clone(),
                r.status.clone(),
                r.replicate.to_string(),
                r.seed.to_string(),
            ];
            for k in &keys {
                f.push(r.params.get(k).map(|v| v.join(";")).unwrap_or_default());
            }
            f.extend([
                opt(r.solid_fraction),
                opt(r.porosity),
                opt(r.wc_ratio),
                opt(r.cof_used),
                opt(r.packing_fraction),
                opt(r.coordination),
                r.particles.map(|p| p.to_string()).unwrap_or_default(),
                opt(r.seconds),
                r.outputs.join(";"),
                r.sha256
                    .iter()
                    .map(|(k, v)| format!("{k}:{v}"))
                    .collect::<Vec<_>>()
                    .join(";"),
                r.error.clone().unwrap_or_default(),
            ]);
            writeln!(
                w,
                "{}",
                f.iter().map(|x| csv_field(x)).collect::<Vec<_>>().join(",")
            )?;
        }
        Ok(())
    })?;
    crate::io::atomic::write_file(&out.join(format!("{stem}.json")), |w| {
        serde_json::to_writer_pretty(&mut *w, m)
            .map_err(|e| crate::Error::invalid("manifest", e.to_string()))?;
        Ok(())
    })?;
    Ok(())
}

fn slice_of(a: &BatchOptions) -> Result<Option<[usize; 2]>> {
    match (a.task_index, a.task_count) {
        (None, None) => Ok(None),
        (None, Some(n)) if a.merge || a.emit_slurm => Ok(Some([0, n])),
        (Some(i), Some(n)) => {
            if n == 0 || i >= n {
                bail!("--task-index {i} must be below --task-count {n}");
            }
            Ok(Some([i, n]))
        }
        (Some(_), None) => bail!("--task-index needs --task-count"),
        (None, Some(_)) => bail!("--task-count needs --task-index (or SLURM_ARRAY_TASK_ID)"),
    }
}

fn manifest_of(plan: &Plan, slice: Option<[usize; 2]>, rows: Vec<ManifestRow>) -> Manifest {
    Manifest {
        schema_version: 1,
        cempack_version: crate::VERSION.into(),
        plan: plan.path.display().to_string(),
        seed: plan.seed,
        replicates: plan.replicates,
        jobs: plan.jobs.len(),
        slice,
        rows,
    }
}

/// Run a batch: the plan's jobs (or the options' slice of them) not yet complete, the
/// manifest written beside them. Returns what a terminal shows on stdout: the job list
/// of a dry run, the SLURM script of `emit_slurm`, else nothing; progress and the end
/// report go to `progress`. Fails, after writing the manifest, when a job failed.
pub fn run(a: &BatchOptions, progress: &dyn Progress) -> Result<String> {
    use std::fmt::Write as _;
    let a = a.clone();
    let mut text = String::new();
    let plan = read_plan(&a.plan)?;
    if a.jobs == 0 || a.threads_per_job == 0 {
        bail!("--jobs and --threads-per-job must be at least 1");
    }
    let slice = slice_of(&a)?;
    if a.emit_slurm {
        return emit_slurm(&a, &plan, slice.map(|s| s[1]).unwrap_or(1));
    }
    if a.merge {
        merge(&a, &plan, progress)?;
        return Ok(text);
    }
    let mine: Vec<&PlannedJob> = plan
        .jobs
        .iter()
        .filter(|j| slice.map(|[i, n]| j.index % n == i).unwrap_or(true))
        .collect();
    let limit = match &a.max_memory {
        Some(s) => Some(pipeline::parse_memory(s)?),
        None => pipeline::available_memory(),
    };
    let per_job = limit.map(|l| l / a.jobs as u64);
    if a.dry_run {
        let mut total_s = 0.0;
        for j in &mine {
            let est = estimate(&plan, j)?;
            total_s += est.seconds;
            let _ = writeln!(
                text,
                "{:>5} {}  seed {}  ~{:.0} MB  ~{:.1} s  {}",
                j.index,
                j.id,
                j.seed,
                est.peak_bytes as f64 / 1e6,
                est.seconds,
                job_argv(&j.params)[1..].join(" ")
            );
        }
        let _ = writeln!(
            text,
            "{} jobs; ~{:.0} s of work, ~{:.0} s wall with --jobs {}",
            mine.len(),
            total_s,
            total_s / a.jobs as f64,
            a.jobs
        );
        return Ok(text);
    }
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create", a.out.display()))?;
    // Stale temporary folders of killed runs are never complete jobs: remove them.
    if let Ok(rd) = std::fs::read_dir(&a.out) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with('.')
                && name.contains(".tmp-")
                && mine
                    .iter()
                    .any(|j| name.starts_with(&format!(".{}.tmp-", j.id)))
            {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
    let todo: Vec<&PlannedJob> = mine
        .iter()
        .copied()
        .filter(|j| completed(&a.out, j, plan.command).is_none())
        .collect();
    let skipped = mine.len() - todo.len();
    let abort_after: Option<usize> = std::env::var("CEMPACK_BATCH_ABORT_AFTER")
        .ok()
        .and_then(|v| v.parse().ok());
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let failed = AtomicUsize::new(0);
    let running = AtomicUsize::new(0);
    let errors = Mutex::new(Vec::new());
    let bar = progress;
    let start = Instant::now();
    let report = |bar: &dyn Progress| {
        let d = done.load(Ordering::SeqCst);
        let f = failed.load(Ordering::SeqCst);
        let finished = d + f;
        let eta = if finished > 0 {
            start.elapsed().as_secs_f64() / finished as f64 * (todo.len() - finished) as f64
        } else {
            f64::NAN
        };
        bar.update(
            "batch",
            finished as u64,
            todo.len() as u64,
            &format!(
                "done {d}, failed {f}, running {}, skipped {skipped}, ~{eta:.0} s left",
                running.load(Ordering::SeqCst)
            ),
        );
    };
    std::thread::scope(|s| {
        for _ in 0..a.jobs.min(todo.len().max(1)) {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(job) = todo.get(k) else { break };
                running.fetch_add(1, Ordering::SeqCst);
                report(bar);
                let r = run_job(&plan, job, &a.out, a.threads_per_job, per_job);
                running.fetch_sub(1, Ordering::SeqCst);
                match r {
                    Ok(_) => {
                        let _ = std::fs::remove_file(failure_path(&a.out, &job.id));
                        let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                        if abort_after == Some(n) {
                            // Testing hook: die like a killed process, with other jobs mid-write.
                            std::process::abort();
                        }
                    }
                    Err(e) => {
                        failed.fetch_add(1, Ordering::SeqCst);
                        let msg = format!("{e:#}");
                        let _ =
                            crate::io::atomic::write_file(&failure_path(&a.out, &job.id), |w| {
                                use std::io::Write;
                                writeln!(w, "{msg}")?;
                                Ok(())
                            });
                        errors.lock().unwrap().push((job.id.clone(), msg));
                    }
                }
                report(bar);
            });
        }
    });
    let rows: Vec<ManifestRow> = mine
        .iter()
        .map(|j| row_of(&a.out, j, plan.command))
        .collect();
    let stem = match slice {
        Some([i, n]) => format!("manifest.slice-{i}-of-{n}"),
        None => "manifest".to_string(),
    };
    write_manifest(&a.out, &stem, &manifest_of(&plan, slice, rows))?;
    let errors = errors.into_inner().unwrap();
    progress.note(&format!(
        "{} jobs: {} run, {} already complete, {} failed; manifest {}",
        mine.len(),
        done.load(Ordering::SeqCst),
        skipped,
        errors.len(),
        a.out.join(format!("{stem}.csv")).display()
    ));
    if !errors.is_empty() {
        let each: Vec<String> = errors
            .iter()
            .map(|(id, e)| format!("job {id} failed: {e}"))
            .collect();
        bail!(
            "{}\n{} of {} jobs failed (see {})",
            each.join("\n"),
            errors.len(),
            mine.len(),
            a.out.join(format!("{stem}.csv")).display()
        );
    }
    Ok(text)
}

/// Memory and time of a job: the generator's estimate; for packing jobs a flat 200 MB
/// and 10 minutes (the engine's cost depends on how long the bed takes to settle).
fn estimate(plan: &Plan, j: &PlannedJob) -> Result<crate::generate::Estimate> {
    match plan.command {
        JobCommand::Generate => {
            let o = generate_options(&plan.dir, j)?;
            Ok(crate::generate::estimate(&pipeline::job_of(
                &o,
                Some(&plan.dir),
            )?)?)
        }
        JobCommand::Pack => Ok(crate::generate::Estimate {
            peak_bytes: 200_000_000,
            seconds: 600.0,
            particles: 0,
        }),
    }
}

fn merge(a: &BatchOptions, plan: &Plan, progress: &dyn Progress) -> Result<()> {
    let mut rows: BTreeMap<usize, ManifestRow> = BTreeMap::new();
    let mut found = 0;
    for e in std::fs::read_dir(&a.out)
        .with_context(|| format!("{}: cannot read", a.out.display()))?
        .flatten()
    {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with("manifest.slice-") && name.ends_with(".json") {
            found += 1;
            let m: Manifest = serde_json::from_str(&std::fs::read_to_string(e.path())?)
                .with_context(|| format!("{}: not a manifest", e.path().display()))?;
            if m.plan != plan.path.display().to_string() && m.jobs != plan.jobs.len() {
                bail!("{}: made from another plan", e.path().display());
            }
            for r in m.rows {
                rows.insert(r.index, r);
            }
        }
    }
    if found == 0 {
        bail!("{}: no manifest.slice-*.json to merge", a.out.display());
    }
    let missing: Vec<&str> = plan
        .jobs
        .iter()
        .filter(|j| !rows.contains_key(&j.index))
        .map(|j| j.id.as_str())
        .collect();
    if !missing.is_empty() {
        bail!(
            "{} of {} jobs are in no slice manifest (first: {}); run the missing slices first",
            missing.len(),
            plan.jobs.len(),
            missing[0]
        );
    }
    // Rows are re-read from the job folders, so the merged manifest matches the files.
    let rows: Vec<ManifestRow> = plan
        .jobs
        .iter()
        .map(|j| row_of(&a.out, j, plan.command))
        .collect();
    let bad = rows.iter().filter(|r| r.status != "done").count();
    write_manifest(&a.out, "manifest", &manifest_of(plan, None, rows))?;
    progress.note(&format!(
        "merged {found} slice manifests: {} jobs, {bad} not done; {}",
        plan.jobs.len(),
        a.out.join("manifest.csv").display()
    ));
    Ok(())
}

fn emit_slurm(a: &BatchOptions, plan: &Plan, tasks: usize) -> Result<String> {
    use std::fmt::Write as _;
    let mut t = String::new();
    let abs = |p: &Path| {
        std::fs::canonicalize(p)
            .unwrap_or_else(|_| std::env::current_dir().unwrap_or_default().join(p))
    };
    let mut mem = 0u64;
    let mut secs = 0.0f64;
    for j in &plan.jobs {
        let est = estimate(plan, j)?;
        mem = mem.max(est.peak_bytes);
        secs += est.seconds;
    }
    let per_task_jobs = plan.jobs.len().div_ceil(tasks);
    let minutes = ((secs / tasks as f64 / a.jobs as f64) * 3.0 / 60.0)
        .ceil()
        .max(10.0) as u64;
    let name = plan
        .path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "plan".into());
    let out = abs(&a.out);
    let _ = writeln!(t, "#!/bin/bash");
    let _ = writeln!(
        t,
        "# cempack batch as a SLURM job array: {} jobs in {tasks} tasks (~{per_task_jobs} each).",
        plan.jobs.len()
    );
    let _ = writeln!(t, "# Submit: sbatch this.sh; then, when all tasks are done: cempack batch {} --out {} --task-count {tasks} --merge", abs(&plan.path).display(), out.display());
    let _ = writeln!(t, "#SBATCH --job-name=cempack-{name}");
    let _ = writeln!(t, "#SBATCH --array=0-{}", tasks - 1);
    let _ = writeln!(t, "#SBATCH --cpus-per-task={}", a.jobs * a.threads_per_job);
    let _ = writeln!(
        t,
        "#SBATCH --mem={}M",
        (mem * a.jobs as u64).div_ceil(1 << 20) + 256
    );
    let _ = writeln!(t, "#SBATCH --time={minutes}");
    let _ = writeln!(t, "#SBATCH --output={}/slurm-%A_%a.log", out.display());
    let _ = writeln!(t, "set -euo pipefail");
    let _ = writeln!(
        t,
        "cempack batch {} --out {} --jobs {} --threads-per-job {} --task-index \"$SLURM_ARRAY_TASK_ID\" --task-count {tasks} --quiet",
        abs(&plan.path).display(),
        out.display(),
        a.jobs,
        a.threads_per_job
    );
    Ok(t)
}
