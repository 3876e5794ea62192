//! Digitised grains: body offsets, Moore shell and per-move voxel sets.
//!
//! A grain is a sphere digitised on the voxel lattice by one of two rules
//! ([`Digitisation`]). Its tables are computed once per size and shared through a
//! [`GrainLibrary`]:
//!
//! - `body`: integer offsets of the body voxels from the grain's reference voxel;
//! - `shell`: the Moore shell, the 26-neighbour dilation of the body minus the body;
//! - for each of the 26 unit moves [`MOVES`], the voxels the move **adds** (leading
//!   face: in the moved body, not in the old one) and **removes** (trailing face).
//!
//! Voxel counts of the two rules (pinned by tests): paper r = 1..5: 7, 33, 123, 257, 515,
//! r = 9: 3071; genmic d = 1..6: 1, 8, 19, 56, 81, 160.

use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex, OnceLock};

/// An integer voxel offset.
pub type Offset = [i32; 3];

/// The 26 unit moves of D3Q26: every (dx, dy, dz) in {-1, 0, 1}^3 but (0, 0, 0),
/// ordered with dx outermost.
pub const MOVES: [Offset; 26] = {
    let mut m = [[0i32; 3]; 26];
    let mut k = 0;
    let mut i: i32 = 0;
    while i < 27 {
        let d = [i / 9 - 1, (i / 3) % 3 - 1, i % 3 - 1];
        if !(d[0] == 0 && d[1] == 0 && d[2] == 0) {
            m[k] = d;
            k += 1;
        }
        i += 1;
    }
    m
};

/// The 6 orthogonal directions of the contact analysis: +x, -x, +y, -y, +z, -z.
pub const FACES: [Offset; 6] = [
    [1, 0, 0],
    [-1, 0, 0],
    [0, 1, 0],
    [0, -1, 0],
    [0, 0, 1],
    [0, 0, -1],
];

/// How a sphere becomes voxels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Digitisation {
    /// The paper's Eq. 1: integer radius r, voxels with X^2+Y^2+Z^2 <= r^2. Nominal
    /// diameter 2r; a class of diameter d gets r = round(d / 2).
    Paper,
    /// VCCTL genmic: integer diameter d; odd d centred on a voxel with r = (d-1)/2, even d
    /// centred half a voxel off (-0.5 on each axis) with r = d/2; a voxel is in when its
    /// centre is within r + 0.5 of the sphere centre.
    #[default]
    Genmic,
}

impl Digitisation {
    /// Parse `paper` or `genmic`.
    ///
    /// ```
    /// use cempack::grain::Digitisation;
    /// assert_eq!(Digitisation::parse("paper"), Some(Digitisation::Paper));
    /// ```
    pub fn parse(s: &str) -> Option<Self> {
        match s.to_ascii_lowercase().as_str() {
            "paper" => Some(Digitisation::Paper),
            "genmic" | "vcctl" => Some(Digitisation::Genmic),
            _ => None,
        }
    }

    /// The name used in configs and summaries.
    ///
    /// ```
    /// assert_eq!(cempack::grain::Digitisation::Genmic.name(), "genmic");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Digitisation::Paper => "paper",
            Digitisation::Genmic => "genmic",
        }
    }

    /// The shape size parameter (radius for `paper`, diameter for `genmic`) of a class
    /// of nominal diameter `d` voxels, or `None` when the class is a one-voxel fine.
    ///
    /// ```
    /// use cempack::grain::Digitisation;
    /// assert_eq!(Digitisation::Paper.size_for_diameter(18), Some(9));
    /// assert_eq!(Digitisation::Genmic.size_for_diameter(1), None);
    /// assert_eq!(Digitisation::Paper.size_for_diameter(1), None);
    /// ```
    pub fn size_for_diameter(self, d: u32) -> Option<u32> {
        match self {
            Digitisation::Paper => (d >= 2).then(|| (d as f64 / 2.0).round() as u32),
            Digitisation::Genmic => (d >= 2).then_some(d),
        }
    }

    /// Nominal diameter in voxels of a shape of size `size`.
    ///
    /// ```
    /// assert_eq!(cempack::grain::Digitisation::Paper.diameter_of(9), 18);
    /// ```
    pub fn diameter_of(self, size: u32) -> u32 {
        match self {
            Digitisation::Paper => size.saturating_mul(2),
            Digitisation::Genmic => size,
        }
    }
}

