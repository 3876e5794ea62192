//! Real cement grain shapes: spherical-harmonic expansions measured by X-ray
//! tomography (NIST; the shape sets VCCTL's genmic and THAMES' micgen place), their
//! voxel bodies at any resolution, size and orientation, and a cache of bodies.
//! Specification of the files: `formats/shapes.md`.
//!
//! A shape set is a folder holding a geometry table `<set>-geom.csv` ([`geom`]: one row
//! per shape, with its volume, surface, degree `Nnn`, ...) and one coefficient file per
//! row ([`anm`]: the complex a_nm, n = 0..30, m = n..-n). The surface about the centre is
//!
//! r(theta, phi) = Re( sum_{n <= Nnn} sum_m a_nm Y_n^m(theta, phi) )
//!
//! with Y_n^m the orthonormal complex spherical harmonics with the Condon-Shortley phase,
//! Y_n^m = sqrt((2n+1)/(4 pi) (n-m)!/(n+m)!) P_n^m(cos theta) e^{i m phi} and
//! Y_n^{-m} = (-1)^m conj(Y_n^m) (micgen's convention, checked against the tables' volume
//! column by the tests).
//!
//! Two built-in sets (cement140 and cement152, 200 shapes each) are embedded
//! ([`builtin`]) in a compact binary form ([`packed`]); [`read_set`] reads a user folder
//! in the original layout.
//!
//! **Voxel bodies** ([`Shape::body`]): every a_nm is scaled by
//! cube_root(target volume / shape volume) as micgen does (the shape volume is the
//! exact integral of r^3 / 3 over the sphere, [`Shape::volume`]); the body's centre is the
//! centre of voxel (0, 0, 0), and voxel (i, j, k) is in the body when its centre p =
//! h (i, j, k) (h in um/voxel), turned back by the inverse of the orientation R
//! (q = R^T p), lies at |q| <= r(q). So orientations rotate the sampling directions,
//! and the body is the shape turned by R. r is read from a precomputed grid
//! ([`RadiusGrid`]: 257 polar by 512 azimuthal angles, bilinear), not summed per voxel;
//! its largest error against the exact sum is below 0.5 % of the mean radius on the
//! shipped shapes (tested).

pub mod anm;
pub mod body;
pub mod geom;
pub mod packed;

pub use body::{Body, Ellipsoid, Rotation};
pub use geom::GeomRow;

use crate::error::{Error, Result};
use std::collections::HashMap;
use std::f64::consts::PI;
use std::path::Path;
use std::sync::{Arc, OnceLock};

/// Names of the built-in shape sets.
pub const BUILTIN: [&str; 2] = ["cement140", "cement152"];

/// Orientations a real-shape grain draws from (each a rotation uniform over SO(3),
/// [`BodyCache::rotation`]): bounded so that bodies are reused across a paste.
pub const ORIENTATIONS: u32 = 64;

/// Polar angles of the radius grid (0 to pi inclusive).
pub const GRID_THETA: usize = 257;
/// Azimuthal angles of the radius grid (0 to 2 pi exclusive).
pub const GRID_PHI: usize = 512;

/// One shape: its coefficients up to its degree, and its geometry row when it has one.
#[derive(Debug, Clone)]
pub struct Shape {
    /// Name (the coefficient file's name for measured shapes).
    pub name: String,
    /// Degree of the expansion used (`Nnn`).
    pub degree: usize,
    /// The geometry table row (None for parametric shapes).
    pub geom: Option<GeomRow>,
    coeffs: Vec<[f64; 2]>,
    grid: OnceLock<Arc<RadiusGrid>>,
    volume: OnceLock<f64>,
}

/// r(theta, phi) of a shape precomputed on a (theta, phi) grid, read bilinearly. Values
/// are held as 16-bit fractions of the largest (a step of 1.5e-5 of it: 256 KB a shape
/// instead of 1 MB), so that a set of 200 shapes takes about 50 MB.
#[derive(Debug, Clone)]
pub struct RadiusGrid {
    r: Vec<u16>,
    max: f64,
}

