//! Shape statistics of the grains in a particle image, as the real-shape geometry
//! tables give them (`formats/shapes.md`): volume, surface, length, width, thickness.
//!
//! Per particle id (grains of at least `min_voxels` voxels):
//!
//! - the voxels, unwrapped across the periodic faces about the grain's circular mean
//!   position on each axis (exact for grains shorter than the box);
//! - **volume**: voxels x h^3;
//! - **faces**: voxel faces of the grain not shared with a voxel of the same grain
//!   (its surface as voxel faces, whatever lies beyond), and `nfaces`, that count over
//!   the faces of the digitised sphere of the same voxel count (the voxel analogue of
//!   the table's `nsurfarea`; voxel faces overstate a smooth surface by about 1.5 for
//!   any shape, which the ratio cancels);
//! - **length, width, thickness**: the extents (largest minus smallest projection of a
//!   voxel centre, plus one voxel) along the principal axes of the grain's second
//!   moments, largest first, in um; `nlength = length / thickness` and
//!   `nwidth = width / thickness` as in the table. (The table measures length as the
//!   longest caliper of the smooth surface; the principal-axis extents are a close,
//!   cheap stand-in for voxel grains.)

#![allow(clippy::needless_range_loop)] // the 3x3 Jacobi sweep reads best indexed

use crate::grain::{Digitisation, ZRuns};
use crate::image::ParticleImage;
use serde::{Deserialize, Serialize};

/// Statistics of one grain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GrainStats {
    /// Particle id.
    pub id: u32,
    /// Voxels.
    pub voxels: u64,
    /// Volume in um^3.
    pub volume_um3: f64,
    /// Voxel faces on the grain's surface.
    pub faces: u64,
    /// `faces` over those of the digitised sphere with the same voxel count.
    pub nfaces: f64,
    /// Extents along the principal axes in um, largest first.
    pub length_um: f64,
    /// Second extent.
    pub width_um: f64,
    /// Smallest extent.
    pub thickness_um: f64,
}

impl GrainStats {
    /// Length over thickness (the table's `nlength`).
    ///
    /// ```
    /// let g = cempack::analysis::grains::GrainStats { id: 2, voxels: 1, volume_um3: 1.0, faces: 6, nfaces: 1.0, length_um: 4.0, width_um: 3.0, thickness_um: 2.0 };
    /// assert_eq!((g.nlength(), g.nwidth()), (2.0, 1.5));
    /// ```
    pub fn nlength(&self) -> f64 {
        self.length_um / self.thickness_um
    }

    /// Width over thickness (the table's `nwidth`).
    ///
    /// ```
    /// let g = cempack::analysis::grains::GrainStats { id: 2, voxels: 1, volume_um3: 1.0, faces: 6, nfaces: 1.0, length_um: 4.0, width_um: 3.0, thickness_um: 2.0 };
    /// assert_eq!(g.nwidth(), 1.5);
    /// ```
    pub fn nwidth(&self) -> f64 {
        self.width_um / self.thickness_um
    }
}

/// Faces of the digitised sphere (genmic rule) whose voxel count is nearest to `voxels`:
/// the diameter is found from the volumes alone, then that one sphere's faces counted.
fn sphere_faces(voxels: u64) -> u64 {
    let mut best = (u64::MAX, 1u32);
    for d in 1..=400u32 {
        let v = ZRuns::new(Digitisation::Genmic, d).volume as u64;
        if v.abs_diff(voxels) < best.0 {
            best = (v.abs_diff(voxels), d);
        }
        if v > voxels {
            break;
        }
    }
    let z = ZRuns::new(Digitisation::Genmic, best.1);
    let offsets = z
        .runs
        .iter()
        .flat_map(|&[x, y, z0, n]| (z0..z0 + n).map(move |k| [x, y, k]))
        .collect();
    crate::shape::Body::from_offsets(offsets).surface_faces()
}

/// Eigenvectors of a symmetric 3x3 matrix (cyclic Jacobi), as rows.
fn principal_axes(mut a: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..50 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        if off < 1e-12 * (a[0][0].abs() + a[1][1].abs() + a[2][2].abs() + 1e-300) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for k in 0..3 {
                let (akp, akq) = (a[k][p], a[k][q]);
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let (apk, aqk) = (a[p][k], a[q][k]);
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in v.iter_mut() {
                let (rp, rq) = (row[p], row[q]);
                row[p] = c * rp - s * rq;
                row[q] = s * rp + c * rq;
            }
        }
    }
    // columns of v are the eigenvectors
    std::array::from_fn(|i| [v[0][i], v[1][i], v[2][i]])
}

