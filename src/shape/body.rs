//! Voxel bodies of any shape: z-runs about the centre voxel, rotations and the
//! parametric ellipsoid.
//!
//! A body is built from an inside test in the body's own frame. The body's centre is
//! the centre of voxel (0, 0, 0); voxel (i, j, k) is in the body when its centre
//! `p = h (i, j, k)` (h the resolution in um/voxel), taken back to the body frame by the
//! inverse rotation `q = R^T p`, passes the test. So the orientation rotates the
//! sampling directions, not the expansion: the body is the shape turned by `R`.

use rand::Rng as _;

/// A rigid voxel body: z-runs about its centre voxel.
///
/// A column may hold more than one run (non-convex shapes).
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// `[x, y, z0, len]` per run, x then y then z0 ascending.
    pub runs: Vec<[i32; 4]>,
    /// Body voxels (the sum of the run lengths).
    pub volume: usize,
    /// Smallest offset on each axis (0 when empty).
    pub lo: [i32; 3],
    /// Largest offset on each axis (0 when empty).
    pub hi: [i32; 3],
}

impl Body {
    /// The body of all voxels within a distance `reach` (in voxels) of the centre whose
    /// centres, in um and turned back by `rotation` (`q = R^T p`), satisfy `inside(q)`.
    ///
    /// ```
    /// use cempack::shape::body::{Body, Rotation};
    /// let b = Body::from_fn(3, 1.0, &Rotation::identity(), |q| q[0] * q[0] + q[1] * q[1] + q[2] * q[2] <= 4.0);
    /// assert_eq!(b.volume, 33);
    /// assert_eq!(b.lo, [-2, -2, -2]);
    /// ```
    pub fn from_fn(
        reach: i32,
        resolution: f64,
        rotation: &Rotation,
        inside: impl Fn([f64; 3]) -> bool,
    ) -> Body {
        let h = resolution;
        let rt = rotation.transpose();
        let mut runs = Vec::new();
        let mut volume = 0usize;
        let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
        let r2 = reach as i64 * reach as i64;
        for x in -reach..=reach {
            for y in -reach..=reach {
                let rest = r2 - (x as i64 * x as i64 + y as i64 * y as i64);
                if rest < 0 {
                    continue;
                }
                let zr = (rest as f64).sqrt().floor() as i32;
                let mut start: Option<i32> = None;
                for z in -zr..=zr + 1 {
                    let hit = z <= zr && {
                        let p = [x as f64 * h, y as f64 * h, z as f64 * h];
                        inside(rt.apply(p))
                    };
                    match (hit, start) {
                        (true, None) => start = Some(z),
                        (false, Some(z0)) => {
                            let len = z - z0;
                            runs.push([x, y, z0, len]);
                            volume += len as usize;
                            for (a, v) in [x, y].into_iter().enumerate() {
                                lo[a] = lo[a].min(v);
                                hi[a] = hi[a].max(v);
                            }
                            lo[2] = lo[2].min(z0);
                            hi[2] = hi[2].max(z - 1);
                            start = None;
                        }
                        _ => {}
                    }
                }
            }
        }
        if runs.is_empty() {
            lo = [0; 3];
            hi = [0; 3];
        }
        Body {
            runs,
            volume,
            lo,
            hi,
        }
    }