impl RadiusGrid {
    /// r in the direction of `q` (any length; +z is theta = 0, phi from +x towards +y).
    ///
    /// ```
    /// let s = cempack::shape::Shape::sphere(3.0);
    /// assert!((s.grid().radius([1.0, 2.0, -0.5]) - 3.0).abs() < 1e-9);
    /// ```
    pub fn radius(&self, q: [f64; 3]) -> f64 {
        let rho = (q[0] * q[0] + q[1] * q[1]).sqrt();
        let theta = rho.atan2(q[2]);
        let mut phi = q[1].atan2(q[0]);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let t = theta * ((GRID_THETA - 1) as f64 / PI);
        let i = (t as usize).min(GRID_THETA - 2);
        let ft = t - i as f64;
        let p = phi * (GRID_PHI as f64 / (2.0 * PI));
        let j = (p as usize).min(GRID_PHI - 1);
        let fp = p - j as f64;
        let j1 = (j + 1) % GRID_PHI;
        let row0 = &self.r[i * GRID_PHI..(i + 1) * GRID_PHI];
        let row1 = &self.r[(i + 1) * GRID_PHI..(i + 2) * GRID_PHI];
        let v = |x: u16| x as f64;
        let a = v(row0[j]) + fp * (v(row0[j1]) - v(row0[j]));
        let b = v(row1[j]) + fp * (v(row1[j1]) - v(row1[j]));
        (a + ft * (b - a)) * (self.max / 65535.0)
    }

    /// The largest grid value (um): no interpolated r exceeds it.
    ///
    /// ```
    /// assert!((cempack::shape::Shape::sphere(2.0).grid().max() - 2.0).abs() < 1e-9);
    /// ```
    pub fn max(&self) -> f64 {
        self.max
    }
}

/// Orthonormal associated Legendre values P̄_n^m(x) (with the Condon-Shortley phase),
/// index n (n + 1) / 2 + m for 0 <= m <= n <= nmax.
fn legendre(x: f64, nmax: usize) -> Vec<f64> {
    let idx = |n: usize, m: usize| n * (n + 1) / 2 + m;
    let mut p = vec![0.0; idx(nmax, nmax) + 1];
    let s = (1.0 - x * x).max(0.0).sqrt();
    p[0] = (1.0 / (4.0 * PI)).sqrt();
    for m in 1..=nmax {
        p[idx(m, m)] = -((2 * m + 1) as f64 / (2 * m) as f64).sqrt() * s * p[idx(m - 1, m - 1)];
    }
    for m in 0..nmax {
        p[idx(m + 1, m)] = ((2 * m + 3) as f64).sqrt() * x * p[idx(m, m)];
        for n in m + 2..=nmax {
            let (nf, mf) = (n as f64, m as f64);
            let a = ((4.0 * nf * nf - 1.0) / (nf * nf - mf * mf)).sqrt();
            let b = (((nf - 1.0).powi(2) - mf * mf) / (4.0 * (nf - 1.0).powi(2) - 1.0)).sqrt();
            p[idx(n, m)] = a * (x * p[idx(n - 1, m)] - b * p[idx(n - 2, m)]);
        }
    }
    p
}

/// Gauss-Legendre nodes and weights on [-1, 1].
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
            let dx = p1 / dp;
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        out.push((x, 2.0 / ((1.0 - x * x) * dp * dp)));
    }
    out
}

