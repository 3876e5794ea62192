//! Two-point correlation files measured on SEM images (VCCTL `.sil`, `.c3s`, `.c3a`,
//! `.c4f`, `.alu`, `.k2o`, `.n2o`).
//!
//! Full specification: `formats/correlation.md`. In short: an optional first line
//! `Resolution: <um>`, then the count `N`, then `N` lines `r S(r)`, `r` a non-negative
//! distance in pixels of that resolution (1 um when the line is absent), starting at 0
//! and strictly increasing; `S(0)` is the area fraction of the phase, in (0, 1).
//!
//! ```text
//! 3
//! 0 0.356035
//! 1 0.290914
//! 2 0.251960
//! ```

use crate::error::{Error, Result};
use std::io::BufRead;
use std::path::Path;

/// A measured two-point correlation function S(r) of one phase.
#[derive(Debug, Clone, PartialEq)]
pub struct Correlation {
    /// Pixel size of the measurement in um (`Resolution:` line; 1.0 when absent).
    pub resolution_um: f64,
    /// `(r_um, S(r))` points, `r` already multiplied by the resolution; first `r` is 0.
    pub points: Vec<(f64, f64)>,
}

impl Correlation {
    /// The area (volume) fraction of the phase, S(0).
    ///
    /// ```
    /// let c = cempack::io::correlation::read("2\n0 0.4\n1 0.3\n".as_bytes()).unwrap();
    /// assert_eq!(c.s0(), 0.4);
    /// ```
    pub fn s0(&self) -> f64 {
        self.points[0].1
    }

    /// The normalised correlation `(S(r) - S0^2) / (S0 - S0^2)` at distance `r_um`,
    /// linearly interpolated; 1 at r = 0, 0 beyond the last measured distance.
    ///
    /// ```
    /// let c = cempack::io::correlation::read("2\n0 0.5\n2 0.25\n".as_bytes()).unwrap();
    /// assert_eq!(c.normalised(0.0), 1.0);
    /// assert!((c.normalised(1.0) - 0.5).abs() < 1e-12);
    /// assert_eq!(c.normalised(5.0), 0.0);
    /// ```
    pub fn normalised(&self, r_um: f64) -> f64 {
        let s0 = self.s0();
        let norm = |s: f64| (s - s0 * s0) / (s0 - s0 * s0);
        self.interpolate(r_um).map(norm).unwrap_or(0.0)
    }

    /// S(r) linearly interpolated at `r_um`, `None` beyond the last measured distance.
    ///
    /// ```
    /// let c = cempack::io::correlation::read("2\n0 0.5\n2 0.3\n".as_bytes()).unwrap();
    /// assert!((c.interpolate(1.0).unwrap() - 0.4).abs() < 1e-12);
    /// assert!(c.interpolate(2.5).is_none());
    /// assert!(c.interpolate(f64::NAN).is_none());
    /// ```
    pub fn interpolate(&self, r_um: f64) -> Option<f64> {
        let p = &self.points;
        if r_um.is_nan() {
            return None;
        }
        if r_um <= 0.0 {
            return Some(p[0].1);
        }
        let k = p.partition_point(|q| q.0 < r_um);
        if k >= p.len() {
            return None;
        }
        if p[k].0 == r_um {
            return Some(p[k].1);
        }
        let (a, b) = (p[k - 1], p[k]);
        let t = (r_um - a.0) / (b.0 - a.0);
        Some(a.1 + t * (b.1 - a.1))
    }

    /// The largest measured distance in um.
    ///
    /// ```
    /// let c = cempack::io::correlation::read("Resolution: 0.5\n2\n0 0.5\n4 0.3\n".as_bytes()).unwrap();
    /// assert_eq!(c.max_r_um(), 2.0);
    /// ```
    pub fn max_r_um(&self) -> f64 {
        self.points.last().map(|p| p.0).unwrap_or(0.0)
    }
}

use super::text::finite_number as number;

