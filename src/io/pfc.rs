//! Clinker phase-fraction files (VCCTL `.pfc`).
//!
//! Full specification: `formats/pfc.md`. Four or six non-blank lines, each
//! `volume<whitespace>surface`: the volume fraction and the surface-area fraction of
//! C3S, C2S, C3A, C4AF and, on six-line files, K2SO4 and Na2SO4, as fractions of the
//! clinker. Each column must lie in [0, 1] and sum to 1 within [`SUM_TOLERANCE`].
//!
//! ```text
//! 0.6865  0.6878
//! 0.1611  0.1195
//! 0.0813  0.1107
//! 0.0711  0.0820
//! ```

use crate::error::{Error, Result};
use crate::phase::{PhaseId, C2S, C3A, C3S, C4AF, K2SO4, NA2SO4};
use std::io::BufRead;
use std::path::Path;

/// How far each column's sum may be from 1.
pub const SUM_TOLERANCE: f64 = 0.02;

/// The clinker phases of a `.pfc` file, in file order.
pub const PHASES: [PhaseId; 6] = [C3S, C2S, C3A, C4AF, K2SO4, NA2SO4];

/// Volume and surface-area fractions of the clinker phases.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseFractions {
    /// `(phase, volume_fraction, surface_fraction)` in file order; K2SO4 and Na2SO4
    /// are present (possibly 0) only when the file has six lines.
    pub rows: Vec<(PhaseId, f64, f64)>,
}

impl PhaseFractions {
    /// Volume fraction of `phase` (0 when absent).
    ///
    /// ```
    /// let f = cempack::io::pfc::read("0.7 0.7\n0.1 0.1\n0.1 0.1\n0.1 0.1\n".as_bytes()).unwrap();
    /// assert_eq!(f.volume(cempack::phase::C2S), 0.1);
    /// assert_eq!(f.volume(cempack::phase::K2SO4), 0.0);
    /// ```
    pub fn volume(&self, phase: PhaseId) -> f64 {
        self.rows
            .iter()
            .find(|r| r.0 == phase)
            .map(|r| r.1)
            .unwrap_or(0.0)
    }

    /// Surface-area fraction of `phase` (0 when absent).
    ///
    /// ```
    /// let f = cempack::io::pfc::read("0.7 0.6\n0.1 0.2\n0.1 0.1\n0.1 0.1\n".as_bytes()).unwrap();
    /// assert_eq!(f.surface(cempack::phase::C3S), 0.6);
    /// ```
    pub fn surface(&self, phase: PhaseId) -> f64 {
        self.rows
            .iter()
            .find(|r| r.0 == phase)
            .map(|r| r.2)
            .unwrap_or(0.0)
    }

    /// True when the file gives non-zero alkali sulfates.
    ///
    /// ```
    /// let f = cempack::io::pfc::read("0.7 0.7\n0.1 0.1\n0.1 0.1\n0.1 0.1\n".as_bytes()).unwrap();
    /// assert!(!f.has_alkali_sulfates());
    /// ```
    pub fn has_alkali_sulfates(&self) -> bool {
        self.volume(K2SO4) > 0.0 || self.volume(NA2SO4) > 0.0
    }
}

/// Read a `.pfc` file from any reader.
///
/// ```
/// let f = cempack::io::pfc::read("0.6865\t0.6878\n0.1611\t0.1195\n0.0813\t0.1107\n0.0711\t0.0820\n".as_bytes()).unwrap();
/// assert_eq!(f.rows.len(), 4);
/// let e = cempack::io::pfc::read("0.5 0.5\n0.1 0.1\n0.1 0.1\n0.1 0.1\n".as_bytes()).unwrap_err();
/// assert!(e.to_string().contains("sum"));
/// ```
pub fn read<R: BufRead>(r: R) -> Result<PhaseFractions> {
    let mut rows: Vec<(PhaseId, f64, f64)> = Vec::new();
    let mut last = 0;
    for item in crate::io::text::nonblank_lines(r) {
        let (n, line) = item?;
        let t = line.as_str();
        last = n;
        if rows.len() == 6 {
            return Err(Error::parse(
                n,
                "line",
                "more than 6 data lines (expected 4 or 6: C3S, C2S, C3A, C4AF[, K2SO4, Na2SO4])",
            ));
        }
        let phase = PHASES[rows.len()];
        let pname = crate::phase::name(phase);
        let fields: Vec<&str> = t.split_whitespace().collect();
        if fields.len() != 2 {
            return Err(Error::parse(
                n,
                "line",
                format!(
                    "expected `volume surface` for {pname}, found {} fields",
                    fields.len()
                ),
            ));
        }
        let mut vals = [0.0; 2];
        for (k, field) in ["volume", "surface"].iter().enumerate() {
            let s = fields[k];
            let v: f64 = s
                .parse()
                .map_err(|_| Error::parse(n, *field, format!("`{s}` ({pname}) is not a number")))?;
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::parse(
                    n,
                    *field,
                    format!("{v} ({pname}) is outside [0, 1]"),
                ));
            }
            vals[k] = v;
        }
        rows.push((phase, vals[0], vals[1]));
    }
    if rows.len() != 4 && rows.len() != 6 {
        return Err(Error::parse(
            last,
            "line",
            format!(
                "{} data lines; expected 4 (C3S, C2S, C3A, C4AF) or 6 (plus K2SO4, Na2SO4)",
                rows.len()
            ),
        ));
    }
    for (k, field) in ["volume", "surface"].iter().enumerate() {
        let sum: f64 = rows.iter().map(|r| if k == 0 { r.1 } else { r.2 }).sum();
        if (sum - 1.0).abs() > SUM_TOLERANCE {
            return Err(Error::parse(
                0,
                *field,
                format!("the {field} fractions sum to {sum:.4}, not 1 (tolerance {SUM_TOLERANCE})"),
            ));
        }
    }
    if rows[0].1 + rows[1].1 <= 0.0 {
        return Err(Error::parse(0, "volume", "no silicates (C3S + C2S is 0)"));
    }
    Ok(PhaseFractions { rows })
}

/// Read a `.pfc` file; errors name the file.
///
/// ```no_run
/// let f = cempack::io::pfc::read_file("cement140.pfc".as_ref()).unwrap();
/// ```
pub fn read_file(path: &Path) -> Result<PhaseFractions> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    super::text::check_text(&bytes, false).map_err(|e| e.in_file(path))?;
    read(bytes.as_slice()).map_err(|e| e.in_file(path))
}

/// Names of the built-in phase-fraction files (embedded from `fixtures/`).
pub const BUILTIN: &[&str] = &["cement140", "cement141", "cement152"];

/// A built-in `.pfc` by name (`cement140`, `cement141`, `cement152`).
///
/// ```
/// let f = cempack::io::pfc::builtin("cement152").unwrap();
/// assert!(f.has_alkali_sulfates());
/// assert!(cempack::io::pfc::builtin("cement999").is_none());
/// ```
pub fn builtin(name: &str) -> Option<PhaseFractions> {
    let text: &str = match name {
        "cement140" => include_str!("../../fixtures/cement140.pfc"),
        "cement141" => include_str!("../../fixtures/cement141.pfc"),
        "cement152" => include_str!("../../fixtures/cement152.pfc"),
        _ => return None,
    };
    read(text.as_bytes()).ok()
}