impl Shape {
    /// A shape from its coefficients in file order ([`anm::index`]) up to `degree`
    /// (longer slices are cut there).
    ///
    /// ```
    /// let a00 = (4.0 * std::f64::consts::PI).sqrt();
    /// let s = cempack::shape::Shape::new("unit", &[[a00, 0.0]], 0, None).unwrap();
    /// assert!((s.radius_exact(1.0, 2.0) - 1.0).abs() < 1e-12);
    /// assert!(cempack::shape::Shape::new("x", &[[1.0, 0.0]], 1, None).is_err());
    /// ```
    pub fn new(
        name: impl Into<String>,
        coeffs: &[[f64; 2]],
        degree: usize,
        geom: Option<GeomRow>,
    ) -> Result<Shape> {
        let name = name.into();
        let k = (degree + 1) * (degree + 1);
        if degree > anm::MAX_DEGREE || coeffs.len() < k {
            return Err(Error::invalid(
                format!("shape {name}"),
                format!(
                    "degree {degree} needs {k} coefficients (at most degree {}), {} given",
                    anm::MAX_DEGREE,
                    coeffs.len()
                ),
            ));
        }
        if coeffs[..k].iter().flatten().any(|v| !v.is_finite()) || coeffs[0][0] <= 0.0 {
            return Err(Error::invalid(
                format!("shape {name}"),
                "coefficients must be finite and a_00 positive",
            ));
        }
        Ok(Shape {
            name,
            degree,
            geom,
            coeffs: coeffs[..k].to_vec(),
            grid: OnceLock::new(),
            volume: OnceLock::new(),
        })
    }

    /// A sphere of `radius` um (a_00 = radius sqrt(4 pi)).
    ///
    /// ```
    /// let s = cempack::shape::Shape::sphere(2.0);
    /// assert!((s.volume() - 32.0 / 3.0 * std::f64::consts::PI).abs() < 1e-9);
    /// ```
    pub fn sphere(radius: f64) -> Shape {
        Shape::new("sphere", &[[radius * (4.0 * PI).sqrt(), 0.0]], 0, None)
            .expect("a positive radius")
    }

    /// The coefficient a_nm as `[Re, Im]` (0 above the degree).
    ///
    /// ```
    /// let s = cempack::shape::Shape::sphere(1.0);
    /// assert_eq!(s.coefficient(1, -1), [0.0, 0.0]);
    /// ```
    pub fn coefficient(&self, n: usize, m: i32) -> [f64; 2] {
        if n > self.degree || m.unsigned_abs() as usize > n {
            return [0.0, 0.0];
        }
        self.coeffs[anm::index(n, m)]
    }

    /// Coefficients of r(theta, .) = sum_m A_m cos(m phi) + B_m sin(m phi) at x = cos theta.
    fn row(&self, x: f64) -> (Vec<f64>, Vec<f64>) {
        let nmax = self.degree;
        let p = legendre(x, nmax);
        let (mut a, mut b) = (vec![0.0; nmax + 1], vec![0.0; nmax + 1]);
        for n in 0..=nmax {
            let base = n * (n + 1) / 2;
            a[0] += p[base] * self.coeffs[anm::index(n, 0)][0];
            for m in 1..=n {
                let pm = p[base + m];
                let c = self.coeffs[anm::index(n, m as i32)];
                let d = self.coeffs[anm::index(n, -(m as i32))];
                let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
                a[m] += pm * (c[0] + sign * d[0]);
                b[m] += pm * (sign * d[1] - c[1]);
            }
        }
        (a, b)
    }

    /// r(theta, phi) in um by the exact sum over n <= degree (slow: for checks).
    ///
    /// ```
    /// assert!((cempack::shape::Shape::sphere(5.0).radius_exact(0.3, 4.0) - 5.0).abs() < 1e-12);
    /// ```
    pub fn radius_exact(&self, theta: f64, phi: f64) -> f64 {
        let (a, b) = self.row(theta.cos());
        let mut r = a[0];
        for m in 1..a.len() {
            let (s, c) = (m as f64 * phi).sin_cos();
            r += a[m] * c + b[m] * s;
        }
        r
    }