    /// The body of exactly `voxels` voxels: those within `reach` voxels of the centre
    /// whose centres, turned back by `rotation` (`q = R^T p`, in um), have the smallest
    /// `gauge(q)`, ties broken by (x, y, z). For a star-shaped body scaled by `s`,
    /// `gauge(q)` is the scale at which `q` enters it (`|q| / r(q)` for a radius
    /// function), so the result is the body scaled until it holds `voxels` voxels.
    /// `None` when fewer than `voxels` voxels lie within `reach` or the largest gauge
    /// taken exceeds `max_gauge` (the caller's reach was too small for that scale).
    ///
    /// ```
    /// use cempack::shape::body::{Body, Rotation};
    /// let norm = |q: [f64; 3]| (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
    /// let b = Body::of_voxels(40, 5, 1.0, &Rotation::identity(), 5.0, norm).unwrap();
    /// assert_eq!(b.volume, 40);
    /// assert_eq!(b.offsets().len(), 40);
    /// assert!(Body::of_voxels(1000, 2, 1.0, &Rotation::identity(), 2.0, norm).is_none());
    /// ```
    pub fn of_voxels(
        voxels: usize,
        reach: i32,
        resolution: f64,
        rotation: &Rotation,
        max_gauge: f64,
        gauge: impl Fn([f64; 3]) -> f64,
    ) -> Option<Body> {
        let h = resolution;
        let rt = rotation.transpose();
        let r2 = reach as i64 * reach as i64;
        let mut all: Vec<(f64, [i32; 3])> = Vec::new();
        for x in -reach..=reach {
            for y in -reach..=reach {
                let rest = r2 - (x as i64 * x as i64 + y as i64 * y as i64);
                if rest < 0 {
                    continue;
                }
                let zr = (rest as f64).sqrt().floor() as i32;
                for z in -zr..=zr {
                    let g = if (x, y, z) == (0, 0, 0) {
                        0.0
                    } else {
                        gauge(rt.apply([x as f64 * h, y as f64 * h, z as f64 * h]))
                    };
                    if g.is_finite() && g <= max_gauge {
                        all.push((g, [x, y, z]));
                    }
                }
            }
        }
        if voxels == 0 {
            return Some(Body::from_offsets(Vec::new()));
        }
        if all.len() < voxels {
            return None;
        }
        let order = |a: &(f64, [i32; 3]), b: &(f64, [i32; 3])| {
            a.0.total_cmp(&b.0).then_with(|| a.1.cmp(&b.1))
        };
        all.select_nth_unstable_by(voxels - 1, order);
        all.truncate(voxels);
        Some(Body::from_offsets(
            all.into_iter().map(|(_, o)| o).collect(),
        ))
    }

    /// The body holding exactly these voxel offsets (duplicates are kept once).
    ///
    /// ```
    /// use cempack::shape::body::Body;
    /// let b = Body::from_offsets(vec![[0, 0, 0], [0, 0, 1], [0, 0, 3], [1, 0, 0], [0, 0, 1]]);
    /// assert_eq!(b.volume, 4);
    /// assert_eq!(b.runs, vec![[0, 0, 0, 2], [0, 0, 3, 1], [1, 0, 0, 1]]);
    /// assert_eq!((b.lo, b.hi), ([0, 0, 0], [1, 0, 3]));
    /// ```
    pub fn from_offsets(mut offsets: Vec<[i32; 3]>) -> Body {
        offsets.sort_unstable();
        offsets.dedup();
        let mut runs: Vec<[i32; 4]> = Vec::new();
        let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
        for &o in &offsets {
            for a in 0..3 {
                lo[a] = lo[a].min(o[a]);
                hi[a] = hi[a].max(o[a]);
            }
            match runs.last_mut() {
                Some(r) if r[0] == o[0] && r[1] == o[1] && r[2] + r[3] == o[2] => r[3] += 1,
                _ => runs.push([o[0], o[1], o[2], 1]),
            }
        }
        if offsets.is_empty() {
            lo = [0; 3];
            hi = [0; 3];
        }
        Body {
            runs,
            volume: offsets.len(),
            lo,
            hi,
        }
    }

    /// The body grown by every offset within Euclidean distance `r` voxels (the gap
    /// that RSA's dispersion keeps around a grain); `r = 0` gives the body itself.
    ///
    /// ```
    /// use cempack::shape::body::Body;
    /// let one = Body::from_offsets(vec![[0, 0, 0]]);
    /// assert_eq!(one.dilated(1).volume, 7);
    /// assert_eq!(one.dilated(2).volume, 33);
    /// assert_eq!(one.dilated(0), one);
    /// ```
    pub fn dilated(&self, r: u32) -> Body {
        if r == 0 {
            return self.clone();
        }
        let r = r as i32;
        let ball: Vec<[i32; 3]> = (-r..=r)
            .flat_map(|x| (-r..=r).flat_map(move |y| (-r..=r).map(move |z| [x, y, z])))
            .filter(|o| o[0] * o[0] + o[1] * o[1] + o[2] * o[2] <= r * r)
            .collect();
        let mut out = Vec::with_capacity(self.volume * 4);
        for o in self.offsets() {
            out.extend(ball.iter().map(|b| [o[0] + b[0], o[1] + b[1], o[2] + b[2]]));
        }
        Body::from_offsets(out)
    }

