//! Grain shapes in column form and the exact pair tests computed from centre offsets.
//!
//! A shape is any rigid voxel body: a digitised sphere of the grain rules or a given
//! [`crate::shape::Body`] (a real cement grain, an ellipsoid, a non-convex body). It is
//! stored as its z-runs per (x, y) column of its bounding box (a column may hold several
//! runs: non-convex bodies, hollow shells), for the body and for the body dilated by its
//! Moore shell. Every pair quantity the engine needs is then an exact function of the
//! two shapes and the integer offset `d` between their reference voxels:
//!
//! - a 27-bit mask: bit `i < 26` set when body A moved by `MOVES[i]` overlaps body B,
//!   bit 26 set when the bodies overlap where they are;
//! - the D2 contact area (overlap of the two dilated bodies, paper section 2.2) split
//!   into the 6 face bins (+x, -x, +y, -y, +z, -z) by the dominant axis of each overlap
//!   voxel's offset from A's centre, in units of 1/6 voxel (a voxel tied between k axes
//!   gives 6/k units to each).
//!
//! See `formats/engine.md`.

use crate::grain::{Digitisation, Grain};
use crate::shape::Body;
use std::sync::Arc;

/// Bit of the 27-bit mask for a shift (mx, my, mz) in {-1, 0, 1}^3: the index of the
/// move in [`MOVES`], or 26 for no shift.
#[inline]
pub(crate) const fn shift_bit(mx: i32, my: i32, mz: i32) -> u32 {
    let i = ((mx + 1) * 9 + (my + 1) * 3 + (mz + 1)) as u32;
    if i < 13 {
        i
    } else if i == 13 {
        26
    } else {
        i - 1
    }
}

/// Mask bit of "bodies overlap at rest".
pub(crate) const REST_BIT: u32 = 1 << 26;

/// Mask bits of the 6 face moves, in `FACES` order (+x, -x, +y, -y, +z, -z).
pub(crate) const FACE_BITS: [u32; 6] = [
    1 << 21, // (1,0,0)
    1 << 4,  // (-1,0,0)
    1 << 15, // (0,1,0)
    1 << 10, // (0,-1,0)
    1 << 13, // (0,0,1)
    1 << 12, // (0,0,-1)
];

/// Exact pair quantities for one centre offset.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct PairEntry {
    /// 27-bit overlap mask (see the module doc).
    pub mask: u32,
    /// Binned D2 area in 1/6 voxel units (zero when the bodies overlap at rest;
    /// saturating at 65535).
    pub area: [u16; 6],
}

/// The z-runs `(z0, z1)` (inclusive, ascending, disjoint and not adjacent) of every
/// column of a box, column `i` holding `runs[start[i]..start[i + 1]]`.
#[derive(Debug, Clone)]
struct Columns {
    start: Vec<u32>,
    runs: Vec<(i32, i32)>,
}

impl Columns {
    /// Columns from per-column lists of runs (each sorted and merged).
    fn new(per_column: &[Vec<(i32, i32)>]) -> Columns {
        let mut start = Vec::with_capacity(per_column.len() + 1);
        let mut runs = Vec::new();
        start.push(0);
        for c in per_column {
            runs.extend_from_slice(c);
            start.push(u32::try_from(runs.len()).expect("fewer than 2^32 runs"));
        }
        Columns { start, runs }
    }

    #[inline(always)]
    fn get(&self, i: usize) -> &[(i32, i32)] {
        &self.runs[self.start[i] as usize..self.start[i + 1] as usize]
    }
}

/// Sort `v` by start and merge overlapping or adjacent runs.
fn merge_runs(v: &mut Vec<(i32, i32)>) {
    v.sort_unstable();
    let mut out: Vec<(i32, i32)> = Vec::with_capacity(v.len());
    for &(a, b) in v.iter() {
        match out.last_mut() {
            Some(last) if a <= last.1 + 1 => last.1 = last.1.max(b),
            _ => out.push((a, b)),
        }
    }
    *v = out;
}