    /// The volume enclosed, integral of r^3 / 3 over the sphere (um^3), exact for the
    /// expansion (64 Gauss-Legendre nodes in cos theta by 128 azimuths). Cached.
    ///
    /// ```
    /// let v = cempack::shape::Shape::sphere(1.0).volume();
    /// assert!((v - 4.0 / 3.0 * std::f64::consts::PI).abs() < 1e-12);
    /// ```
    pub fn volume(&self) -> f64 {
        *self.volume.get_or_init(|| {
            const K: usize = 128;
            // sin and cos of m phi_j, once for every ring
            let trig: Vec<Vec<(f64, f64)>> = (0..K)
                .map(|j| {
                    let phi = 2.0 * PI * j as f64 / K as f64;
                    (0..=self.degree)
                        .map(|m| (m as f64 * phi).sin_cos())
                        .collect()
                })
                .collect();
            let mut v = 0.0;
            for (x, w) in gauss_legendre(64) {
                let (a, b) = self.row(x);
                let mut ring = 0.0;
                for t in &trig {
                    let mut r = a[0];
                    for m in 1..a.len() {
                        let (s, c) = t[m];
                        r += a[m] * c + b[m] * s;
                    }
                    ring += r.max(0.0).powi(3) / 3.0;
                }
                v += w * ring * (2.0 * PI / K as f64);
            }
            v
        })
    }

    /// The radius grid (built on first use and cached).
    ///
    /// ```
    /// let s = cempack::shape::Shape::sphere(4.0);
    /// assert!((s.grid().radius([0.0, 0.0, 1.0]) - 4.0).abs() < 1e-9);
    /// ```
    pub fn grid(&self) -> &RadiusGrid {
        self.grid.get_or_init(|| {
            use realfft::num_complex::Complex64;
            let mut planner = realfft::RealFftPlanner::<f64>::new();
            let c2r = planner.plan_fft_inverse(GRID_PHI);
            let mut spec = c2r.make_input_vec();
            let mut out = c2r.make_output_vec();
            let mut r = Vec::with_capacity(GRID_THETA * GRID_PHI);
            for i in 0..GRID_THETA {
                let theta = PI * i as f64 / (GRID_THETA - 1) as f64;
                let (a, b) = self.row(theta.cos());
                spec.iter_mut().for_each(|c| *c = Complex64::new(0.0, 0.0));
                spec[0] = Complex64::new(a[0], 0.0);
                for m in 1..a.len() {
                    spec[m] = Complex64::new(a[m] / 2.0, -b[m] / 2.0);
                }
                c2r.process(&mut spec, &mut out)
                    .expect("a Hermitian spectrum of the planned length");
                r.extend_from_slice(&out);
            }
            let max = r.iter().cloned().fold(0.0, f64::max);
            let q = if max > 0.0 { 65535.0 / max } else { 0.0 };
            let r = r.iter().map(|&x| (x.max(0.0) * q).round() as u16).collect();
            Arc::new(RadiusGrid { r, max })
        })
    }

    /// The scale factor cube_root(target / volume) that gives `target_um3`.
    ///
    /// ```
    /// let s = cempack::shape::Shape::sphere(1.0);
    /// assert!((s.scale_for(8.0 * s.volume()) - 2.0).abs() < 1e-12);
    /// ```
    pub fn scale_for(&self, target_um3: f64) -> f64 {
        (target_um3 / self.volume()).cbrt()
    }

    /// The voxel body at `resolution` um/voxel of volume `target_um3`, turned by
    /// `rotation` (see the module docs), r read from the grid.
    ///
    /// ```
    /// use cempack::shape::{Rotation, Shape};
    /// let s = Shape::sphere(1.0);
    /// let b = s.body(1.0, 4.0 / 3.0 * std::f64::consts::PI * 1000.0, &Rotation::identity());
    /// // A sphere of radius 10 voxels: 4188.8 voxels' volume, about 4140 digitised.
    /// assert!((b.volume as f64 / 4188.79 - 1.0).abs() < 0.02);
    /// ```
    pub fn body(&self, resolution: f64, target_um3: f64, rotation: &Rotation) -> Body {
        let s = self.scale_for(target_um3);
        let g = self.grid();
        let reach = (s * g.max() / resolution).ceil() as i32 + 1;
        Body::from_fn(reach, resolution, rotation, |q| {
            let d2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
            d2 == 0.0 || d2 <= (s * g.radius(q)).powi(2)
        })
    }

