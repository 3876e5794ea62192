//! Grain shapes in column form and the exact pair tests computed from centre offsets.
//!
//! A digitised sphere is stored as one z-interval per (x, y) column of its bounding box
//! (every column of a digitised sphere is contiguous), for the body and for the body
//! dilated by its Moore shell. Every pair quantity the engine needs is then an exact
//! function of the two shapes and the integer offset `d` between their reference voxels:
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

/// A digitised sphere in column form.
#[derive(Debug, Clone)]
pub(crate) struct Shape {
    /// Size parameter of the grain rule.
    pub size: u32,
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
    /// Sphere centre relative to the reference voxel (same on every axis).
    pub centre: f64,
    /// Largest Euclidean distance of a body voxel from the centre.
    pub reach: f64,
    wy: i32,
    cols: Vec<(i32, i32)>,
    dwy: i32,
    dcols: Vec<(i32, i32)>,
    /// D2 area with the bottom wall when the body touches it, binned.
    pub floor_area: [u32; 6],
    /// D2 area with the top wall when the body touches it, binned.
    pub top_area: [u32; 6],
    /// Body voxels per z offset, from `lo[2]` to `hi[2]`.
    pub slices: Vec<u32>,
}

const EMPTY: (i32, i32) = (1, 0);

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

impl Shape {
    /// Digitise a grain and build its columns.
    pub fn new(rule: Digitisation, size: u32) -> Shape {
        let g = Grain::new(rule, size);
        let (lo, hi) = (g.lo, g.hi);
        let wy = hi[1] - lo[1] + 1;
        let wx = hi[0] - lo[0] + 1;
        let mut cols = vec![EMPTY; (wx * wy) as usize];
        let mut slices = vec![0u32; (hi[2] - lo[2] + 1) as usize];
        for o in &g.body {
            let c = &mut cols[((o[0] - lo[0]) * wy + (o[1] - lo[1])) as usize];
            if c.0 > c.1 {
                *c = (o[2], o[2]);
            } else {
                c.0 = c.0.min(o[2]);
                c.1 = c.1.max(o[2]);
            }
            slices[(o[2] - lo[2]) as usize] += 1;
        }
        // Dilated columns: union of the 3x3 neighbour columns grown by one in z. Body
        // columns are nested intervals around the centre, so the union is an interval.
        let dwx = wx + 2;
        let dwy = wy + 2;
        let mut dcols = vec![EMPTY; (dwx * dwy) as usize];
        for x in lo[0] - 1..=hi[0] + 1 {
            for y in lo[1] - 1..=hi[1] + 1 {
                let mut acc = EMPTY;
                for ux in -1..=1 {
                    for uy in -1..=1 {
                        let (cx, cy) = (x + ux, y + uy);
                        if cx < lo[0] || cx > hi[0] || cy < lo[1] || cy > hi[1] {
                            continue;
                        }
                        let c = cols[((cx - lo[0]) * wy + (cy - lo[1])) as usize];
                        if c.0 > c.1 {
                            continue;
                        }
                        if acc.0 > acc.1 {
                            acc = (c.0 - 1, c.1 + 1);
                        } else {
                            acc.0 = acc.0.min(c.0 - 1);
                            acc.1 = acc.1.max(c.1 + 1);
                        }
                    }
                }
                dcols[((x - lo[0] + 1) * dwy + (y - lo[1] + 1)) as usize] = acc;
            }
        }
        let ext = lo
            .iter()
            .chain(hi.iter())
            .map(|v| v.abs())
            .max()
            .unwrap_or(0);
        let c = g.centre[0];
        let reach = g
            .body
            .iter()
            .map(|o| {
                let (x, y, z) = (o[0] as f64 - c, o[1] as f64 - c, o[2] as f64 - c);
                x * x + y * y + z * z
            })
            .fold(0.0f64, f64::max)
            .sqrt();
        let mut s = Shape {
            size,
            diameter: g.diameter(),
            volume: g.volume() as u32,
            lo,
            hi,
            ext,
            centre: g.centre[0],
            reach,
            wy,
            cols,
            dwy,
            dcols,
            floor_area: [0; 6],
            top_area: [0; 6],
            slices,
        };
        let (mut fa, mut ta) = ([0u32; 6], [0u32; 6]);
        for x in lo[0] - 1..=hi[0] + 1 {
            for y in lo[1] - 1..=hi[1] + 1 {
                if let Some((z0, z1)) = s.dcol(x, y) {
                    let c = s.centre;
                    if z0 < lo[2] {
                        bin_voxel([x as f64 - c, y as f64 - c, z0 as f64 - c], &mut fa);
                    }
                    if z1 > hi[2] {
                        bin_voxel([x as f64 - c, y as f64 - c, z1 as f64 - c], &mut ta);
                    }
                }
            }
        }
        s.floor_area = fa;
        s.top_area = ta;
        s
    }

    /// Body column at (x, y) relative to the reference voxel.
    #[inline]
    pub fn col(&self, x: i32, y: i32) -> Option<(i32, i32)> {
        if x < self.lo[0] || x > self.hi[0] || y < self.lo[1] || y > self.hi[1] {
            return None;
        }
        let c = self.cols[((x - self.lo[0]) * self.wy + (y - self.lo[1])) as usize];
        (c.0 <= c.1).then_some(c)
    }

    /// Dilated column at (x, y).
    #[inline]
    pub fn dcol(&self, x: i32, y: i32) -> Option<(i32, i32)> {
        if x < self.lo[0] - 1 || x > self.hi[0] + 1 || y < self.lo[1] - 1 || y > self.hi[1] + 1 {
            return None;
        }
        let c = self.dcols[((x - self.lo[0] + 1) * self.dwy + (y - self.lo[1] + 1)) as usize];
        (c.0 <= c.1).then_some(c)
    }

    /// Iterate over body voxel offsets.
    pub fn for_each_voxel(&self, mut f: impl FnMut([i32; 3])) {
        for x in self.lo[0]..=self.hi[0] {
            for y in self.lo[1]..=self.hi[1] {
                if let Some((z0, z1)) = self.col(x, y) {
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
    let mut mask = 0u32;
    let x0 = a.lo[0].max(b.lo[0] + d[0] - 1);
    let x1 = a.hi[0].min(b.hi[0] + d[0] + 1);
    let y0 = a.lo[1].max(b.lo[1] + d[1] - 1);
    let y1 = a.hi[1].min(b.hi[1] + d[1] + 1);
    for ax in x0..=x1 {
        for ay in y0..=y1 {
            let Some((z0, z1)) = a.col(ax, ay) else {
                continue;
            };
            for mx in -1..=1 {
                for my in -1..=1 {
                    let Some((b0, b1)) = b.col(ax + mx - d[0], ay + my - d[1]) else {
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
                let (Some((p0, p1)), Some((q0, q1))) = (a.dcol(x, y), b.dcol(x - d[0], y - d[1]))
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