    /// Faces between a body voxel and a voxel outside it (the body alone in space).
    ///
    /// ```
    /// use cempack::shape::body::Body;
    /// assert_eq!(Body::from_offsets(vec![[0, 0, 0]]).surface_faces(), 6);
    /// assert_eq!(Body::from_offsets(vec![[0, 0, 0], [0, 0, 1]]).surface_faces(), 10);
    /// ```
    pub fn surface_faces(&self) -> u64 {
        let set: std::collections::HashSet<[i32; 3]> = self.offsets().into_iter().collect();
        let mut n = 0u64;
        for o in &set {
            for f in [
                [1, 0, 0],
                [-1, 0, 0],
                [0, 1, 0],
                [0, -1, 0],
                [0, 0, 1],
                [0, 0, -1],
            ] {
                if !set.contains(&[o[0] + f[0], o[1] + f[1], o[2] + f[2]]) {
                    n += 1;
                }
            }
        }
        n
    }

    /// Every voxel offset of the body, in run order.
    ///
    /// ```
    /// use cempack::shape::body::{Body, Rotation};
    /// let b = Body::from_fn(1, 1.0, &Rotation::identity(), |q| q[0] * q[0] + q[1] * q[1] + q[2] * q[2] <= 1.0);
    /// assert_eq!(b.offsets().len(), 7);
    /// ```
    pub fn offsets(&self) -> Vec<[i32; 3]> {
        let mut v = Vec::with_capacity(self.volume);
        for &[x, y, z0, len] in &self.runs {
            v.extend((z0..z0 + len).map(|z| [x, y, z]));
        }
        v
    }

    /// Largest extent along any axis in voxels (0 when empty).
    ///
    /// ```
    /// use cempack::shape::body::{Body, Rotation};
    /// let b = Body::from_fn(3, 1.0, &Rotation::identity(), |q| q[0].abs() <= 2.0 && q[1].abs() <= 1.0 && q[2].abs() < 0.5);
    /// assert_eq!(b.extent(), 5);
    /// ```
    pub fn extent(&self) -> u32 {
        if self.volume == 0 {
            return 0;
        }
        (0..3)
            .map(|a| (self.hi[a] - self.lo[a] + 1) as u32)
            .max()
            .unwrap_or(0)
    }
}

/// A proper rotation as a 3x3 matrix (row major): body frame to lattice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotation(pub [[f64; 3]; 3]);

impl Rotation {
    /// No rotation.
    ///
    /// ```
    /// let r = cempack::shape::body::Rotation::identity();
    /// assert_eq!(r.apply([1.0, 2.0, 3.0]), [1.0, 2.0, 3.0]);
    /// ```
    pub fn identity() -> Self {
        Rotation([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    }

    /// A rotation uniform over SO(3) (Shoemake's unit quaternion from three uniforms),
    /// drawn from `rng`.
    ///
    /// ```
    /// let mut rng = cempack::rng::seeded(1);
    /// let r = cempack::shape::body::Rotation::random(&mut rng);
    /// let v = r.apply([1.0, 0.0, 0.0]);
    /// assert!(((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) - 1.0).abs() < 1e-12);
    /// ```
    pub fn random(rng: &mut crate::rng::Rng) -> Self {
        let u1: f64 = rng.random();
        let u2: f64 = rng.random();
        let u3: f64 = rng.random();
        let tau = std::f64::consts::TAU;
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        let (x, y, z, w) = (
            a * (tau * u2).sin(),
            a * (tau * u2).cos(),
            b * (tau * u3).sin(),
            b * (tau * u3).cos(),
        );
        Rotation([
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - z * w),
                2.0 * (x * z + y * w),
            ],
            [
                2.0 * (x * y + z * w),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - x * w),
            ],
            [
                2.0 * (x * z - y * w),
                2.0 * (y * z + x * w),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ])
    }