    /// The body of exactly `voxels` voxels in orientation `rotation`: the shape scaled
    /// until it holds that many voxel centres (the voxels with the smallest
    /// `|q| / r(q)`, [`Body::of_voxels`]), so that a class's digitised volume is kept
    /// to the voxel whatever the shape and orientation.
    ///
    /// ```
    /// use cempack::shape::{Rotation, Shape};
    /// let set = cempack::shape::builtin("cement140").unwrap();
    /// let r = Rotation::random(&mut cempack::rng::seeded(2));
    /// let b = set.shapes[7].body_of_voxels(1.0, 1791, &r);
    /// assert_eq!(b.volume, 1791);
    /// // about the body micgen's scaling gives for that volume
    /// let m = set.shapes[7].body(1.0, 1791.0, &r);
    /// assert!((m.volume as f64 / 1791.0 - 1.0).abs() < 0.05);
    /// ```
    pub fn body_of_voxels(&self, resolution: f64, voxels: usize, rotation: &Rotation) -> Body {
        let h = resolution;
        let g = self.grid();
        let rmax = g.max();
        let s0 = self.scale_for(voxels.max(1) as f64 * h * h * h);
        let mut reach = (s0 * 1.06 * rmax / h).ceil() as i32 + 2;
        loop {
            let max_gauge = reach as f64 * h / rmax;
            let gauge = |q: [f64; 3]| {
                let r = g.radius(q);
                if r > 0.0 {
                    (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt() / r
                } else {
                    f64::INFINITY
                }
            };
            if let Some(b) = Body::of_voxels(voxels, reach, h, rotation, max_gauge, gauge) {
                return b;
            }
            reach = reach * 3 / 2 + 1;
        }
    }

    /// As [`Shape::body`] but with r from the exact sum at every voxel (slow: for checks).
    ///
    /// ```
    /// use cempack::shape::{Rotation, Shape};
    /// let s = Shape::sphere(3.0);
    /// assert_eq!(s.body_exact(1.0, s.volume(), &Rotation::identity()).volume, 123);
    /// ```
    pub fn body_exact(&self, resolution: f64, target_um3: f64, rotation: &Rotation) -> Body {
        let s = self.scale_for(target_um3);
        let reach = (s * self.grid().max() * 1.05 / resolution).ceil() as i32 + 1;
        Body::from_fn(reach, resolution, rotation, |q| {
            let d2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
            if d2 == 0.0 {
                return true;
            }
            let theta = (q[0] * q[0] + q[1] * q[1]).sqrt().atan2(q[2]);
            let phi = q[1].atan2(q[0]);
            d2 <= (s * self.radius_exact(theta, phi)).powi(2)
        })
    }
}

/// A named set of shapes.
#[derive(Debug, Clone)]
pub struct ShapeSet {
    /// The set's name (`cement140`, or the folder's table stem).
    pub name: String,
    /// The shapes in table order.
    pub shapes: Vec<Shape>,
}

impl ShapeSet {
    /// Number of shapes.
    ///
    /// ```
    /// assert_eq!(cempack::shape::builtin("cement152").unwrap().len(), 200);
    /// ```
    pub fn len(&self) -> usize {
        self.shapes.len()
    }