/// Reach (largest |offset| needed), centre offset and squared distance limit of a shape.
fn geometry(rule: Digitisation, size: u32) -> (i32, f64, f64) {
    match rule {
        Digitisation::Paper => (size as i32, 0.0, (size * size) as f64),
        Digitisation::Genmic => {
            let d = size.max(1);
            if d % 2 == 1 {
                let r = ((d - 1) / 2) as f64;
                (((d - 1) / 2) as i32 + 1, 0.0, (r + 0.5) * (r + 0.5))
            } else {
                let r = (d / 2) as f64;
                ((d / 2) as i32 + 1, -0.5, (r + 0.5) * (r + 0.5))
            }
        }
    }
}

/// A digitised sphere as runs along z: for each (x, y) column of the body, the first z
/// offset and the run length. Small (O(d^2)) and what RSA checks and stamps: in the z
/// fastest layout a run is one contiguous slice of the image.
#[derive(Debug, Clone, PartialEq)]
pub struct ZRuns {
    /// `[x, y, z0, len]` per column, x then y ascending.
    pub runs: Vec<[i32; 4]>,
    /// Body voxels (sum of the run lengths).
    pub volume: usize,
    /// Smallest offset on each axis.
    pub lo: Offset,
    /// Largest offset on each axis.
    pub hi: Offset,
    /// Centre of the sphere relative to the reference voxel.
    pub centre: [f64; 3],
}

impl ZRuns {
    /// The same voxels as [`Grain::new`]`(rule, size).body`, as z runs.
    ///
    /// ```
    /// use cempack::grain::{Digitisation, ZRuns};
    /// assert_eq!(ZRuns::new(Digitisation::Paper, 9).volume, 3071);
    /// assert_eq!(ZRuns::new(Digitisation::Genmic, 6).volume, 160);
    /// ```
    pub fn new(rule: Digitisation, size: u32) -> Self {
        let (reach, c, limit) = geometry(rule, size);
        let mut runs = Vec::new();
        let mut volume = 0;
        let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
        for x in -reach..=reach {
            for y in -reach..=reach {
                let rest = limit + 1e-9 - (x as f64 - c).powi(2) - (y as f64 - c).powi(2);
                if rest < 0.0 {
                    continue;
                }
                // The z extent of this column: from the closed form, then nudged so that
                // exactly the voxels with (z - c)^2 <= rest are in (same test as Grain::new).
                let inside = |z: i32| (z as f64 - c).powi(2) <= rest;
                let h = rest.sqrt();
                let mut z0 = (c - h).ceil() as i32;
                let mut z1 = (c + h).floor() as i32;
                while inside(z0 - 1) {
                    z0 -= 1;
                }
                while z0 <= z1 && !inside(z0) {
                    z0 += 1;
                }
                while inside(z1 + 1) {
                    z1 += 1;
                }
                while z1 >= z0 && !inside(z1) {
                    z1 -= 1;
                }
                if z0 <= z1 {
                    runs.push([x, y, z0, z1 - z0 + 1]);
                    volume += (z1 - z0 + 1) as usize;
                    for (a, v) in [(0, x), (1, y)] {
                        lo[a] = lo[a].min(v);
                        hi[a] = hi[a].max(v);
                    }
                    lo[2] = lo[2].min(z0);
                    hi[2] = hi[2].max(z1);
                }
            }
        }
        ZRuns {
            runs,
            volume,
            lo,
            hi,
            centre: [c; 3],
        }
    }

    /// The runs of any voxel body (a real-shape grain), its reference voxel the body's
    /// centre voxel.
    ///
    /// ```
    /// use cempack::shape::body::Body;
    /// let z = cempack::grain::ZRuns::from_body(&Body::from_offsets(vec![[0, 0, 0], [0, 0, 1], [2, 0, 0]]));
    /// assert_eq!((z.volume, z.extent(), z.centre), (3, 3, [0.0; 3]));
    /// ```
    pub fn from_body(body: &crate::shape::Body) -> Self {
        ZRuns {
            runs: body.runs.clone(),
            volume: body.volume,
            lo: body.lo,
            hi: body.hi,
            centre: [0.0; 3],
        }
    }