/// Read a correlation file from any reader. Blank lines are skipped; errors give the
/// 1-based line and the field (`resolution`, `count`, `r`, `S(r)`).
///
/// ```
/// let c = cempack::io::correlation::read("Resolution: 1.00\n2\n0 0.36\n1 0.29\n".as_bytes()).unwrap();
/// assert_eq!(c.points, vec![(0.0, 0.36), (1.0, 0.29)]);
/// let e = cempack::io::correlation::read("3\n0 0.36\n1 0.29\n".as_bytes()).unwrap_err();
/// assert!(e.to_string().contains("count"));
/// ```
pub fn read<R: BufRead>(r: R) -> Result<Correlation> {
    let mut resolution: Option<f64> = None;
    let mut count: Option<(usize, usize)> = None;
    let mut points: Vec<(f64, f64)> = Vec::new();
    let mut last_line = 0;
    for item in crate::io::text::nonblank_lines(r) {
        let (n, line) = item?;
        let t = line.as_str();
        last_line = n;
        if count.is_none() {
            if let Some(rest) = t.strip_prefix("Resolution:") {
                if resolution.is_some() || !points.is_empty() {
                    return Err(Error::parse(n, "resolution", "a second Resolution: line"));
                }
                let v = number(n, "resolution", rest.trim())?;
                if v <= 0.0 {
                    return Err(Error::parse(
                        n,
                        "resolution",
                        format!("{v} must be positive"),
                    ));
                }
                resolution = Some(v);
                continue;
            }
            let c: usize = t.parse().map_err(|_| {
                Error::parse(
                    n,
                    "count",
                    format!("`{t}` is not a non-negative integer count"),
                )
            })?;
            if c == 0 {
                return Err(Error::parse(n, "count", "the count must be at least 1"));
            }
            count = Some((c, n));
            continue;
        }
        let fields: Vec<&str> = t.split_whitespace().collect();
        if fields.len() != 2 {
            return Err(Error::parse(
                n,
                "line",
                format!(
                    "expected two numbers `r S(r)`, found {} fields",
                    fields.len()
                ),
            ));
        }
        let rv = number(n, "r", fields[0])?;
        let s = number(n, "S(r)", fields[1])?;
        if rv < 0.0 {
            return Err(Error::parse(n, "r", format!("{rv} must not be negative")));
        }
        match points.last() {
            None if rv != 0.0 => {
                return Err(Error::parse(
                    n,
                    "r",
                    format!("the first distance must be 0, not {rv}"),
                ));
            }
            Some(&(prev, _)) if rv <= prev => {
                return Err(Error::parse(
                    n,
                    "r",
                    format!("{rv} does not increase (previous {prev})"),
                ));
            }
            _ => {}
        }
        if !(0.0..=1.0).contains(&s) {
            return Err(Error::parse(n, "S(r)", format!("{s} is outside [0, 1]")));
        }
        if points.is_empty() && (s <= 0.0 || s >= 1.0) {
            return Err(Error::parse(
                n,
                "S(r)",
                format!(
                    "S(0) = {s} is the phase's area fraction and must lie strictly between 0 and 1"
                ),
            ));
        }
        if let Some(&(_, s0)) = points.first() {
            if s > s0 + 1e-9 {
                return Err(Error::parse(
                    n,
                    "S(r)",
                    format!("{s} exceeds S(0) = {s0} (a two-point correlation never does)"),
                ));
            }
        }
        points.push((rv, s));
    }
    let Some((c, cline)) = count else {
        return Err(Error::parse(
            last_line,
            "count",
            "the file holds no count line",
        ));
    };
    if points.len() != c {
        return Err(Error::parse(
            cline,
            "count",
            format!(
                "the count says {c} points but the file holds {}",
                points.len()
            ),
        ));
    }
    let res = resolution.unwrap_or(1.0);
    for p in &mut points {
        p.0 *= res;
    }
    Ok(Correlation {
        resolution_um: res,
        points,
    })
}

/// Read a correlation file; errors name the file.
///
/// ```no_run
/// let c = cempack::io::correlation::read_file("cement140.sil".as_ref()).unwrap();
/// ```
pub fn read_file(path: &Path) -> Result<Correlation> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    super::text::check_text(&bytes, false).map_err(|e| e.in_file(path))?;
    read(bytes.as_slice()).map_err(|e| e.in_file(path))
}

/// Write a correlation file in the form [`read`] accepts (a `Resolution:` line, the
/// count, then `r S(r)` with `r` in pixels and S to 6 decimals).
///
/// ```
/// let c = cempack::io::correlation::read("2\n0 0.5\n1 0.3\n".as_bytes()).unwrap();
/// let mut out = Vec::new();
/// cempack::io::correlation::write(&mut out, &c).unwrap();
/// assert_eq!(String::from_utf8(out).unwrap(), "Resolution: 1.00\n2\n0 0.500000\n1 0.300000\n");
/// ```
pub fn write<W: std::io::Write>(w: &mut W, c: &Correlation) -> Result<()> {
    writeln!(w, "Resolution: {:.2}", c.resolution_um)?;
    writeln!(w, "{}", c.points.len())?;
    for &(r, s) in &c.points {
        let px = r / c.resolution_um;
        if (px - px.round()).abs() < 1e-9 {
            writeln!(w, "{} {s:.6}", px.round() as i64)?;
        } else {
            writeln!(w, "{px} {s:.6}")?;
        }
    }
    Ok(())
}