    /// True when the set has no shapes.
    ///
    /// ```
    /// assert!(!cempack::shape::builtin("cement140").unwrap().is_empty());
    /// ```
    pub fn is_empty(&self) -> bool {
        self.shapes.is_empty()
    }
}

/// A built-in shape set by name ([`BUILTIN`]), decoded from the embedded tables.
///
/// ```
/// let s = cempack::shape::builtin("cement140").unwrap();
/// assert_eq!(s.shapes[0].name, "cement140-anm-00001.dat");
/// assert!(cempack::shape::builtin("cement999").is_none());
/// ```
pub fn builtin(name: &str) -> Option<ShapeSet> {
    let bytes: &[u8] = match name {
        "cement140" => include_bytes!("../tables/shapes-cement140.bin.gz"),
        "cement152" => include_bytes!("../tables/shapes-cement152.bin.gz"),
        _ => return None,
    };
    packed::decode(bytes).ok()
}

/// Read a shape set from a folder: its one `<set>-geom.csv` and the coefficient file
/// each row names. Errors name the file and line.
///
/// ```
/// let s = cempack::shape::read_set(std::path::Path::new("fixtures/shapes")).unwrap();
/// assert_eq!(s.name, "cement140");
/// assert_eq!(s.len(), 3);
/// assert!(cempack::shape::read_set(std::path::Path::new("fixtures/nowhere")).is_err());
/// ```
pub fn read_set(dir: &Path) -> Result<ShapeSet> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut tables = Vec::new();
    for e in entries {
        let e = e.map_err(|e| Error::io(dir, e))?;
        let name = e.file_name().to_string_lossy().to_string();
        if let Some(stem) = name.strip_suffix("-geom.csv") {
            tables.push((stem.to_string(), e.path()));
        }
    }
    if tables.len() != 1 {
        return Err(Error::invalid(
            "shape folder",
            format!(
                "{} holds {} `*-geom.csv` tables; expected exactly one",
                dir.display(),
                tables.len()
            ),
        ));
    }
    let (set, table) = tables.pop().expect("one table");
    let open = |p: &Path| -> Result<std::io::BufReader<std::fs::File>> {
        Ok(std::io::BufReader::new(
            std::fs::File::open(p).map_err(|e| Error::io(p, e))?,
        ))
    };
    let rows = geom::read(open(&table)?).map_err(|e| e.in_file(&table))?;
    let mut shapes = Vec::with_capacity(rows.len());
    for row in rows {
        let path = dir.join(&row.name);
        let a = anm::read(open(&path)?).map_err(|e| e.in_file(&path))?;
        let degree = row.degree();
        shapes.push(
            Shape::new(row.name.clone(), &a, degree, Some(row)).map_err(|e| e.in_file(&path))?,
        );
    }
    Ok(ShapeSet { name: set, shapes })
}

/// The grain shapes of a run: spheres, or a shape set named by the user (`--shape`).
#[derive(Debug, Clone)]
pub struct GrainShapes {
    /// What the user gave: a built-in set's name or the folder.
    pub label: String,
    /// The set.
    pub set: Arc<ShapeSet>,
}

impl PartialEq for GrainShapes {
    fn eq(&self, other: &Self) -> bool {
        self.label == other.label && self.set.name == other.set.name
    }
}

/// The shapes a `--shape` value names: `sphere` gives `None`; a built-in set's name
/// ([`BUILTIN`]) or a folder holding a set ([`read_set`]; relative to `base` when
/// given, as paths in a config file are) gives that set.
///
/// ```
/// use cempack::shape::resolve;
/// assert!(resolve("sphere", None).unwrap().is_none());
/// assert_eq!(resolve("cement152", None).unwrap().unwrap().set.len(), 200);
/// assert_eq!(resolve("fixtures/shapes", None).unwrap().unwrap().set.len(), 3);
/// let e = resolve("cube", None).unwrap_err().to_string();
/// assert!(e.contains("--shape") && e.contains("cement140"), "{e}");
/// ```
pub fn resolve(value: &str, base: Option<&Path>) -> Result<Option<GrainShapes>> {
    if value == "sphere" {
        return Ok(None);
    }
    if let Some(set) = builtin(value) {
        return Ok(Some(GrainShapes {
            label: value.to_string(),
            set: Arc::new(set),
        }));
    }
    let path = match base {
        Some(b) if Path::new(value).is_relative() => b.join(value),
        _ => Path::new(value).to_path_buf(),
    };
    if !path.is_dir() {
        return Err(Error::invalid(
            "--shape",
            format!(
                "`{value}` is not `sphere`, a built-in shape set ({}) or a folder holding a shape set (formats/shapes.md)",
                BUILTIN.join(", ")
            ),
        ));
    }
    let set = read_set(&path)?;
    if set.is_empty() {
        return Err(Error::invalid(
            "--shape",
            format!("the shape set in `{}` has no shapes", path.display()),
        ));
    }
    Ok(Some(GrainShapes {
        label: value.to_string(),
        set: Arc::new(set),
    }))
}

