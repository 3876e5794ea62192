//! Batch studies (`cempack batch PLAN.toml`): parameter studies, resumable, sliceable
//! for SLURM job arrays or GNU parallel. Plan and manifest specs:
//! `formats/batch-plan.md`, `formats/manifest.md`.
//!
//! A plan's `[generate]` or `[pack]` table and its `[sweep]` values are read into the
//! typed options of [`crate::pipeline`] with the same keys; each job calls
//! [`crate::pipeline::generate`] or [`crate::pipeline::pack`] on its own staging folder,
//! renamed into place when complete.

use crate::error::{Error, Result};
use crate::pipeline;
use crate::progress::Progress;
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

mod manifest;
mod plan;

use manifest::*;
use plan::*;

/// Options of a batch run (`cempack batch`).
#[derive(Debug, Clone)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct BatchOptions {
    /// The plan (TOML): a `[generate]` table of base options, a `[sweep]` table of arrays,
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
                o.force = true;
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

/// The jobs of a plan as `batch` reads and checks it (every job's options read and
/// resolved), running nothing: `(id, seed)` of each job in plan order. An error names
/// the plan's file, line and key.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("cempack-doc-plan-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let plan = dir.join("plan.toml");
/// std::fs::write(&plan, "replicates = 2\n[generate]\nsize = 30\n[sweep]\nwc = [0.4, 0.5]\n").unwrap();
/// let jobs = cempack::study::batch::plan_jobs(&plan).unwrap();
/// assert_eq!(jobs.len(), 4);
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn plan_jobs(plan: &Path) -> Result<Vec<(String, u64)>> {
    Ok(read_plan(plan)?
        .jobs
        .into_iter()
        .map(|j| (j.id, j.seed))
        .collect())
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
            pipeline::estimate(&o, Some(&plan.dir))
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