    /// Largest extent along any axis in voxels.
    ///
    /// ```
    /// assert_eq!(cempack::grain::ZRuns::new(cempack::grain::Digitisation::Genmic, 7).extent(), 7);
    /// ```
    pub fn extent(&self) -> u32 {
        (0..3)
            .map(|a| (self.hi[a] - self.lo[a] + 1) as u32)
            .max()
            .unwrap_or(0)
    }
}

/// A grain's body as a dense mask over its (padded) bounding box.
struct BodyMask {
    bits: Vec<bool>,
    lo: Offset,
    n: [usize; 3],
}

impl BodyMask {
    /// Whether offset `p` is a body voxel (false outside the box).
    fn contains(&self, p: Offset) -> bool {
        let q = [p[0] - self.lo[0], p[1] - self.lo[1], p[2] - self.lo[2]];
        if (0..3).any(|a| q[a] < 0 || q[a] as usize >= self.n[a]) {
            return false;
        }
        self.bits[(q[0] as usize * self.n[1] + q[1] as usize) * self.n[2] + q[2] as usize]
    }
}

/// Voxels a unit move adds and removes.
#[derive(Debug, Clone, Default)]
pub struct MoveSet {
    /// Offsets (relative to the old reference voxel) that the moved body newly covers.
    pub added: Vec<Offset>,
    /// Offsets (relative to the old reference voxel) that the moved body leaves.
    pub removed: Vec<Offset>,
}

/// A digitised sphere and its precomputed tables.
#[derive(Debug)]
pub struct Grain {
    /// The digitisation rule.
    pub rule: Digitisation,
    /// Radius (`paper`) or diameter (`genmic`) in voxels.
    pub size: u32,
    /// Body voxel offsets from the reference voxel.
    pub body: Vec<Offset>,
    shell: OnceLock<Vec<Offset>>,
    /// Smallest offset on each axis of the body.
    pub lo: Offset,
    /// Largest offset on each axis of the body.
    pub hi: Offset,
    /// Centre of the sphere relative to the reference voxel (-0.5 per axis for even
    /// genmic diameters, else 0).
    pub centre: [f64; 3],
    moves: OnceLock<Vec<MoveSet>>,
}

impl Grain {
    /// Digitise one sphere.
    ///
    /// ```
    /// use cempack::grain::{Digitisation, Grain};
    /// assert_eq!(Grain::new(Digitisation::Paper, 2).body.len(), 33);
    /// assert_eq!(Grain::new(Digitisation::Genmic, 4).body.len(), 56);
    /// ```
    pub fn new(rule: Digitisation, size: u32) -> Self {
        let (reach, centre, limit) = geometry(rule, size);
        let mut body = Vec::new();
        for x in -reach..=reach {
            for y in -reach..=reach {
                for z in -reach..=reach {
                    let dx = x as f64 - centre;
                    let dy = y as f64 - centre;
                    let dz = z as f64 - centre;
                    if dx * dx + dy * dy + dz * dz <= limit + 1e-9 {
                        body.push([x, y, z]);
                    }
                }
            }
        }
        let mut lo = [i32::MAX; 3];
        let mut hi = [i32::MIN; 3];
        for o in &body {
            for a in 0..3 {
                lo[a] = lo[a].min(o[a]);
                hi[a] = hi[a].max(o[a]);
            }
        }
        Grain {
            rule,
            size,
            body,
            shell: OnceLock::new(),
            lo,
            hi,
            centre: [centre; 3],
            moves: OnceLock::new(),
        }
    }

    /// Number of body voxels.
    ///
    /// ```
    /// assert_eq!(cempack::grain::Grain::new(cempack::grain::Digitisation::Paper, 9).volume(), 3071);
    /// ```
    pub fn volume(&self) -> usize {
        self.body.len()
    }

    /// Nominal diameter in voxels.
    ///
    /// ```
    /// assert_eq!(cempack::grain::Grain::new(cempack::grain::Digitisation::Genmic, 7).diameter(), 7);
    /// ```
    pub fn diameter(&self) -> u32 {
        self.rule.diameter_of(self.size)
    }