/// Bodies already voxelised, keyed by (shape index, target volume in voxels,
/// orientation index), for one set and resolution. Orientation k is the rotation drawn
/// from the stream `shape-orientation-k` of the cache's seed ([`BodyCache::rotation`]).
#[derive(Debug, Clone)]
pub struct BodyCache {
    resolution: f64,
    seed: u64,
    bodies: HashMap<(usize, u64, u32), Arc<Body>>,
    built: usize,
}

impl BodyCache {
    /// An empty cache for `resolution` um/voxel and orientations from `seed`.
    ///
    /// ```
    /// let c = cempack::shape::BodyCache::new(1.0, 7);
    /// assert!(c.is_empty());
    /// ```
    pub fn new(resolution: f64, seed: u64) -> Self {
        BodyCache {
            resolution,
            seed,
            bodies: HashMap::new(),
            built: 0,
        }
    }

    /// The rotation of orientation index `k`.
    ///
    /// ```
    /// let c = cempack::shape::BodyCache::new(1.0, 7);
    /// assert_eq!(c.rotation(3), c.rotation(3));
    /// assert_ne!(c.rotation(3), c.rotation(4));
    /// ```
    pub fn rotation(&self, k: u32) -> Rotation {
        Rotation::random(&mut crate::rng::stream(
            self.seed,
            &format!("shape-orientation-{k}"),
        ))
    }

    /// The body of shape `shape` of `set` with exactly `voxels` voxels in orientation
    /// `k` ([`Shape::body_of_voxels`]): built on the first request, shared afterwards.
    ///
    /// ```
    /// let set = cempack::shape::builtin("cement140").unwrap();
    /// let mut c = cempack::shape::BodyCache::new(1.0, 7);
    /// let a = c.get(&set, 5, 2000, 0);
    /// let b = c.get(&set, 5, 2000, 0);
    /// assert!(std::sync::Arc::ptr_eq(&a, &b));
    /// assert_eq!((c.len(), c.built()), (1, 1));
    /// ```
    pub fn get(&mut self, set: &ShapeSet, shape: usize, voxels: u64, k: u32) -> Arc<Body> {
        if let Some(b) = self.bodies.get(&(shape, voxels, k)) {
            return b.clone();
        }
        let rot = self.rotation(k);
        let h = self.resolution;
        let b = Arc::new(set.shapes[shape].body_of_voxels(h, voxels as usize, &rot));
        self.built += 1;
        self.bodies.insert((shape, voxels, k), b.clone());
        b
    }

    /// Bodies held.
    ///
    /// ```
    /// assert_eq!(cempack::shape::BodyCache::new(1.0, 1).len(), 0);
    /// ```
    pub fn len(&self) -> usize {
        self.bodies.len()
    }

    /// True when no body is held.
    ///
    /// ```
    /// assert!(cempack::shape::BodyCache::new(1.0, 1).is_empty());
    /// ```
    pub fn is_empty(&self) -> bool {
        self.bodies.is_empty()
    }

