//! The records of a batch run: each job's `job.json` and the manifest of the whole
//! plan (`formats/manifest.md`), in JSON and CSV.

use super::plan::{hex, JobCommand, Plan, PlannedJob};
use super::BatchOptions;
use super::Context;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The job record `job.json` in each job folder.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(super) struct JobRecord {
    pub(super) id: String,
    pub(super) index: usize,
    pub(super) replicate: u32,
    pub(super) seed: u64,
    pub(super) params: BTreeMap<String, Vec<String>>,
    pub(super) cempack_version: String,
    pub(super) command: String,
    pub(super) solid_fraction: Option<f64>,
    pub(super) porosity: Option<f64>,
    pub(super) wc_ratio: Option<f64>,
    pub(super) cof_used: Option<f64>,
    pub(super) packing_fraction: Option<f64>,
    pub(super) coordination: Option<f64>,
    pub(super) particles: usize,
    pub(super) seconds: f64,
    pub(super) outputs: Vec<String>,
    pub(super) sha256: BTreeMap<String, String>,
}

/// A row of the manifest.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(super) struct ManifestRow {
    pub(super) index: usize,
    pub(super) id: String,
    pub(super) status: String,
    pub(super) replicate: u32,
    pub(super) seed: u64,
    pub(super) params: BTreeMap<String, Vec<String>>,
    pub(super) solid_fraction: Option<f64>,
    pub(super) porosity: Option<f64>,
    pub(super) wc_ratio: Option<f64>,
    pub(super) cof_used: Option<f64>,
    pub(super) packing_fraction: Option<f64>,
    pub(super) coordination: Option<f64>,
    pub(super) particles: Option<usize>,
    pub(super) seconds: Option<f64>,
    pub(super) outputs: Vec<String>,
    pub(super) sha256: BTreeMap<String, String>,
    pub(super) error: Option<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct Manifest {
    pub(super) schema_version: u32,
    pub(super) cempack_version: String,
    pub(super) plan: String,
    pub(super) seed: u64,
    pub(super) replicates: u32,
    pub(super) jobs: usize,
    pub(super) slice: Option<[usize; 2]>,
    pub(super) rows: Vec<ManifestRow>,
}

pub(super) fn sha256_file(path: &Path) -> Result<String> {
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

/// The record of a complete job folder whose parameters and version match the plan.
pub(super) fn completed(out: &Path, job: &PlannedJob, command: JobCommand) -> Option<JobRecord> {
    let text = std::fs::read_to_string(out.join(&job.id).join("job.json")).ok()?;
    let r: JobRecord = serde_json::from_str(&text).ok()?;
    (r.params == job.params
        && r.seed == job.seed
        && r.cempack_version == crate::VERSION
        && r.command == command.name())
    .then_some(r)
}

pub(super) fn failure_path(out: &Path, id: &str) -> PathBuf {
    out.join(format!("{id}.failed.txt"))
}

pub(super) fn row_of(out: &Path, job: &PlannedJob, command: JobCommand) -> ManifestRow {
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

pub(super) fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

pub(super) fn write_manifest(out: &Path, stem: &str, m: &Manifest) -> Result<()> {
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

pub(super) fn slice_of(a: &BatchOptions) -> Result<Option<[usize; 2]>> {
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

pub(super) fn manifest_of(
    plan: &Plan,
    slice: Option<[usize; 2]>,
    rows: Vec<ManifestRow>,
) -> Manifest {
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