    /// A dense occupancy mask of the body over its bounding box grown by `pad`.
    fn mask(&self, pad: i32) -> BodyMask {
        let lo = [self.lo[0] - pad, self.lo[1] - pad, self.lo[2] - pad];
        let n = [0, 1, 2].map(|a| (self.hi[a] - lo[a] + 1 + pad) as usize);
        let mut bits = vec![false; n[0] * n[1] * n[2]];
        for o in &self.body {
            bits[((o[0] - lo[0]) as usize * n[1] + (o[1] - lo[1]) as usize) * n[2]
                + (o[2] - lo[2]) as usize] = true;
        }
        BodyMask { bits, lo, n }
    }

    /// Moore shell offsets: the 26-neighbour dilation of the body minus the body,
    /// computed on first use.
    ///
    /// ```
    /// use cempack::grain::{Digitisation, Grain};
    /// assert_eq!(Grain::new(Digitisation::Genmic, 1).shell().len(), 26);
    /// ```
    pub fn shell(&self) -> &[Offset] {
        self.shell.get_or_init(|| {
            let mask = self.mask(2);
            let at = |p: Offset| mask.contains(p);
            let mut out = Vec::new();
            for x in self.lo[0] - 1..=self.hi[0] + 1 {
                for y in self.lo[1] - 1..=self.hi[1] + 1 {
                    for z in self.lo[2] - 1..=self.hi[2] + 1 {
                        let p = [x, y, z];
                        if !at(p) && MOVES.iter().any(|d| at([x + d[0], y + d[1], z + d[2]])) {
                            out.push(p);
                        }
                    }
                }
            }
            out
        })
    }

    /// Added and removed voxels for each of the 26 [`MOVES`], computed on first use.
    ///
    /// ```
    /// use cempack::grain::{Digitisation, Grain, MOVES};
    /// let g = Grain::new(Digitisation::Paper, 3);
    /// let m = &g.move_sets()[0];
    /// assert_eq!(m.added.len(), m.removed.len());
    /// assert_eq!(g.move_sets().len(), MOVES.len());
    /// ```
    pub fn move_sets(&self) -> &[MoveSet] {
        self.moves.get_or_init(|| {
            let mask = self.mask(2);
            let at = |p: Offset| mask.contains(p);
            MOVES
                .iter()
                .map(|d| MoveSet {
                    added: self
                        .body
                        .iter()
                        .map(|o| [o[0] + d[0], o[1] + d[1], o[2] + d[2]])
                        .filter(|&p| !at(p))
                        .collect(),
                    removed: self
                        .body
                        .iter()
                        .filter(|o| !at([o[0] - d[0], o[1] - d[1], o[2] - d[2]]))
                        .copied()
                        .collect(),
                })
                .collect()
        })
    }
}

/// A grain's identity: rule and size.
type GrainKey = (Digitisation, u32);

/// Grain tables computed once per (rule, size) and shared.
#[derive(Debug, Default)]
pub struct GrainLibrary {
    grains: Mutex<Vec<(GrainKey, Arc<Grain>)>>,
    sizes: Mutex<Vec<(GrainKey, (usize, u32))>>,
}

impl GrainLibrary {
    /// An empty library.
    ///
    /// ```
    /// let lib = cempack::grain::GrainLibrary::new();
    /// let a = lib.get(cempack::grain::Digitisation::Paper, 4);
    /// let b = lib.get(cempack::grain::Digitisation::Paper, 4);
    /// assert!(std::sync::Arc::ptr_eq(&a, &b));
    /// ```
    pub fn new() -> Self {
        Self::default()
    }

    /// Voxel count and extent of a grain, without building its tables.
    fn measures(&self, rule: Digitisation, size: u32) -> (usize, u32) {
        let mut g = self.sizes.lock().expect("grain library lock");
        if let Some((_, m)) = g.iter().find(|(k, _)| *k == (rule, size)) {
            return *m;
        }
        let r = ZRuns::new(rule, size);
        let m = (r.volume, r.extent());
        g.push(((rule, size), m));
        m
    }

    /// Voxels of the grain of `rule` and `size` (cached; builds no tables).
    ///
    /// ```
    /// let lib = cempack::grain::GrainLibrary::new();
    /// assert_eq!(lib.volume(cempack::grain::Digitisation::Genmic, 5), 81);
    /// ```
    pub fn volume(&self, rule: Digitisation, size: u32) -> usize {
        self.measures(rule, size).0
    }