/// A rigid voxel body in column form: a digitised sphere or a given [`Body`].
#[derive(Debug, Clone)]
pub(crate) struct Shape {
    /// Size parameter of the grain rule (0 for a given body).
    pub size: u32,
    /// The given body (None for a digitised sphere).
    pub body: Option<Arc<Body>>,
    /// Nominal diameter in voxels.
    pub diameter: u32,
    /// Body voxels.
    pub volume: u32,
    /// Body bounding box, inclusive.
    pub lo: [i32; 3],
    /// Body bounding box, inclusive.
    pub hi: [i32; 3],
    /// Largest |offset| of a body voxel on any axis.
    pub ext: i32,
    /// Centre relative to the reference voxel (same on every axis; 0 for a body).
    pub centre: f64,
    /// Largest Euclidean distance of a body voxel from the centre.
    pub reach: f64,
    wy: i32,
    cols: Columns,
    dwy: i32,
    dcols: Columns,
    /// When every body and dilated column holds at most one run (every digitised
    /// sphere): the run of each column (`EMPTY` for none) of the body and of the dilated
    /// body, read by the single-run form of the pair tests (`compute_pair_single`).
    single: Option<SingleRuns>,
    /// D2 area with the bottom wall when the body touches it, binned.
    pub floor_area: [u32; 6],
    /// D2 area with the top wall when the body touches it, binned.
    pub top_area: [u32; 6],
    /// Body voxels per z offset, from `lo[2]` to `hi[2]`.
    pub slices: Vec<u32>,
}

/// Add one voxel at offset `o` from a centre to the 6 bins (1/6 units).
#[inline]
pub(crate) fn bin_voxel(o: [f64; 3], bins: &mut [u32; 6]) {
    let a = [o[0].abs(), o[1].abs(), o[2].abs()];
    let m = a[0].max(a[1]).max(a[2]);
    if m == 0.0 {
        return;
    }
    let n = a.iter().filter(|&&v| v == m).count() as u32;
    for k in 0..3 {
        if a[k] == m {
            bins[2 * k + usize::from(o[k] < 0.0)] += 6 / n;
        }
    }
}

/// The single-run form of a shape: the run of every body column and of every dilated
/// column (`EMPTY` for none).
type SingleRuns = (Vec<(i32, i32)>, Vec<(i32, i32)>);

/// An empty column of the single-run form.
const EMPTY: (i32, i32) = (1, 0);

/// Largest |offset| of a body's voxels (the bound of the engine's tables).
pub(crate) const MAX_BODY_EXT: i32 = 1 << 12;

impl Shape {
    /// Digitise a grain and build its columns.
    pub fn new(rule: Digitisation, size: u32) -> Shape {
        let g = Grain::new(rule, size);
        let (lo, hi) = (g.lo, g.hi);
        let wy = hi[1] - lo[1] + 1;
        let wx = hi[0] - lo[0] + 1;
        let mut per: Vec<Vec<(i32, i32)>> = vec![Vec::new(); (wx * wy) as usize];
        for o in &g.body {
            per[((o[0] - lo[0]) * wy + (o[1] - lo[1])) as usize].push((o[2], o[2]));
        }
        for c in &mut per {
            merge_runs(c);
        }
        Shape::build(size, None, g.diameter(), lo, hi, g.centre[0], per)
    }

    /// The shape of a given body (reference voxel: the body's centre voxel) with the
    /// nominal diameter `diameter`. Runs that overlap or touch in a column are merged
    /// (the volume counts each voxel once). `None` for an empty body or one with an
    /// offset beyond [`MAX_BODY_EXT`].
    pub fn from_body(body: Arc<Body>, diameter: u32) -> Option<Shape> {
        let mut lo = [i32::MAX; 3];
        let mut hi = [i32::MIN; 3];
        for &[x, y, z0, len] in &body.runs {
            if len <= 0 {
                continue;
            }
            let z1 = z0.checked_add(len - 1)?;
            for (k, (a, b)) in [(x, x), (y, y), (z0, z1)].into_iter().enumerate() {
                lo[k] = lo[k].min(a);
                hi[k] = hi[k].max(b);
            }
        }
        if lo[0] > hi[0] || lo.iter().chain(hi.iter()).any(|v| v.abs() > MAX_BODY_EXT) {
            return None;
        }
        let wy = hi[1] - lo[1] + 1;
        let wx = hi[0] - lo[0] + 1;
        let mut per: Vec<Vec<(i32, i32)>> = vec![Vec::new(); (wx * wy) as usize];
        for &[x, y, z0, len] in &body.runs {
            if len > 0 {
                per[((x - lo[0]) * wy + (y - lo[1])) as usize].push((z0, z0 + len - 1));
            }
        }
        for c in &mut per {
            merge_runs(c);
        }
        Some(Shape::build(0, Some(body), diameter, lo, hi, 0.0, per))
    }

