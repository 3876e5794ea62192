//! Surface-area adjustment of one split by swapping boundary voxels by local curvature.
//!
//! The faces a voxel shares with pore do not change when its clinker phase does, so
//! every swap of a "measured side" voxel `m` with an "other side" voxel `o` moves the
//! measured side's surface by exactly `pore_faces(o) - pore_faces(m)` and keeps both
//! volumes. To raise the measured side's surface, interior measured voxels (no pore
//! face) become other, surface other voxels become measured; to lower it, the reverse.
//! The voxels to flip are chosen by local curvature: the fraction of measured voxels
//! among the parent voxels in a sphere of radius 3 voxels around each one (the
//! `Paper` digitisation, 123 voxels). Measured voxels with the lowest fraction (tips
//! sticking into the other phase) and other voxels with the highest (dents in the
//! measured phase) go first, so the swaps smooth the interfaces rather than scatter
//! noise. Swaps run in batches (at most 2 % of the candidates, curvatures recomputed
//! between batches) until the measured side's surface fraction is within the tolerance
//! of the target, or no swap of the needed kind is left.

use crate::grain::{Digitisation, Grain, Offset};
use crate::image::PhaseImage;
use crate::phase::PhaseId;

/// What the adjustment did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SwapOutcome {
    pub swaps: usize,
    pub achieved: f64,
    pub met: bool,
}

pub(crate) struct SwapJob<'a> {
    /// Candidate voxel indices (non-fine parent voxels).
    pub candidates: &'a [usize],
    /// Pore faces of each candidate.
    pub pore_faces: &'a [u8],
    /// Membership of the measured side (by phase id, fines included).
    pub measured: &'a [bool; 256],
    /// Membership of the parent.
    pub parent: &'a [bool; 256],
    pub measured_rep: PhaseId,
    pub other_rep: PhaseId,
    /// Faces of the measured side and of the parent, over all their voxels.
    pub measured_faces: u64,
    pub parent_faces: u64,
    pub target: f64,
    pub tolerance: f64,
}

/// The sphere template as offsets, with their linear-index shifts for the fast path.
struct Template {
    offsets: Vec<Offset>,
    linear: Vec<isize>,
    reach: i32,
}

impl Template {
    fn new(img: &PhaseImage) -> Self {
        let offsets = Grain::new(Digitisation::Paper, 3).body;
        let [_, ny, nz] = img.lattice.dims;
        let linear = offsets
            .iter()
            .map(|o| (o[0] as isize * ny as isize + o[1] as isize) * nz as isize + o[2] as isize)
            .collect();
        Template {
            offsets,
            linear,
            reach: 3,
        }
    }
}

fn curvature(img: &PhaseImage, t: &Template, job: &SwapJob, i: usize) -> f64 {
    let l = &img.lattice;
    let c = l.coords(i);
    let (mut m, mut p) = (0u32, 0u32);
    let mut count = |v: u8| {
        let v = v as usize;
        if job.parent[v] {
            p += 1;
            if job.measured[v] {
                m += 1;
            }
        }
    };
    let inside =
        (0..3).all(|a| c[a] as i32 >= t.reach && (c[a] as i32) < l.dims[a] as i32 - t.reach);
    if inside {
        for &d in &t.linear {
            count(img.voxels[(i as isize + d) as usize]);
        }
    } else {
        for o in &t.offsets {
            let q = [
                c[0] as i64 + o[0] as i64,
                c[1] as i64 + o[1] as i64,
                c[2] as i64 + o[2] as i64,
            ];
            if let Some(j) = l.index_wrapped(q) {
                count(img.voxels[j]);
            }
        }
    }
    if p == 0 {
        0.0
    } else {
        m as f64 / p as f64
    }
}

fn on_interface(img: &PhaseImage, job: &SwapJob, i: usize, is_m: bool) -> bool {
    let l = &img.lattice;
    let c = l.coords(i);
    crate::grain::FACES.iter().any(|f| {
        let q = [
            c[0] as i64 + f[0] as i64,
            c[1] as i64 + f[1] as i64,
            c[2] as i64 + f[2] as i64,
        ];
        l.index_wrapped(q).is_some_and(|j| {
            let v = img.voxels[j] as usize;
            job.parent[v] && job.measured[v] != is_m
        })
    })
}

pub(crate) fn adjust(img: &mut PhaseImage, job: &SwapJob) -> SwapOutcome {
    let sphere = Template::new(img);
    let total = job.parent_faces as f64;
    let mut fm = job.measured_faces as i64;
    let mut swaps = 0usize;
    if job.parent_faces == 0 {
        return SwapOutcome {
            swaps,
            achieved: 0.0,
            met: true,
        };
    }
    let cap = (job.candidates.len() / 50).max(64);
    for _round in 0..1000 {
        let diff = job.target * total - fm as f64;
        if diff.abs() <= job.tolerance * total {
            break;
        }
        let raise = diff > 0.0;
        let mut donors: Vec<(f64, usize, u8)> = Vec::new();
        let mut receivers: Vec<(f64, usize, u8)> = Vec::new();
        for (k, &i) in job.candidates.iter().enumerate() {
            let pf = job.pore_faces[k];
            let is_m = job.measured[img.voxels[i] as usize];
            let want = if is_m {
                (pf == 0) == raise
            } else {
                (pf > 0) == raise
            };
            if want {
                // Only voxels on an interface (a face neighbour on the parent's other
                // side) need the sphere count; the rest are all one side locally.
                let kappa = if on_interface(img, job, i, is_m) {
                    curvature(img, &sphere, job, i)
                } else if is_m {
                    1.0
                } else {
                    0.0
                };
                if is_m {
                    donors.push((kappa, i, pf));
                } else {
                    receivers.push((kappa, i, pf));
                }
            }
        }
        donors.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        receivers.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let need = diff.abs();
        let mut moved = 0.0;
        let mut n = 0;
        for (d, r) in donors.iter().zip(&receivers) {
            if moved >= need || n >= cap {
                break;
            }
            img.voxels[d.1] = job.other_rep;
            img.voxels[r.1] = job.measured_rep;
            let delta = r.2 as i64 - d.2 as i64;
            fm += delta;
            moved += delta.unsigned_abs() as f64;
            n += 1;
        }
        swaps += n;
        if n == 0 {
            break;
        }
    }
    let achieved = fm as f64 / total;
    SwapOutcome {
        swaps,
        achieved,
        met: (achieved - job.target).abs() <= job.tolerance,
    }
}