    /// Bodies voxelised so far (requests that missed).
    ///
    /// ```
    /// assert_eq!(cempack::shape::BodyCache::new(1.0, 1).built(), 0);
    /// ```
    pub fn built(&self) -> usize {
        self.built
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn full(n_last: usize) -> String {
        let mut t = String::new();
        for n in 0..=30i32 {
            for m in (-n..=n).rev() {
                if n as usize > n_last {
                    return t;
                }
                t += &format!("{n} {m} {} 0.0\n", if n == 0 { 10.0 } else { 0.1 });
            }
        }
        t
    }

    #[test]
    fn shape_anm_errors() {
        assert_eq!(anm::read(full(30).as_bytes()).unwrap().len(), 961);
        let e = anm::read(full(29).as_bytes()).unwrap_err().to_string();
        assert!(e.contains("ends after 900 of 961"), "{e}");
        let bad = full(30).replacen("1 0 0.1 0.0", "1 0 x 0.0", 1);
        let e = anm::read(bad.as_bytes()).unwrap_err().to_string();
        assert!(e.starts_with("<input>:3: Re: `x`"), "{e}");
        let bad = full(30).replacen("1 0 0.1 0.0", "1 0 NaN 0.0", 1);
        assert!(anm::read(bad.as_bytes())
            .unwrap_err()
            .to_string()
            .contains("not finite"));
        let bad = full(30).replacen("1 0 0.1 0.0", "1 2 0.1 0.0", 1);
        let e = anm::read(bad.as_bytes()).unwrap_err().to_string();
        assert!(e.contains(":3: m: m = 2 out of order"), "{e}");
        let bad = full(30) + "31 0 0 0\n";
        assert!(anm::read(bad.as_bytes())
            .unwrap_err()
            .to_string()
            .contains("more than 961"));
        let bad = full(30).replacen("1 0 0.1 0.0", "1 0 0.1", 1);
        assert!(anm::read(bad.as_bytes())
            .unwrap_err()
            .to_string()
            .contains("3: line"));
    }

    #[test]
    fn shape_geom_errors() {
        let ok = "s.dat,-1,1,-1,1,-1,1,4.19,12.6,1,2,1,3,1,2,2,2,1,1";
        assert_eq!(geom::read(ok.as_bytes()).unwrap()[0].degree(), 3);
        for (bad, want) in [
            (ok.replace(",3,1,2", ",31,1,2"), "1: Nnn"),
            (ok.replace(",3,1,2", ",2.5,1,2"), "1: Nnn"),
            (ok.replace(",4.19,", ",-4,"), "1: volume"),
            (
                ok.replace(",12.6,", ",inf,"),
                "1: surfarea: `inf` is not finite",
            ),
            (ok.replace(",12.6,", ",,"), "1: surfarea"),
            (ok.replace(",12.6", ""), "1: line: expected 19"),
            (String::new(), "no rows"),
        ] {
            let e = geom::read(format!("{ok}\n{bad}\n").as_bytes())
                .err()
                .or_else(|| geom::read(bad.as_bytes()).err())
                .unwrap()
                .to_string();
            assert!(
                e.contains(&want.replace("1:", if bad.is_empty() { "0:" } else { "2:" }))
                    || e.contains(want),
                "{e}"
            );
        }
    }

    #[test]
    fn shape_legendre_orthonormal() {
        // Y_2^1 at theta = 0.7: -sqrt(15/(8 pi)) sin cos.
        let p = legendre(0.7f64.cos(), 2);
        let want = -(15.0 / (8.0 * PI)).sqrt() * 0.7f64.sin() * 0.7f64.cos();
        assert!((p[4] - want).abs() < 1e-12);
        let w: f64 = gauss_legendre(10).iter().map(|(_, w)| w).sum();
        assert!((w - 2.0).abs() < 1e-12);
    }

    #[test]
    fn shape_packed_rejects_truncation() {
        let set = read_set(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/fixtures/shapes"
        )))
        .unwrap();
        let bytes = packed::encode(&set).unwrap();
        let mut raw = Vec::new();
        use std::io::Read;
        flate2::read::GzDecoder::new(&bytes[..])
            .read_to_end(&mut raw)
            .unwrap();
        raw.truncate(raw.len() - 3);
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        std::io::Write::write_all(&mut gz, &raw).unwrap();
        let e = packed::decode(&gz.finish().unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("truncated"), "{e}");
    }
}