    /// Largest extent in voxels of the grain of `rule` and `size` (cached).
    ///
    /// ```
    /// let lib = cempack::grain::GrainLibrary::new();
    /// assert_eq!(lib.extent(cempack::grain::Digitisation::Paper, 9), 19);
    /// ```
    pub fn extent(&self, rule: Digitisation, size: u32) -> u32 {
        self.measures(rule, size).1
    }

    /// The grain of `rule` and `size`, digitised on first request.
    pub fn get(&self, rule: Digitisation, size: u32) -> Arc<Grain> {
        let mut g = self.grains.lock().expect("grain library lock");
        if let Some((_, grain)) = g.iter().find(|(k, _)| *k == (rule, size)) {
            return grain.clone();
        }
        let grain = Arc::new(Grain::new(rule, size));
        g.push(((rule, size), grain.clone()));
        grain
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn paper_voxel_counts() {
        let counts: Vec<usize> = (1..=5)
            .map(|r| Grain::new(Digitisation::Paper, r).volume())
            .collect();
        assert_eq!(counts, vec![7, 33, 123, 257, 515]);
        assert_eq!(Grain::new(Digitisation::Paper, 9).volume(), 3071);
        assert_eq!(Grain::new(Digitisation::Paper, 10).volume(), 4169);
    }

    #[test]
    fn genmic_voxel_counts() {
        let counts: Vec<usize> = (1..=6)
            .map(|d| Grain::new(Digitisation::Genmic, d).volume())
            .collect();
        assert_eq!(counts, vec![1, 8, 19, 56, 81, 160]);
        let more: Vec<usize> = [7, 8, 9, 10, 11, 12, 15]
            .iter()
            .map(|&d| Grain::new(Digitisation::Genmic, d).volume())
            .collect();
        assert_eq!(more, vec![179, 360, 389, 672, 739, 1088, 1791]);
    }

    #[test]
    fn zruns_match_bodies() {
        for rule in [Digitisation::Paper, Digitisation::Genmic] {
            for size in 1..14 {
                let g = Grain::new(rule, size);
                let r = ZRuns::new(rule, size);
                let mut a: Vec<Offset> = g.body.clone();
                let mut b: Vec<Offset> = r
                    .runs
                    .iter()
                    .flat_map(|&[x, y, z0, n]| (z0..z0 + n).map(move |z| [x, y, z]))
                    .collect();
                a.sort_unstable();
                b.sort_unstable();
                assert_eq!(a, b, "{rule:?} {size}");
                assert_eq!((r.lo, r.hi), (g.lo, g.hi));
            }
        }
    }

    #[test]
    fn moves_are_consistent() {
        for g in [
            Grain::new(Digitisation::Paper, 4),
            Grain::new(Digitisation::Genmic, 6),
        ] {
            let body: HashSet<Offset> = g.body.iter().copied().collect();
            for (m, set) in MOVES.iter().zip(g.move_sets()) {
                let moved: HashSet<Offset> = g
                    .body
                    .iter()
                    .map(|o| [o[0] + m[0], o[1] + m[1], o[2] + m[2]])
                    .collect();
                let added: HashSet<Offset> = moved.difference(&body).copied().collect();
                let removed: HashSet<Offset> = body.difference(&moved).copied().collect();
                assert_eq!(added, set.added.iter().copied().collect());
                assert_eq!(removed, set.removed.iter().copied().collect());
            }
        }
    }

    #[test]
    fn shell_is_dilation_minus_body() {
        let g = Grain::new(Digitisation::Paper, 1);
        // 3x3x3 cube around the 7-voxel cross plus the faces' neighbours: dilation of the
        // cross is a 5x5x5 region minus corners; check no overlap with the body and
        // that every shell voxel touches the body.
        let body: HashSet<Offset> = g.body.iter().copied().collect();
        for s in g.shell() {
            assert!(!body.contains(s));
            assert!(MOVES
                .iter()
                .any(|m| body.contains(&[s[0] + m[0], s[1] + m[1], s[2] + m[2]])));
        }
        assert_eq!(g.lo, [-1, -1, -1]);
        assert_eq!(g.hi, [1, 1, 1]);
    }
}
