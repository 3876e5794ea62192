//! Measured PSD tables. Specification: `formats/psd-table.md`.
//!
//! Two forms are read:
//!
//! - the **VCCTL** two-column form, no header: `diameter_um  mass_fraction` per line,
//!   differential (whitespace or tab separated), as in the VCCTL cement database;
//! - **lab exports** (CSV, TSV, semicolon or whitespace separated) with a header row that
//!   names a size column and a fraction column:
//!
//! ```text
//! Diameter (um),Cumulative passing (%)
//! 1,10
//! 10,60
//! 50,100
//! ```
//!
//! The size column's name holds `diameter`, `radius` or `size` and a unit (`um`, `µm`,
//! `micron`, `mm`); the fraction column's name says `differential` (or `fraction`,
//! `volume`, `mass`, `q3`), `passing` (or `undersize`, `cumulative`) or `retained` (or
//! `oversize`), optionally `number`/`count` for a number basis, and `%` for percent.
//! Lines starting with `#` are comments.

use crate::error::{Error, Result};
use crate::psd::Psd;
use std::io::BufRead;
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Cumulative {
    Differential,
    Passing,
    Retained,
}

fn split(line: &str) -> Vec<&str> {
    let t = line.trim();
    let d = if t.contains(',') {
        Some(',')
    } else if t.contains('\t') {
        Some('\t')
    } else if t.contains(';') {
        Some(';')
    } else {
        None
    };
    match d {
        Some(c) => t.split(c).map(str::trim).collect(),
        None => t.split_whitespace().collect(),
    }
}

fn words(name: &str) -> Vec<String> {
    name.to_lowercase()
        .split(|c: char| !(c.is_alphanumeric()))
        .filter(|w| !w.is_empty())
        .map(str::to_string)
        .collect()
}

/// The unit written in a column name (in parentheses or brackets, or the word after
/// the quantity), if any.
fn unit_of(name: &str) -> Option<String> {
    if let (Some(a), Some(b)) = (name.find(['(', '[']), name.rfind([')', ']'])) {
        if b > a {
            return Some(name[a + 1..b].trim().to_lowercase());
        }
    }
    let w = words(name);
    w.iter()
        .position(|x| x.starts_with("diam") || x.starts_with("radi") || x == "size")
        .and_then(|i| w.get(i + 1).cloned())
}

struct Header {
    size_col: usize,
    radius: bool,
    scale_um: f64,
    frac_col: usize,
    kind: Cumulative,
    number: bool,
    percent: bool,
}

fn parse_header(fields: &[&str], line: usize) -> Result<Header> {
    let size_col = fields
        .iter()
        .position(|f| {
            let w = words(f);
            w.iter()
                .any(|x| x.starts_with("diam") || x.starts_with("radi") || x == "size" || x == "x")
        })
        .ok_or_else(|| {
            Error::parse(
                line,
                "header",
                "no size column (a column named diameter, radius or size)",
            )
        })?;
    let name = fields[size_col];
    let radius = words(name).iter().any(|x| x.starts_with("radi"));
    let unit = unit_of(name).ok_or_else(|| {
        Error::parse(
            line,
            name,
            "the size column names no unit: write e.g. `diameter (um)` or `diameter_mm`",
        )
    })?;
    let scale_um = match unit.as_str() {
        "um" | "µm" | "μm" | "micron" | "microns" | "micrometre" | "micrometer" | "micrometres"
        | "micrometers" => 1.0,
        "mm" | "millimetre" | "millimeter" => 1000.0,
        "nm" => 1e-3,
        other => {
            return Err(Error::parse(
                line,
                name,
                format!("unknown unit `{other}`: use um, µm, micron, mm or nm"),
            ))
        }
    };
    let frac_col = (0..fields.len())
        .find(|&i| i != size_col && !fields[i].trim().is_empty())
        .ok_or_else(|| Error::parse(line, "header", "no fraction column"))?;
    let fname = fields[frac_col];
    let w = words(fname);
    let has = |keys: &[&str]| w.iter().any(|x| keys.iter().any(|k| x.starts_with(k)));
    let kind = if has(&["retain", "oversize"]) {
        Cumulative::Retained
    } else if has(&["passing", "undersize", "cumul", "cum"]) {
        Cumulative::Passing
    } else if has(&[
        "diff", "fraction", "frac", "volume", "vol", "mass", "weight", "q3", "q0", "number",
        "count", "percent", "channel", "pdf",
    ]) || fname.contains('%')
    {
        Cumulative::Differential
    } else {
        return Err(Error::parse(
            line,
            fname,
            "cannot tell what the fraction column holds: name it differential, cumulative passing or cumulative retained",
        ));
    };
    let number = has(&["number", "count", "q0"]);
    let percent = fname.contains('%') || has(&["percent", "pct"]);
    Ok(Header {
        size_col,
        radius,
        scale_um,
        frac_col,
        kind,
        number,
        percent,
    })
}