    /// True when `self` and `other` are the same class shape: a sphere of the same size
    /// or the same body (one `Arc` or equal runs) with the same nominal diameter.
    pub fn same(&self, other: &Shape) -> bool {
        match (&self.body, &other.body) {
            (None, None) => self.size == other.size,
            (Some(a), Some(b)) => {
                self.diameter == other.diameter && (Arc::ptr_eq(a, b) || self.same_voxels(other))
            }
            _ => false,
        }
    }

    fn same_voxels(&self, other: &Shape) -> bool {
        self.lo == other.lo
            && self.hi == other.hi
            && self.cols.start == other.cols.start
            && self.cols.runs == other.cols.runs
    }

    fn build(
        size: u32,
        body: Option<Arc<Body>>,
        diameter: u32,
        lo: [i32; 3],
        hi: [i32; 3],
        centre: f64,
        per: Vec<Vec<(i32, i32)>>,
    ) -> Shape {
        let wy = hi[1] - lo[1] + 1;
        let wx = hi[0] - lo[0] + 1;
        let mut slices = vec![0u32; (hi[2] - lo[2] + 1) as usize];
        let mut volume = 0u64;
        let c = centre;
        let mut r2 = 0.0f64;
        for (i, col) in per.iter().enumerate() {
            let x = i as i32 / wy + lo[0];
            let y = i as i32 % wy + lo[1];
            for &(z0, z1) in col {
                volume += (z1 - z0 + 1) as u64;
                for z in z0..=z1 {
                    slices[(z - lo[2]) as usize] += 1;
                }
                // (z - c)^2 is largest at an end of the run.
                for z in [z0, z1] {
                    let (fx, fy, fz) = (x as f64 - c, y as f64 - c, z as f64 - c);
                    r2 = r2.max(fx * fx + fy * fy + fz * fz);
                }
            }
        }
        // Dilated columns: union of the 3x3 neighbour columns grown by one in z.
        let dwx = wx + 2;
        let dwy = wy + 2;
        let mut dper: Vec<Vec<(i32, i32)>> = vec![Vec::new(); (dwx * dwy) as usize];
        for x in lo[0] - 1..=hi[0] + 1 {
            for y in lo[1] - 1..=hi[1] + 1 {
                let acc = &mut dper[((x - lo[0] + 1) * dwy + (y - lo[1] + 1)) as usize];
                for ux in -1..=1 {
                    for uy in -1..=1 {
                        let (cx, cy) = (x + ux, y + uy);
                        if cx < lo[0] || cx > hi[0] || cy < lo[1] || cy > hi[1] {
                            continue;
                        }
                        for &(z0, z1) in &per[((cx - lo[0]) * wy + (cy - lo[1])) as usize] {
                            acc.push((z0 - 1, z1 + 1));
                        }
                    }
                }
                merge_runs(acc);
            }
        }
        let ext = lo
            .iter()
            .chain(hi.iter())
            .map(|v| v.abs())
            .max()
            .unwrap_or(0);
        let (mut fa, mut ta) = ([0u32; 6], [0u32; 6]);
        for x in lo[0] - 1..=hi[0] + 1 {
            for y in lo[1] - 1..=hi[1] + 1 {
                let d = &dper[((x - lo[0] + 1) * dwy + (y - lo[1] + 1)) as usize];
                if let (Some(first), Some(last)) = (d.first(), d.last()) {
                    if first.0 < lo[2] {
                        bin_voxel([x as f64 - c, y as f64 - c, first.0 as f64 - c], &mut fa);
                    }
                    if last.1 > hi[2] {
                        bin_voxel([x as f64 - c, y as f64 - c, last.1 as f64 - c], &mut ta);
                    }
                }
            }
        }
        let single =
            (per.iter().all(|c| c.len() <= 1) && dper.iter().all(|c| c.len() <= 1)).then(|| {
                let one = |v: &[Vec<(i32, i32)>]| -> Vec<(i32, i32)> {
                    v.iter()
                        .map(|c| c.first().copied().unwrap_or(EMPTY))
                        .collect()
                };
                (one(&per), one(&dper))
            });
        Shape {
            size,
            body,
            diameter,
            volume: u32::try_from(volume).expect("a body of fewer than 2^32 voxels"),
            lo,
            hi,
            ext,
            centre,
            reach: r2.sqrt(),
            wy,
            cols: Columns::new(&per),
            dwy,
            dcols: Columns::new(&dper),
            single,
            floor_area: fa,
            top_area: ta,
            slices,
        }
    }