    /// The inverse rotation (the transpose).
    ///
    /// ```
    /// let r = cempack::shape::body::Rotation::random(&mut cempack::rng::seeded(3));
    /// let p = r.transpose().apply(r.apply([0.3, -1.0, 2.0]));
    /// assert!((p[0] - 0.3).abs() < 1e-12 && (p[1] + 1.0).abs() < 1e-12 && (p[2] - 2.0).abs() < 1e-12);
    /// ```
    pub fn transpose(&self) -> Self {
        let m = self.0;
        Rotation(std::array::from_fn(|i| std::array::from_fn(|j| m[j][i])))
    }

    /// `R p`.
    ///
    /// ```
    /// let r = cempack::shape::body::Rotation([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
    /// assert_eq!(r.apply([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]);
    /// ```
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let m = &self.0;
        std::array::from_fn(|i| m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2])
    }
}

/// A parametric ellipsoid with semi-axes `a`, `b`, `c` (um) along the body's x, y, z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipsoid {
    /// Semi-axes in um.
    pub axes: [f64; 3],
}

impl Ellipsoid {
    /// Volume 4/3 pi a b c in um^3.
    ///
    /// ```
    /// let e = cempack::shape::body::Ellipsoid { axes: [1.0, 1.0, 1.0] };
    /// assert!((e.volume() - 4.0 / 3.0 * std::f64::consts::PI).abs() < 1e-12);
    /// ```
    pub fn volume(&self) -> f64 {
        4.0 / 3.0 * std::f64::consts::PI * self.axes[0] * self.axes[1] * self.axes[2]
    }

    /// Its body of exactly `voxels` voxels at `resolution`, turned by `rotation`: the
    /// ellipsoid with these axis ratios scaled until it holds that many voxel centres.
    ///
    /// ```
    /// use cempack::shape::body::{Ellipsoid, Rotation};
    /// let e = Ellipsoid { axes: [3.0, 2.0, 1.0] };
    /// let r = Rotation::random(&mut cempack::rng::seeded(4));
    /// assert_eq!(e.body_of_voxels(1.0, 500, &r).volume, 500);
    /// ```
    pub fn body_of_voxels(&self, resolution: f64, voxels: usize, rotation: &Rotation) -> Body {
        let [a, b, c] = self.axes;
        let amax = a.max(b).max(c);
        let s0 = (voxels.max(1) as f64 * resolution.powi(3) / self.volume()).cbrt();
        let mut reach = (s0 * 1.06 * amax / resolution).ceil() as i32 + 2;
        loop {
            let max_gauge = reach as f64 * resolution / amax;
            let gauge =
                |q: [f64; 3]| ((q[0] / a).powi(2) + (q[1] / b).powi(2) + (q[2] / c).powi(2)).sqrt();
            if let Some(body) =
                Body::of_voxels(voxels, reach, resolution, rotation, max_gauge, gauge)
            {
                return body;
            }
            reach = reach * 3 / 2 + 1;
        }
    }

    /// Its voxel body at `resolution` um/voxel, turned by `rotation`: the voxels whose
    /// centres q (body frame) have (qx/a)^2 + (qy/b)^2 + (qz/c)^2 <= 1.
    ///
    /// ```
    /// use cempack::shape::body::{Ellipsoid, Rotation};
    /// let e = Ellipsoid { axes: [20.0, 12.0, 8.0] };
    /// let b = e.body(1.0, &Rotation::identity());
    /// assert!((b.volume as f64 / e.volume() - 1.0).abs() < 0.01);
    /// ```
    pub fn body(&self, resolution: f64, rotation: &Rotation) -> Body {
        let [a, b, c] = self.axes;
        let reach = (a.max(b).max(c) / resolution).ceil() as i32 + 1;
        Body::from_fn(reach, resolution, rotation, |q| {
            (q[0] / a).powi(2) + (q[1] / b).powi(2) + (q[2] / c).powi(2) <= 1.0
        })
    }
}
