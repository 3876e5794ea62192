//! Reading a batch plan (`formats/batch-plan.md`): its tables, its sweep and jobs
//! CSV, into typed jobs; each error names the plan's file, line and key.

use super::Context;
use crate::error::{Error, Result};
use crate::pipeline::{self, GenerateOptions, PackOptions};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Which command the jobs of a plan run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum JobCommand {
    Generate,
    Pack,
}

impl JobCommand {
    pub(super) fn name(self) -> &'static str {
        match self {
            JobCommand::Generate => "generate",
            JobCommand::Pack => "pack",
        }
    }

    /// The option keys of the command's typed options.
    pub(super) fn known_flags(self) -> Vec<String> {
        let value = match self {
            JobCommand::Generate => serde_json::to_value(GenerateOptions::default()),
            JobCommand::Pack => serde_json::to_value(PackOptions::default()),
        };
        let mut keys: Vec<String> = value
            .ok()
            .and_then(|v| v.as_object().map(|m| m.keys().cloned().collect()))
            .unwrap_or_default();
        keys.extend(["force".to_string(), "calibration-cache".to_string()]);
        // Former names are still read (serde aliases of the options).
        for (old, new) in pipeline::RENAMED_KEYS {
            if keys.iter().any(|k| k == new) {
                keys.push(old.to_string());
            }
        }
        keys
    }
}

/// Keys a plan may not set in [generate] or [sweep]: the batch owns them.
pub(super) const RESERVED: &[&str] = &[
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

/// The most jobs a plan may make (points x replicates), counted before they are made
/// (formats/limits.md, formats/batch-plan.md).
pub(super) const MAX_JOBS: usize = 10_000;

/// A point of a plan: the options as written (for names and records) and as typed values.
pub(super) type Point = (BTreeMap<String, Vec<String>>, toml::Table);

/// One planned job.
#[derive(Debug, Clone)]
pub(super) struct PlannedJob {
    pub(super) index: usize,
    pub(super) id: String,
    pub(super) replicate: u32,
    pub(super) seed: u64,
    /// Every option of the job (base and sweep), key -> value(s) as written.
    pub(super) params: BTreeMap<String, Vec<String>>,
    /// The same options as typed TOML values, what the job's options are read from.
    pub(super) values: toml::Table,
}

/// A parsed plan.
pub(super) struct Plan {
    pub(super) command: JobCommand,
    pub(super) path: PathBuf,
    pub(super) dir: PathBuf,
    pub(super) seed: u64,
    pub(super) replicates: u32,
    pub(super) jobs: Vec<PlannedJob>,
}

pub(super) fn line_of(text: &str, section: Option<&str>, key: &str) -> usize {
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

pub(super) fn scalar(v: &toml::Value) -> Option<String> {
    match v {
        toml::Value::String(s) => Some(s.clone()),
        toml::Value::Integer(i) => Some(i.to_string()),
        toml::Value::Float(f) => Some(f.to_string()),
        toml::Value::Boolean(b) => Some(b.to_string()),
        _ => None,
    }
}

/// Values of one option: scalars give one value, arrays (repeatable flags) several.
pub(super) fn values(v: &toml::Value) -> Option<Vec<String>> {
    match v {
        toml::Value::Array(a) => a.iter().map(scalar).collect(),
        other => scalar(other).map(|s| vec![s]),
    }
}

pub(super) fn slug(s: &str) -> String {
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
    // A path keeps only its file name: the last part between `/` or `\\` (each a
    // separator on every system, so that the name holds neither and this recursion is
    // one deep; `Path::file_name` on Unix kept a `\\`, and the recursion had no end).
    let base = if s.contains(['/', '\\']) {
        s.split(['/', '\\'])
            .rfind(|c| !c.is_empty() && *c != "." && *c != "..")
            .map(slug)
            .unwrap_or(t)
    } else {
        t
    };
    base.chars().take(24).collect()
}

pub(super) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

pub(super) fn canonical(params: &BTreeMap<String, Vec<String>>, replicate: u32) -> String {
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
pub(super) fn job_argv(params: &BTreeMap<String, Vec<String>>) -> Vec<String> {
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

pub(super) fn read_plan(path: &Path) -> Result<Plan> {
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
    // The jobs CSV and the line of each of its rows, for errors in a row's values.
    let mut csv_lines: Option<(PathBuf, Vec<usize>)> = None;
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
                let (rows, lines) = read_jobs_csv(&csv, &known)?;
                csv_rows = Some(rows);
                csv_lines = Some((csv.clone(), lines));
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
    // Counted before anything is materialised: a plan of a million jobs is refused at
    // once rather than built for minutes.
    let points_n: u128 = match &csv_rows {
        Some(rows) => rows.len() as u128,
        None => sweep.iter().map(|(_, v)| v.len() as u128).product(),
    };
    let jobs_n = points_n * replicates as u128;
    if jobs_n > MAX_JOBS as u128 {
        bail!(
            "{p}: the plan makes {jobs_n} jobs ({points_n} parameter points x {replicates} replicates); a plan may make at most {MAX_JOBS}: split it into several plans"
        );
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
    // (The replicates of a point share its options: the first one is checked.)
    for job in jobs.iter().filter(|j| j.replicate == 1) {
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
            if let Some((csv, lines)) = &csv_lines {
                let row = job.index / replicates.max(1) as usize;
                if let Some(line) = lines.get(row) {
                    bail!("{}:{line}: {key}: job {}: {msg}", csv.display(), job.id);
                }
            }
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
pub(super) fn csv_value(cell: &str) -> toml::Value {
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
pub(super) fn options_of<T: serde::de::DeserializeOwned + serde::Serialize + Default>(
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
pub(super) fn generate_options(_dir: &Path, job: &PlannedJob) -> crate::Result<GenerateOptions> {
    let o: GenerateOptions = options_of(job, &[])?;
    o.validate()?;
    Ok(o)
}

/// The pack options of a job.
pub(super) fn pack_options(_dir: &Path, job: &PlannedJob) -> crate::Result<PackOptions> {
    options_of(job, &[])
}

pub(super) fn read_jobs_csv(path: &Path, known: &[String]) -> Result<(Vec<Point>, Vec<usize>)> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the jobs file", path.display()))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let (header_at, header) = lines
        .next()
        .with_context(|| format!("{}: the jobs file is empty", path.display()))?;
    let keys: Vec<String> = header
        .split(',')
        .map(|k| k.trim().replace('_', "-"))
        .collect();
    for k in &keys {
        if RESERVED.contains(&k.as_str()) || !known.contains(k) {
            bail!(
                "{}:{}: {k}: not a flag of `cempack generate` a job may set",
                path.display(),
                header_at + 1
            );
        }
    }
    let mut rows = Vec::new();
    let mut at = Vec::new();
    for (i, l) in lines {
        at.push(i + 1);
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
    Ok((rows, at))
}

#[cfg(test)]
mod tests {
    /// Fuzz finding: a value with a `\` (a Windows path) recursed without end (a stack
    /// overflow) on Unix, where `\` is no separator of `Path`.
    #[test]
    fn slug_of_a_path_is_its_file_name() {
        assert_eq!(super::slug("C:\\data\\lab.psd"), "lab.psd");
        assert_eq!(super::slug("a\\b"), "b");
        assert_eq!(super::slug("dir/cement 140.psd"), "cement-140.psd");
        assert_eq!(super::slug("dir/"), "dir");
        assert_eq!(super::slug("-0.5"), "m0.5");
    }
}
