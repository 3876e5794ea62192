//! Geometry tables `<cement>-geom.csv`. Specification: `formats/shapes.md`.
//!
//! No header; one comma-separated row of 19 fields per shape: `name, xlow, xhi, ylow,
//! yhi, zlow, zhi, volume, surfarea, nsurfarea, diam, Itrace, Nnn, NGC, length, width,
//! thickness, nlength, nwidth` (lengths in um, volume in um^3, area in um^2). `name` is
//! the shape's coefficient file; `Nnn` (an integer 0..=30) is the degree of the
//! expansion used; every other field is a finite number; `volume` and `diam` are
//! positive. `diam` is the volume-equivalent diameter (6 volume / pi)^(1/3).
//!
//! ```text
//! cement140-anm-00001.dat,-13.7548,13.2840,-17.2859,18.8611,-18.8048,21.6055,12205.0735,3185.9851,1.243,28.56586,1.321,28,0.97941,43.740902,30.692957,22.619267,1.933790,1.356939
//! ```

use crate::error::{Error, Result};
use std::io::BufRead;

/// The numeric columns after `name`, in file order.
pub const COLUMNS: [&str; 18] = [
    "xlow",
    "xhi",
    "ylow",
    "yhi",
    "zlow",
    "zhi",
    "volume",
    "surfarea",
    "nsurfarea",
    "diam",
    "Itrace",
    "Nnn",
    "NGC",
    "length",
    "width",
    "thickness",
    "nlength",
    "nwidth",
];

/// One row of a geometry table.
#[derive(Debug, Clone, PartialEq)]
pub struct GeomRow {
    /// The coefficient file's name (`cement140-anm-00001.dat`).
    pub name: String,
    /// The 18 numeric columns in file order ([`COLUMNS`]); `Nnn` as a float.
    pub values: [f64; 18],
}

impl GeomRow {
    /// The value of column `name` (one of [`COLUMNS`]).
    ///
    /// ```
    /// let rows = cempack::shape::geom::read("s.dat,-1,1,-1,1,-1,1,4.19,12.6,1,2,1,0,1,2,2,2,1,1\n".as_bytes()).unwrap();
    /// assert_eq!(rows[0].get("diam"), Some(2.0));
    /// assert_eq!(rows[0].get("colour"), None);
    /// ```
    pub fn get(&self, name: &str) -> Option<f64> {
        COLUMNS
            .iter()
            .position(|c| *c == name)
            .map(|i| self.values[i])
    }

    /// Volume in um^3.
    ///
    /// ```
    /// let rows = cempack::shape::geom::read("s.dat,-1,1,-1,1,-1,1,4.19,12.6,1,2,1,0,1,2,2,2,1,1\n".as_bytes()).unwrap();
    /// assert_eq!(rows[0].volume(), 4.19);
    /// ```
    pub fn volume(&self) -> f64 {
        self.values[6]
    }

    /// Volume-equivalent diameter in um (the `diam` column).
    ///
    /// ```
    /// let rows = cempack::shape::geom::read("s.dat,-1,1,-1,1,-1,1,4.19,12.6,1,2,1,0,1,2,2,2,1,1\n".as_bytes()).unwrap();
    /// assert_eq!(rows[0].diam(), 2.0);
    /// ```
    pub fn diam(&self) -> f64 {
        self.values[9]
    }

    /// Degree of the expansion (`Nnn`).
    ///
    /// ```
    /// let rows = cempack::shape::geom::read("s.dat,-1,1,-1,1,-1,1,4.19,12.6,1,2,1,7,1,2,2,2,1,1\n".as_bytes()).unwrap();
    /// assert_eq!(rows[0].degree(), 7);
    /// ```
    pub fn degree(&self) -> usize {
        self.values[11] as usize
    }
}

/// Read a geometry table.
///
/// ```
/// let rows = cempack::shape::geom::read("s.dat,-1,1,-1,1,-1,1,4.19,12.6,1,2,1,0,1,2,2,2,1,1\n".as_bytes()).unwrap();
/// assert_eq!(rows[0].name, "s.dat");
/// let e = cempack::shape::geom::read("s.dat,-1,1,-1,1,-1,1,x,12.6,1,2,1,0,1,2,2,2,1,1\n".as_bytes()).unwrap_err();
/// assert!(e.to_string().contains("1: volume: `x` is not a number"));
/// ```
pub fn read<R: BufRead>(r: R) -> Result<Vec<GeomRow>> {
    let mut rows = Vec::new();
    for item in crate::io::text::nonblank_lines(r) {
        let (line, text) = item?;
        let f: Vec<&str> = text.split(',').map(str::trim).collect();
        if f.len() != 19 {
            return Err(Error::parse(
                line,
                "line",
                format!(
                    "expected 19 comma-separated fields (name and {}), found {}",
                    COLUMNS.join(", "),
                    f.len()
                ),
            ));
        }
        if f[0].is_empty() {
            return Err(Error::parse(line, "name", "the shape's name is empty"));
        }
        let mut values = [0.0; 18];
        for (i, col) in COLUMNS.iter().enumerate() {
            values[i] = crate::io::text::finite_number(line, col, f[i + 1])?;
        }
        let nnn = values[11];
        if nnn.fract() != 0.0 || !(0.0..=super::anm::MAX_DEGREE as f64).contains(&nnn) {
            return Err(Error::parse(
                line,
                "Nnn",
                format!(
                    "`{}` is not an integer in 0..={}",
                    f[12],
                    super::anm::MAX_DEGREE
                ),
            ));
        }
        for (i, col) in [(6, "volume"), (9, "diam")] {
            if values[i] <= 0.0 {
                return Err(Error::parse(
                    line,
                    col,
                    format!("`{}` is not positive", f[i + 1]),
                ));
            }
        }
        rows.push(GeomRow {
            name: f[0].to_string(),
            values,
        });
    }
    if rows.is_empty() {
        return Err(Error::parse(0, "file", "the geometry table has no rows"));
    }
    Ok(rows)
}
