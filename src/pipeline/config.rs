//! Options from files: a `--config` TOML file, a JSON job, and the merge of a file's
//! options with flags given on the command line (`formats/config-toml.md`).
//!
//! A file is read straight into the typed options with serde, so a wrong type, an
//! unknown key or a duplicate key is an error naming the file, the line and the key,
//! and a value out of range is reported the same way by the options' `validate`.

use crate::error::{Error, Result};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::Path;

/// The line (1-based) on which `key` is set in TOML `text` (0 when it is not found).
///
/// ```
/// assert_eq!(cempack::pipeline::config::line_of("a = 1\nwc = -2\n", "wc"), 2);
/// ```
pub fn line_of(text: &str, key: &str) -> usize {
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

/// The 1-based line of byte offset `at` in `text`.
fn line_at(text: &str, at: usize) -> usize {
    text[..at.min(text.len())].matches('\n').count() + 1
}

/// The key set on line `line` of TOML `text` (the text before `=`), if any.
fn key_on(text: &str, line: usize) -> Option<String> {
    let l = text.lines().nth(line.checked_sub(1)?)?;
    let (k, _) = l.split_once('=')?;
    Some(k.trim().trim_matches('"').to_string())
}

/// Turn a TOML error on `text` from `path` into a parse error naming the line and key.
pub fn toml_error(e: &toml::de::Error, text: &str, path: &Path) -> Error {
    let line = e.span().map(|s| line_at(text, s.start)).unwrap_or(0);
    let message = e.message().trim().to_string();
    let field = message
        .strip_prefix("unknown field `")
        .and_then(|r| r.split('`').next())
        .map(str::to_string)
        .or_else(|| key_on(text, line))
        .unwrap_or_else(|| "toml".into());
    let message = if message.starts_with("unknown field") {
        format!(
            "unknown key; the keys are the command's flags without dashes ({})",
            message
                .split_once(", expected")
                .map(|x| x.1.trim())
                .unwrap_or("")
        )
    } else {
        message
    };
    Error::Parse {
        path: path.to_path_buf(),
        line,
        field,
        message,
    }
}

/// A range error from `validate` (`invalid --key VALUE: what`) located in a file: the
/// line of the key in `text`.
pub fn locate(e: Error, text: &str, path: &Path) -> Error {
    match e {
        Error::Invalid { field, message } if field.starts_with("--") => {
            let key = field[2..].split(' ').next().unwrap_or("").to_string();
            let value = field[2..].split_once(' ').map(|x| x.1).unwrap_or("");
            Error::Parse {
                path: path.to_path_buf(),
                line: line_of(text, &key),
                field: key,
                message: format!("{value}: {message}"),
            }
        }
        other => other,
    }
}

/// Read options of type `T` from TOML `text` (named `path` in errors).
///
/// ```
/// use cempack::pipeline::{config, GenerateOptions};
/// let o: GenerateOptions = config::from_toml("wc = 0.3\nsize = 40\n", "p.toml".as_ref()).unwrap();
/// assert_eq!(o.wc, Some(0.3));
/// let e = config::from_toml::<GenerateOptions>("wc = 0.3\ncolour = 1\n", "p.toml".as_ref()).unwrap_err();
/// assert!(e.to_string().starts_with("p.toml:2: colour: unknown key"), "{e}");
/// ```
pub fn from_toml<T: DeserializeOwned>(text: &str, path: &Path) -> Result<T> {
    toml::from_str(text).map_err(|e| toml_error(&e, text, path))
}

/// Read a TOML or JSON options file (by its extension: `.json` is JSON).
pub fn read_file<T: DeserializeOwned>(path: &Path) -> Result<(T, String)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    crate::io::text::check_text(&bytes, false).map_err(|e| e.in_file(path))?;
    let text = String::from_utf8_lossy(&bytes).into_owned();
    let value = if path.extension().is_some_and(|x| x == "json") {
        serde_json::from_str(&text)
            .map_err(|e| Error::parse(e.line(), "json", e.to_string()).in_file(path))?
    } else {
        from_toml(&text, path)?
    };
    Ok((value, text))
}

/// `base` with every field that `given` names (by its key, e.g. `solid-fraction`) taken
/// from `over`: how flags given on the command line override a config file field by
/// field.
///
/// ```
/// use cempack::pipeline::{config, GenerateOptions};
/// let file = GenerateOptions { wc: Some(0.45), seed: 7, ..Default::default() };
/// let flags = GenerateOptions { seed: 9, ..Default::default() };
/// let m = config::merge(&file, &flags, |k| k == "seed").unwrap();
/// assert_eq!((m.wc, m.seed), (Some(0.45), 9));
/// ```
pub fn merge<T: Serialize + DeserializeOwned>(
    base: &T,
    over: &T,
    given: impl Fn(&str) -> bool,
) -> Result<T> {
    let to_map = |v: &T| match serde_json::to_value(v) {
        Ok(serde_json::Value::Object(m)) => Ok(m),
        _ => Err(Error::invalid(
            "config",
            "options do not serialise to a map",
        )),
    };
    let mut m = to_map(base)?;
    for (k, v) in to_map(over)? {
        if given(&k) {
            m.insert(k, v);
        }
    }
    // Keys that are not serialised (force, the cache folder) come from `over` when given.
    let merged: T = serde_json::from_value(serde_json::Value::Object(m))
        .map_err(|e| Error::invalid("config", e.to_string()))?;
    Ok(merged)
}
