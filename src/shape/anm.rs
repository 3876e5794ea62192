//! Spherical-harmonic coefficient files `<cement>-anm-NNNNN.dat`. Specification:
//! `formats/shapes.md`.
//!
//! 961 non-blank lines `n m Re Im`, whitespace separated: the complex coefficient a_nm
//! for n = 0..30 and, within each n, m = n, n-1, ..., -n. Lengths in micrometres.
//! Every line must be present and in that order; numbers must be finite.
//!
//! ```text
//!    0   0       47.8073722994        0.0000000000
//!    1   1        1.2508647525       -0.9852248487
//!    1   0        0.3944055171        0.0000000000
//!    1  -1       -1.2508647525       -0.9852248487
//! ```

use crate::error::{Error, Result};
use std::io::BufRead;

/// Highest degree n of a coefficient file.
pub const MAX_DEGREE: usize = 30;

/// Coefficients in a file: (MAX_DEGREE + 1)^2 = 961.
pub const COUNT: usize = (MAX_DEGREE + 1) * (MAX_DEGREE + 1);

/// Index of a_nm in file order (n ascending, m from n down to -n): n^2 + n - m.
///
/// ```
/// use cempack::shape::anm::index;
/// assert_eq!(index(0, 0), 0);
/// assert_eq!(index(1, 1), 1);
/// assert_eq!(index(1, -1), 3);
/// assert_eq!(index(30, -30), 960);
/// ```
pub fn index(n: usize, m: i32) -> usize {
    ((n * n + n) as i64 - m as i64) as usize
}

/// Read one coefficient file: 961 `[Re, Im]` pairs in file order (see [`index`]).
///
/// ```
/// let mut text = String::new();
/// for n in 0..=30i32 { for m in (-n..=n).rev() { text += &format!("{n} {m} {} 0\n", (n == 0) as i32); } }
/// let a = cempack::shape::anm::read(text.as_bytes()).unwrap();
/// assert_eq!(a.len(), 961);
/// assert_eq!(a[0], [1.0, 0.0]);
/// let e = cempack::shape::anm::read("0 0 1 0\n1 0 1 0\n".as_bytes()).unwrap_err();
/// assert!(e.to_string().contains("expected n = 1, m = 1"));
/// ```
pub fn read<R: BufRead>(r: R) -> Result<Vec<[f64; 2]>> {
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(COUNT);
    let mut last = 0;
    for item in crate::io::text::nonblank_lines(r) {
        let (line, text) = item?;
        last = line;
        let k = out.len();
        if k == COUNT {
            return Err(Error::parse(
                line,
                "line",
                format!("more than {COUNT} coefficient lines (n = 0..{MAX_DEGREE})"),
            ));
        }
        let n = (k as f64).sqrt() as usize;
        let n = if (n + 1) * (n + 1) <= k { n + 1 } else { n };
        let m = n as i64 - (k - n * n) as i64;
        let f: Vec<&str> = text.split_whitespace().collect();
        if f.len() != 4 {
            return Err(Error::parse(
                line,
                "line",
                format!("expected `n m Re Im`, found {} fields", f.len()),
            ));
        }
        let want = |field: &str, s: &str, v: i64| -> Result<()> {
            let got: i64 = s
                .parse()
                .map_err(|_| Error::parse(line, field, format!("`{s}` is not an integer")))?;
            if got != v {
                return Err(Error::parse(
                    line,
                    field,
                    format!(
                        "{field} = {got} out of order: expected n = {n}, m = {m} \
                         (n = 0..{MAX_DEGREE}, m = n..-n)"
                    ),
                ));
            }
            Ok(())
        };
        want("n", f[0], n as i64)?;
        want("m", f[1], m)?;
        let mut v = [0.0; 2];
        for (j, field) in ["Re", "Im"].iter().enumerate() {
            v[j] = crate::io::text::finite_number(line, field, f[2 + j])?;
        }
        out.push(v);
    }
    if out.len() < COUNT {
        let k = out.len();
        let n = (k as f64).sqrt() as usize;
        let m = n as i64 - (k - n * n) as i64;
        return Err(Error::parse(
            last,
            "line",
            format!(
                "the file ends after {k} of {COUNT} coefficient lines (next: n = {n}, m = {m})"
            ),
        ));
    }
    Ok(out)
}
