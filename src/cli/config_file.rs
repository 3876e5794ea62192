//! `--config FILE.toml`: every flag of a command settable in a TOML file.
//!
//! Keys are the long flag names without the dashes (`solid-fraction = 0.45`,
//! `psd = "cement141"`, `phase = ["gypsum:0.05"]`, `force = true`). The file is turned
//! into arguments placed before the command line's own, so flags given on the command
//! line override the file. Unknown keys are errors naming the file and line.

use anyhow::{bail, Context};
use std::path::Path;

/// The line (1-based) on which `key` is set in `text`, for error messages.
fn line_of(text: &str, key: &str) -> usize {
    text.lines()
        .position(|l| {
            let t = l.trim_start();
            t.strip_prefix(key)
                .map(|r| r.trim_start().starts_with('='))
                .unwrap_or(false)
                || t.starts_with(&format!("\"{key}\""))
        })
        .map(|i| i + 1)
        .unwrap_or(0)
}

fn scalar(v: &toml::Value) -> Option<String> {
    match v {
        toml::Value::String(s) => Some(s.clone()),
        toml::Value::Integer(i) => Some(i.to_string()),
        toml::Value::Float(f) => Some(f.to_string()),
        _ => None,
    }
}

/// Turn the TOML file into command-line arguments for a command whose long flags are
/// `known` (relative paths in string values stay as written: PSD files are resolved
/// against the config's folder by the caller).
pub fn to_args(path: &Path, known: &[String]) -> anyhow::Result<Vec<String>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        let line = e
            .span()
            .map(|s| text[..s.start.min(text.len())].lines().count().max(1))
            .unwrap_or(0);
        anyhow::anyhow!("{}:{line}: {}", path.display(), e.message())
    })?;
    let mut args = Vec::new();
    for (key, value) in &table {
        let line = line_of(&text, key);
        let flag = key.replace('_', "-");
        if flag == "config" || !known.contains(&flag) {
            bail!(
                "{}:{line}: {key}: unknown key; the keys are the flags of the command without dashes ({})",
                path.display(),
                known.iter().filter(|k| *k != "config").cloned().collect::<Vec<_>>().join(", ")
            );
        }
        match value {
            toml::Value::Boolean(true) => args.push(format!("--{flag}")),
            toml::Value::Boolean(false) => {}
            toml::Value::Array(items) => {
                for it in items {
                    let s = scalar(it).with_context(|| {
                        format!(
                            "{}:{line}: {key}: array items must be strings or numbers",
                            path.display()
                        )
                    })?;
                    args.push(format!("--{flag}"));
                    args.push(s);
                }
            }
            other => {
                let s = scalar(other).with_context(|| {
                    format!(
                        "{}:{line}: {key}: expected a string, number, boolean or array",
                        path.display()
                    )
                })?;
                args.push(format!("--{flag}"));
                args.push(s);
            }
        }
    }
    Ok(args)
}

/// The long flag names of a clap command.
pub fn long_flags(cmd: &clap::Command) -> Vec<String> {
    cmd.get_arguments()
        .filter_map(|a| a.get_long().map(str::to_string))
        .collect()
}