    /// Body runs of column (x, y) relative to the reference voxel (empty outside).
    #[inline]
    pub fn runs(&self, x: i32, y: i32) -> &[(i32, i32)] {
        if x < self.lo[0] || x > self.hi[0] || y < self.lo[1] || y > self.hi[1] {
            return &[];
        }
        self.cols
            .get(((x - self.lo[0]) * self.wy + (y - self.lo[1])) as usize)
    }

    /// Dilated runs of column (x, y) (empty outside).
    #[inline]
    pub fn druns(&self, x: i32, y: i32) -> &[(i32, i32)] {
        if x < self.lo[0] - 1 || x > self.hi[0] + 1 || y < self.lo[1] - 1 || y > self.hi[1] + 1 {
            return &[];
        }
        self.dcols
            .get(((x - self.lo[0] + 1) * self.dwy + (y - self.lo[1] + 1)) as usize)
    }

    /// Iterate over body voxel offsets (x, then y, then z ascending).
    pub fn for_each_voxel(&self, mut f: impl FnMut([i32; 3])) {
        for x in self.lo[0]..=self.hi[0] {
            for y in self.lo[1]..=self.hi[1] {
                for &(z0, z1) in self.runs(x, y) {
                    for z in z0..=z1 {
                        f([x, y, z]);
                    }
                }
            }
        }
    }
}

/// Separation of B (at offset `d` from A) from A along each axis: the gap between the
/// two bounding-box intervals (1 = adjacent, <= 0 = the intervals overlap).
#[inline]
pub(crate) fn separation(a: &Shape, b: &Shape, d: [i32; 3]) -> [i32; 3] {
    let mut s = [0; 3];
    for k in 0..3 {
        s[k] = (d[k] + b.lo[k] - a.hi[k]).max(a.lo[k] - d[k] - b.hi[k]);
    }
    s
}

/// The exact pair entry of B at offset `d` from A.
pub(crate) fn compute_pair(a: &Shape, b: &Shape, d: [i32; 3]) -> PairEntry {
    match (&a.single, &b.single) {
        (Some(sa), Some(sb)) => compute_pair_single(a, sa, b, sb, d),
        _ => compute_pair_runs(a, b, d),
    }
}

/// [`compute_pair`] for two shapes of single-run columns (the same result as
/// `compute_pair_runs`, about twice as fast: spheres' pair entries cost what they
/// cost before bodies of several runs per column came in).
#[inline(never)]
fn compute_pair_single(
    a: &Shape,
    (acols, adcols): &SingleRuns,
    b: &Shape,
    (bcols, bdcols): &SingleRuns,
    d: [i32; 3],
) -> PairEntry {
    let col = |s: &Shape, cols: &[(i32, i32)], x: i32, y: i32| -> Option<(i32, i32)> {
        if x < s.lo[0] || x > s.hi[0] || y < s.lo[1] || y > s.hi[1] {
            return None;
        }
        let c = cols[((x - s.lo[0]) * s.wy + (y - s.lo[1])) as usize];
        (c.0 <= c.1).then_some(c)
    };
    let dcol = |s: &Shape, cols: &[(i32, i32)], x: i32, y: i32| -> Option<(i32, i32)> {
        if x < s.lo[0] - 1 || x > s.hi[0] + 1 || y < s.lo[1] - 1 || y > s.hi[1] + 1 {
            return None;
        }
        let c = cols[((x - s.lo[0] + 1) * s.dwy + (y - s.lo[1] + 1)) as usize];
        (c.0 <= c.1).then_some(c)
    };
    let mut mask = 0u32;
    let x0 = a.lo[0].max(b.lo[0] + d[0] - 1);
    let x1 = a.hi[0].min(b.hi[0] + d[0] + 1);
    let y0 = a.lo[1].max(b.lo[1] + d[1] - 1);
    let y1 = a.hi[1].min(b.hi[1] + d[1] + 1);
    for ax in x0..=x1 {
        for ay in y0..=y1 {
            let Some((z0, z1)) = col(a, acols, ax, ay) else {
                continue;
            };
            for mx in -1..=1 {
                for my in -1..=1 {
                    let Some((b0, b1)) = col(b, bcols, ax + mx - d[0], ay + my - d[1]) else {
                        continue;
                    };
                    let (b0, b1) = (b0 + d[2], b1 + d[2]);
                    for mz in -1..=1 {
                        if z0 + mz <= b1 && b0 <= z1 + mz {
                            mask |= 1 << shift_bit(mx, my, mz);
                        }
                    }
                }
            }
        }
    }
    let mut area = [0u32; 6];
    if mask & REST_BIT == 0 {
        let c = a.centre;
        let x0 = (a.lo[0] - 1).max(b.lo[0] - 1 + d[0]);
        let x1 = (a.hi[0] + 1).min(b.hi[0] + 1 + d[0]);
        let y0 = (a.lo[1] - 1).max(b.lo[1] - 1 + d[1]);
        let y1 = (a.hi[1] + 1).min(b.hi[1] + 1 + d[1]);
        for x in x0..=x1 {
            for y in y0..=y1 {
                let (Some((p0, p1)), Some((q0, q1))) =
                    (dcol(a, adcols, x, y), dcol(b, bdcols, x - d[0], y - d[1]))
                else {
                    continue;
                };
                let lo = p0.max(q0 + d[2]);
                let hi = p1.min(q1 + d[2]);
                for z in lo..=hi {
                    bin_voxel([x as f64 - c, y as f64 - c, z as f64 - c], &mut area);
                }
            }
        }
    }
    PairEntry {
        mask,
        area: area.map(|v| v.min(u16::MAX as u32) as u16),
    }
}

