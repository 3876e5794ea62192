//! The compact built-in form of a shape set, `src/tables/shapes-<set>.bin.gz`.
//! Specification: `formats/shapes.md`.
//!
//! A gzip stream of, all little-endian: the magic `CPSHAPES`, a `u32` version (1), a
//! `u32` shape count, the set name (`u16` length and UTF-8 bytes); then per shape its
//! name (`u16` length and bytes), the 18 numeric geometry columns as `f64`
//! ([`super::geom::COLUMNS`]; `Nnn` = N is the degree), and (N + 1)^2 `f32`: for n = 0..=N,
//! Re a_n0 then Re a_nm, Im a_nm for m = 1..=n. The negative orders follow from r being
//! real, a_n,-m = (-1)^m conj(a_nm), and Im a_n0 = 0: [`encode`] refuses a set that
//! breaks either (beyond 1e-9 of the largest coefficient).

use super::{GeomRow, Shape, ShapeSet};
use crate::error::{Error, Result};
use std::io::{Read, Write};

const MAGIC: &[u8; 8] = b"CPSHAPES";
const VERSION: u32 = 1;

/// Encode a set (every shape with its geometry row) as the gzip-compressed built-in form.
///
/// ```
/// let set = cempack::shape::read_set(std::path::Path::new("fixtures/shapes")).unwrap();
/// let bytes = cempack::shape::packed::encode(&set).unwrap();
/// let back = cempack::shape::packed::decode(&bytes).unwrap();
/// assert_eq!(back.len(), 3);
/// assert!((back.shapes[0].coefficient(1, 1)[0] - set.shapes[0].coefficient(1, 1)[0]).abs() < 1e-5);
/// ```
pub fn encode(set: &ShapeSet) -> Result<Vec<u8>> {
    let mut raw = Vec::new();
    raw.extend_from_slice(MAGIC);
    raw.extend_from_slice(&VERSION.to_le_bytes());
    raw.extend_from_slice(&(set.shapes.len() as u32).to_le_bytes());
    let put_str = |raw: &mut Vec<u8>, s: &str| {
        raw.extend_from_slice(&(s.len() as u16).to_le_bytes());
        raw.extend_from_slice(s.as_bytes());
    };
    put_str(&mut raw, &set.name);
    for s in &set.shapes {
        let bad = |m: String| Error::invalid(format!("shape {}", s.name), m);
        let g = s
            .geom
            .as_ref()
            .ok_or_else(|| bad("no geometry row".into()))?;
        if g.degree() != s.degree {
            return Err(bad(format!(
                "degree {} but Nnn {} in its row",
                s.degree,
                g.degree()
            )));
        }
        put_str(&mut raw, &s.name);
        for v in g.values {
            raw.extend_from_slice(&v.to_le_bytes());
        }
        let big = s
            .coeffs
            .iter()
            .flatten()
            .fold(0.0f64, |a, v| a.max(v.abs()));
        let tol = 1e-9 * big.max(1.0);
        for n in 0..=s.degree {
            let c0 = s.coefficient(n, 0);
            if c0[1].abs() > tol {
                return Err(bad(format!("Im a_{n},0 = {} is not 0", c0[1])));
            }
            raw.extend_from_slice(&(c0[0] as f32).to_le_bytes());
            for m in 1..=n as i32 {
                let c = s.coefficient(n, m);
                let d = s.coefficient(n, -m);
                let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
                if (d[0] - sign * c[0]).abs() > tol || (d[1] + sign * c[1]).abs() > tol {
                    return Err(bad(format!(
                        "a_{n},-{m} is not (-1)^m conj(a_{n},{m}): r would not be real"
                    )));
                }
                raw.extend_from_slice(&(c[0] as f32).to_le_bytes());
                raw.extend_from_slice(&(c[1] as f32).to_le_bytes());
            }
        }
    }
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    gz.write_all(&raw)?;
    Ok(gz.finish()?)
}

struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}

impl Cursor<'_> {
    fn take(&mut self, n: usize, what: &str) -> Result<&[u8]> {
        if self.b.len() - self.at < n {
            return Err(Error::parse(
                0,
                what,
                format!("the shape table ends at byte {} (truncated)", self.b.len()),
            ));
        }
        self.at += n;
        Ok(&self.b[self.at - n..self.at])
    }
    fn u16(&mut self, what: &str) -> Result<u16> {
        Ok(u16::from_le_bytes(
            self.take(2, what)?.try_into().expect("2 bytes"),
        ))
    }
    fn u32(&mut self, what: &str) -> Result<u32> {
        Ok(u32::from_le_bytes(
            self.take(4, what)?.try_into().expect("4 bytes"),
        ))
    }
    fn f64(&mut self, what: &str) -> Result<f64> {
        Ok(f64::from_le_bytes(
            self.take(8, what)?.try_into().expect("8 bytes"),
        ))
    }
    fn f32(&mut self, what: &str) -> Result<f64> {
        Ok(f32::from_le_bytes(self.take(4, what)?.try_into().expect("4 bytes")) as f64)
    }
    fn string(&mut self, what: &str) -> Result<String> {
        let n = self.u16(what)? as usize;
        String::from_utf8(self.take(n, what)?.to_vec())
            .map_err(|_| Error::parse(0, what, "not UTF-8"))
    }
}

/// Decode the gzip-compressed built-in form.
///
/// ```
/// assert!(cempack::shape::packed::decode(b"not gzip").is_err());
/// ```
pub fn decode(bytes: &[u8]) -> Result<ShapeSet> {
    let mut raw = Vec::new();
    flate2::read::GzDecoder::new(bytes)
        .read_to_end(&mut raw)
        .map_err(|e| Error::parse(0, "file", format!("not a gzip shape table: {e}")))?;
    let mut c = Cursor { b: &raw, at: 0 };
    if c.take(8, "magic")? != MAGIC {
        return Err(Error::parse(0, "magic", "not a cempack shape table"));
    }
    let v = c.u32("version")?;
    if v != VERSION {
        return Err(Error::parse(
            0,
            "version",
            format!("version {v}, expected {VERSION}"),
        ));
    }
    let count = c.u32("count")? as usize;
    let name = c.string("set name")?;
    let mut shapes = Vec::with_capacity(count.min(1 << 16));
    for _ in 0..count {
        let sname = c.string("shape name")?;
        let mut values = [0.0; 18];
        for v in values.iter_mut() {
            *v = c.f64("geometry")?;
        }
        let row = GeomRow {
            name: sname.clone(),
            values,
        };
        let nnn = values[11];
        if nnn.fract() != 0.0 || !(0.0..=super::anm::MAX_DEGREE as f64).contains(&nnn) {
            return Err(Error::parse(
                0,
                "Nnn",
                format!("{nnn} out of range ({sname})"),
            ));
        }
        let degree = nnn as usize;
        let mut coeffs = vec![[0.0; 2]; (degree + 1) * (degree + 1)];
        for n in 0..=degree {
            coeffs[super::anm::index(n, 0)] = [c.f32("coefficients")?, 0.0];
            for m in 1..=n as i32 {
                let re = c.f32("coefficients")?;
                let im = c.f32("coefficients")?;
                let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
                coeffs[super::anm::index(n, m)] = [re, im];
                coeffs[super::anm::index(n, -m)] = [sign * re, -sign * im];
            }
        }
        shapes.push(Shape::new(sname, &coeffs, degree, Some(row))?);
    }
    if c.at != raw.len() {
        return Err(Error::parse(0, "file", "bytes after the last shape"));
    }
    Ok(ShapeSet { name, shapes })
}