/// Read a PSD table (either form) from any reader.
///
/// ```
/// let p = cempack::io::psd_table::read("1.0\t0.25\n3.0\t0.75\n".as_bytes()).unwrap();
/// assert_eq!(p.points, vec![(1.0, 0.25), (3.0, 0.75)]);
/// let q = cempack::io::psd_table::read("radius_mm,cumulative passing\n0.001,0.5\n0.002,1.0\n".as_bytes()).unwrap();
/// assert_eq!(q.points[0], (2.0, 0.5));
/// ```
pub fn read<R: BufRead>(r: R) -> Result<Psd> {
    let mut header: Option<Header> = None;
    let mut rows: Vec<(f64, f64, usize)> = Vec::new();
    let mut seen_data = false;
    for (i, line) in r.lines().enumerate() {
        let n = i + 1;
        let line = line.map_err(|e| Error::parse(n, "line", format!("cannot read: {e}")))?;
        let t = line.trim().trim_start_matches('\u{feff}');
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let fields = split(t);
        let numeric = fields.iter().take(2).all(|f| f.parse::<f64>().is_ok());
        if !numeric && !seen_data && header.is_none() {
            header = Some(parse_header(&fields, n)?);
            continue;
        }
        seen_data = true;
        let (sc, fc) = header
            .as_ref()
            .map(|h| (h.size_col, h.frac_col))
            .unwrap_or((0, 1));
        let get = |k: usize, name: &str| -> Result<f64> {
            let s = fields.get(k).ok_or_else(|| {
                Error::parse(
                    n,
                    name,
                    format!("missing (expected at least {} columns)", k + 1),
                )
            })?;
            let v: f64 = s
                .parse()
                .map_err(|_| Error::parse(n, name, format!("`{s}` is not a number")))?;
            if !v.is_finite() {
                return Err(Error::parse(
                    n,
                    name,
                    format!("`{s}` is not a finite number"),
                ));
            }
            Ok(v)
        };
        let size = get(sc, "size")?;
        let frac = get(fc, "fraction")?;
        if size <= 0.0 {
            return Err(Error::parse(n, "size", format!("{size} must be positive")));
        }
        if frac < 0.0 {
            return Err(Error::parse(
                n,
                "fraction",
                format!("{frac} must not be negative"),
            ));
        }
        rows.push((size, frac, n));
    }
    if rows.is_empty() {
        return Err(Error::parse(0, "table", "the PSD table holds no data rows"));
    }
    let (kind, number) = header
        .as_ref()
        .map(|h| (h.kind, h.number))
        .unwrap_or((Cumulative::Differential, false));
    let mut pts: Vec<(f64, f64, usize)> = rows
        .into_iter()
        .map(|(s, f, n)| {
            let (scale, radius, pct) = header
                .as_ref()
                .map(|h| (h.scale_um, h.radius, h.percent))
                .unwrap_or((1.0, false, false));
            let d = s * scale * if radius { 2.0 } else { 1.0 };
            (d, if pct { f / 100.0 } else { f }, n)
        })
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut diff: Vec<(f64, f64)> = match kind {
        Cumulative::Differential => pts.iter().map(|p| (p.0, p.1)).collect(),
        Cumulative::Passing | Cumulative::Retained => {
            let passing: Vec<(f64, f64, usize)> = pts
                .iter()
                .map(|&(d, f, n)| {
                    (
                        d,
                        if kind == Cumulative::Retained {
                            1.0 - f
                        } else {
                            f
                        },
                        n,
                    )
                })
                .collect();
            let mut out = Vec::new();
            let mut prev = 0.0;
            let mut prev_d: Option<f64> = None;
            for &(d, f, n) in &passing {
                if f + 1e-9 < prev {
                    return Err(Error::parse(
                        n,
                        "fraction",
                        "cumulative values must not decrease with size",
                    ));
                }
                if f > 1.0 + 1e-6 {
                    return Err(Error::parse(
                        n,
                        "fraction",
                        format!("{f} exceeds 1 (mark percent columns with %)"),
                    ));
                }
                let at = prev_d.map(|p| (p * d).sqrt()).unwrap_or(d);
                out.push((at, (f - prev).max(0.0)));
                prev = f;
                prev_d = Some(d);
            }
            if let Some(last) = out.last_mut() {
                last.1 += (1.0 - prev).max(0.0);
            }
            out
        }
    };
    if number {
        for p in &mut diff {
            p.1 *= p.0.powi(3);
        }
    }
    Psd::new(diff)
}

/// Read a PSD table file; errors name the file.
///
/// ```no_run
/// let psd = cempack::io::psd_table::read_file("cement140.psd".as_ref()).unwrap();
/// ```
pub fn read_file(path: &Path) -> Result<Psd> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    super::text::check_text(&bytes, false).map_err(|e| e.in_file(path))?;
    read(bytes.as_slice()).map_err(|e| match e {
        Error::Invalid { field, message } => Error::Parse {
            path: path.to_path_buf(),
            line: 0,
            field,
            message,
        },
        e => e.in_file(path),
    })
}

/// A built-in measured PSD by name (`cement140`, `cement141`, `cement152`): the NIST
/// CCRL cements of the VCCTL database, embedded from `fixtures/`.
///
/// ```
/// let p = cempack::io::psd_table::builtin("cement140").unwrap();
/// assert!(p.points.len() > 40);
/// assert!(cempack::io::psd_table::builtin("cement999").is_none());
/// ```
pub fn builtin(name: &str) -> Option<Psd> {
    let text: &str = match name {
        "cement140" => include_str!("../../fixtures/cement140.psd"),
        "cement141" => include_str!("../../fixtures/cement141.psd"),
        "cement152" => include_str!("../../fixtures/cement152.psd"),
        _ => return None,
    };
    read(text.as_bytes()).ok()
}