/// [`compute_pair`] for any two shapes (columns of several runs).
fn compute_pair_runs(a: &Shape, b: &Shape, d: [i32; 3]) -> PairEntry {
    let mut mask = 0u32;
    let x0 = a.lo[0].max(b.lo[0] + d[0] - 1);
    let x1 = a.hi[0].min(b.hi[0] + d[0] + 1);
    let y0 = a.lo[1].max(b.lo[1] + d[1] - 1);
    let y1 = a.hi[1].min(b.hi[1] + d[1] + 1);
    for ax in x0..=x1 {
        for ay in y0..=y1 {
            let ra = a.runs(ax, ay);
            if ra.is_empty() {
                continue;
            }
            for mx in -1..=1 {
                for my in -1..=1 {
                    let rb = b.runs(ax + mx - d[0], ay + my - d[1]);
                    for &(z0, z1) in ra {
                        for &(b0, b1) in rb {
                            let (b0, b1) = (b0 + d[2], b1 + d[2]);
                            for mz in -1..=1 {
                                if z0 + mz <= b1 && b0 <= z1 + mz {
                                    mask |= 1 << shift_bit(mx, my, mz);
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    let mut area = [0u32; 6];
    if mask & REST_BIT == 0 {
        let c = a.centre;
        let x0 = (a.lo[0] - 1).max(b.lo[0] - 1 + d[0]);
        let x1 = (a.hi[0] + 1).min(b.hi[0] + 1 + d[0]);
        let y0 = (a.lo[1] - 1).max(b.lo[1] - 1 + d[1]);
        let y1 = (a.hi[1] + 1).min(b.hi[1] + 1 + d[1]);
        for x in x0..=x1 {
            for y in y0..=y1 {
                let (pa, pb) = (a.druns(x, y), b.druns(x - d[0], y - d[1]));
                let (mut i, mut j) = (0, 0);
                while i < pa.len() && j < pb.len() {
                    let (p0, p1) = pa[i];
                    let (q0, q1) = (pb[j].0 + d[2], pb[j].1 + d[2]);
                    for z in p0.max(q0)..=p1.min(q1) {
                        bin_voxel([x as f64 - c, y as f64 - c, z as f64 - c], &mut area);
                    }
                    if p1 < q1 {
                        i += 1;
                    } else {
                        j += 1;
                    }
                }
            }
        }
    }
    PairEntry {
        mask,
        area: area.map(|v| v.min(u16::MAX as u32) as u16),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grain::{FACES, MOVES};
    use std::collections::HashSet;

    fn voxels(s: &Shape) -> HashSet<[i32; 3]> {
        let mut v = HashSet::new();
        s.for_each_voxel(|o| {
            v.insert(o);
        });
        v
    }

    fn dilate(v: &HashSet<[i32; 3]>) -> HashSet<[i32; 3]> {
        let mut out = v.clone();
        for o in v {
            for m in MOVES {
                out.insert([o[0] + m[0], o[1] + m[1], o[2] + m[2]]);
            }
        }
        out
    }

    #[test]
    fn face_bits_match_faces() {
        for (k, f) in FACES.iter().enumerate() {
            assert_eq!(FACE_BITS[k], 1 << shift_bit(f[0], f[1], f[2]));
        }
        for (i, m) in MOVES.iter().enumerate() {
            assert_eq!(shift_bit(m[0], m[1], m[2]), i as u32);
        }
    }

    /// The column-form pair test agrees with brute-force voxel sets, for unequal
    /// sizes and both rules.
    #[test]
    fn pair_entries_match_brute_force() {
        let pairs = [
            (
                Shape::new(Digitisation::Paper, 3),
                Shape::new(Digitisation::Paper, 2),
            ),
            (
                Shape::new(Digitisation::Genmic, 6),
                Shape::new(Digitisation::Genmic, 3),
            ),
            (
                Shape::new(Digitisation::Genmic, 2),
                Shape::new(Digitisation::Genmic, 9),
            ),
        ];
        for (a, b) in &pairs {
            let va = voxels(a);
            let vb = voxels(b);
            assert_eq!(va.len() as u32, a.volume);
            let da = dilate(&va);
            let db = dilate(&vb);
            let r = a.ext + b.ext + 3;
            for dx in -r..=r {
                for dy in [-1, 0, 2] {
                    for dz in -r..=r {
                        let d = [dx, dy, dz];
                        let e = compute_pair(a, b, d);
                        let vbd: HashSet<[i32; 3]> = vb
                            .iter()
                            .map(|o| [o[0] + d[0], o[1] + d[1], o[2] + d[2]])
                            .collect();
                        let mut mask = 0;
                        for mx in -1..=1 {
                            for my in -1..=1 {
                                for mz in -1..=1 {
                                    if va
                                        .iter()
                                        .any(|o| vbd.contains(&[o[0] + mx, o[1] + my, o[2] + mz]))
                                    {
                                        mask |= 1 << shift_bit(mx, my, mz);
                                    }
                                }
                            }
                        }
                        assert_eq!(e.mask, mask, "mask at {d:?}");
                        if mask & REST_BIT == 0 {
                            let mut bins = [0u32; 6];
                            for o in &da {
                                if db.contains(&[o[0] - d[0], o[1] - d[1], o[2] - d[2]]) {
                                    let c = a.centre;
                                    bin_voxel(
                                        [o[0] as f64 - c, o[1] as f64 - c, o[2] as f64 - c],
                                        &mut bins,
                                    );
                                }
                            }
                            assert_eq!(e.area, bins.map(|v| v as u16), "area at {d:?}");
                        }
                    }
                }
            }
        }
    }

    /// The single-run form of the pair tests gives what the form of several runs gives
    /// (spheres of both rules, unequal sizes, every offset of the interaction box).
    #[test]
    fn single_run_form_agrees_with_the_runs_form() {
        for (a, b) in [
            (
                Shape::new(Digitisation::Paper, 4),
                Shape::new(Digitisation::Paper, 2),
            ),
            (
                Shape::new(Digitisation::Genmic, 6),
                Shape::new(Digitisation::Genmic, 5),
            ),
        ] {
            assert!(a.single.is_some() && b.single.is_some());
            let r = a.ext + b.ext + 3;
            for dx in -r..=r {
                for dy in -r..=r {
                    for dz in -r..=r {
                        let d = [dx, dy, dz];
                        assert_eq!(compute_pair(&a, &b, d), compute_pair_runs(&a, &b, d));
                    }
                }
            }
        }
    }

    #[test]
    fn floor_area_of_paper_sphere() {
        // r = 9: the lowest body layer is one voxel, its dilation 3x3 = 9 voxels, all
        // z-dominant.
        let s = Shape::new(Digitisation::Paper, 9);
        assert_eq!(s.floor_area, [0, 0, 0, 0, 0, 9 * 6]);
        assert_eq!(s.top_area, [0, 0, 0, 0, 9 * 6, 0]);
        assert_eq!(s.slices.iter().sum::<u32>(), 3071);
    }
}