/// Statistics of every grain of at least `min_voxels` voxels in `pimg`, by id.
///
/// ```
/// use cempack::{Lattice, ParticleImage};
/// let l = Lattice::periodic([12, 12, 12], 1.0);
/// let mut p = ParticleImage::empty(l);
/// // a 6 x 3 x 2 block crossing the x faces
/// for x in [9, 10, 11, 0, 1, 2] { for y in 0..3 { for z in 4..6 { p.ids[l.index(x, y, z)] = 2; } } }
/// let g = &cempack::analysis::grains::grain_stats(&p, 1)[0];
/// assert_eq!((g.voxels, g.faces), (36, 2 * (18 + 12 + 6)));
/// assert!((g.length_um - 6.0).abs() < 1e-9 && (g.width_um - 3.0).abs() < 1e-9 && (g.thickness_um - 2.0).abs() < 1e-9);
/// ```
pub fn grain_stats(pimg: &ParticleImage, min_voxels: u64) -> Vec<GrainStats> {
    let l = &pimg.lattice;
    let dims = l.dims;
    let h = l.resolution_um;
    let max_id = pimg.ids.iter().copied().max().unwrap_or(0) as usize;
    // voxel count and circular sums per id
    let mut count = vec![0u64; max_id + 1];
    let mut circ = vec![[0.0f64; 6]; max_id + 1];
    let tau = std::f64::consts::TAU;
    let trig: Vec<Vec<(f64, f64)>> = (0..3)
        .map(|a| {
            (0..dims[a])
                .map(|c| (tau * c as f64 / dims[a] as f64).sin_cos())
                .collect()
        })
        .collect();
    for (i, &id) in pimg.ids.iter().enumerate() {
        if id == 0 {
            continue;
        }
        let c = l.coords(i);
        count[id as usize] += 1;
        for a in 0..3 {
            let (s, co) = trig[a][c[a]];
            circ[id as usize][2 * a] += co;
            circ[id as usize][2 * a + 1] += s;
        }
    }
    let centre: Vec<[f64; 3]> = circ
        .iter()
        .map(|s| {
            std::array::from_fn(|a| {
                let t = s[2 * a + 1].atan2(s[2 * a]).rem_euclid(tau);
                t / tau * dims[a] as f64
            })
        })
        .collect();
    let unwrap = |id: usize, c: [usize; 3]| -> [f64; 3] {
        std::array::from_fn(|a| {
            let n = dims[a] as f64;
            let mut d = c[a] as f64 - centre[id][a];
            d -= n * (d / n).round();
            d
        })
    };
    // first and second moments, and faces
    let mut m1 = vec![[0.0f64; 3]; max_id + 1];
    let mut m2 = vec![[[0.0f64; 3]; 3]; max_id + 1];
    let mut faces = vec![0u64; max_id + 1];
    for (i, &id) in pimg.ids.iter().enumerate() {
        let id = id as usize;
        if id == 0 || count[id] < min_voxels {
            continue;
        }
        let c = l.coords(i);
        let p = unwrap(id, c);
        for a in 0..3 {
            m1[id][a] += p[a];
            for b in 0..3 {
                m2[id][a][b] += p[a] * p[b];
            }
        }
        for f in crate::grain::FACES {
            let q = [
                c[0] as i64 + f[0] as i64,
                c[1] as i64 + f[1] as i64,
                c[2] as i64 + f[2] as i64,
            ];
            let same = l
                .index_wrapped(q)
                .is_some_and(|j| pimg.ids[j] as usize == id);
            if !same {
                faces[id] += 1;
            }
        }
    }
    let mut axes = vec![[[0.0f64; 3]; 3]; max_id + 1];
    let mut lo = vec![[f64::MAX; 3]; max_id + 1];
    let mut hi = vec![[f64::MIN; 3]; max_id + 1];
    for id in 0..=max_id {
        if id == 0 || count[id] < min_voxels.max(1) {
            continue;
        }
        let n = count[id] as f64;
        let mean = m1[id].map(|v| v / n);
        let cov: [[f64; 3]; 3] =
            std::array::from_fn(|a| std::array::from_fn(|b| m2[id][a][b] / n - mean[a] * mean[b]));
        axes[id] = principal_axes(cov);
    }
    for (i, &id) in pimg.ids.iter().enumerate() {
        let id = id as usize;
        if id == 0 || count[id] < min_voxels.max(1) {
            continue;
        }
        let p = unwrap(id, l.coords(i));
        for k in 0..3 {
            let e = axes[id][k];
            let t = p[0] * e[0] + p[1] * e[1] + p[2] * e[2];
            lo[id][k] = lo[id][k].min(t);
            hi[id][k] = hi[id][k].max(t);
        }
    }
    let mut out = Vec::new();
    for id in 1..=max_id {
        if count[id] == 0 || count[id] < min_voxels {
            continue;
        }
        let mut ext: [f64; 3] = std::array::from_fn(|k| (hi[id][k] - lo[id][k] + 1.0) * h);
        ext.sort_by(|a, b| b.total_cmp(a));
        out.push(GrainStats {
            id: id as u32,
            voxels: count[id],
            volume_um3: count[id] as f64 * h * h * h,
            faces: faces[id],
            nfaces: faces[id] as f64 / sphere_faces(count[id]) as f64,
            length_um: ext[0],
            width_um: ext[1],
            thickness_um: ext[2],
        });
    }
    out
}

/// Means over grains: volume (um^3), nfaces, nlength, nwidth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GrainMeans {
    /// Grains averaged.
    pub grains: usize,
    /// Mean volume in um^3.
    pub volume_um3: f64,
    /// Mean surface over the equal-volume sphere's.
    pub nsurface: f64,
    /// Mean length over thickness.
    pub nlength: f64,
    /// Mean width over thickness.
    pub nwidth: f64,
}

/// The means of `stats` (zeros when empty).
///
/// ```
/// let m = cempack::analysis::grains::means(&[]);
/// assert_eq!(m.grains, 0);
/// ```
pub fn means(stats: &[GrainStats]) -> GrainMeans {
    let n = stats.len().max(1) as f64;
    let sum = |f: &dyn Fn(&GrainStats) -> f64| stats.iter().map(f).sum::<f64>() / n;
    GrainMeans {
        grains: stats.len(),
        volume_um3: sum(&|g| g.volume_um3),
        nsurface: sum(&|g| g.nfaces),
        nlength: sum(&|g| g.nlength()),
        nwidth: sum(&|g| g.nwidth()),
    }
}
