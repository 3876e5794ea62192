//! Measures of a packed bed: bulk packing fraction by a window rule, the z-profile,
//! coordination (the paper's Moore-shell rule and a strict face-contact count) and
//! rattlers. The rules are specified in `formats/engine.md` and `formats/bed-json.md`.

use serde::{Deserialize, Serialize};

/// A z-window of the bed, `[z0, z1)` in voxels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Window {
    /// First slice.
    pub z0: usize,
    /// One past the last slice.
    pub z1: usize,
    /// How the window was chosen.
    pub rule: String,
}

/// The bulk window: from `floor_d` mean diameters above the floor to 2 mean diameters
/// below the top of the bed; when the bed is too short for that, its middle half.
///
/// ```
/// let w = cempack::engine::measure::bulk_window(200, 18.0, 2.0);
/// assert_eq!((w.z0, w.z1), (36, 164));
/// let short = cempack::engine::measure::bulk_window(60, 18.0, 2.0);
/// assert_eq!((short.z0, short.z1), (15, 45));
/// ```
pub fn bulk_window(top: usize, mean_diameter: f64, floor_d: f64) -> Window {
    let z0 = (floor_d * mean_diameter).round() as usize;
    let cut = (2.0 * mean_diameter).round() as usize;
    if top > z0 + cut + 1 {
        Window {
            z0,
            z1: top - cut,
            rule: format!("{floor_d} d above the floor to 2 d below the bed top"),
        }
    } else {
        Window {
            z0: top / 4,
            z1: (3 * top / 4).max(top / 4 + 1),
            rule: format!("middle half of the bed (shorter than {floor_d} d + 2 d + 1 voxel)"),
        }
    }
}

/// Measures of a bed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Measures {
    /// Solid fraction in the bulk window.
    pub packing_fraction_bulk: f64,
    /// The bulk window (2 d above the floor to 2 d below the top).
    pub bulk_window: Window,
    /// Solid fraction in the deep window (4 d above the floor to 2 d below the top).
    pub packing_fraction_deep: f64,
    /// The deep window.
    pub deep_window: Window,
    /// Solid fraction of the whole bed up to its top.
    pub packing_fraction_bed: f64,
    /// Top of the bed: one above the volume-weighted 98th percentile of the grains'
    /// highest voxels.
    pub bed_top: usize,
    /// Volume-weighted mean diameter `d` in voxels.
    pub mean_diameter: f64,
    /// Bed height in mean diameters.
    pub bed_height_diameters: f64,
    /// Particles whose centre lies in the bulk window.
    pub bulk_particles: usize,
    /// Mean coordination of the bulk particles by the paper's rule: other bodies
    /// meeting the particle's Moore shell.
    pub coordination_mean: f64,
    /// Histogram of that coordination (index = number of contacts).
    pub coordination_histogram: Vec<u64>,
    /// Mean strict face-contact count of the bulk particles: other bodies that block
    /// one of the 6 orthogonal one-voxel moves.
    pub face_contacts_mean: f64,
    /// Histogram of the strict face-contact count.
    pub face_contacts_histogram: Vec<u64>,
    /// Bulk particles with fewer than 4 Moore-shell contacts (bodies and walls).
    pub rattlers: usize,
    /// `rattlers / bulk_particles`.
    pub rattler_fraction: f64,
    /// Solid fraction of each z slice up to the bed top.
    pub profile: Vec<f64>,
}

pub(crate) struct Input<'a> {
    pub dims: [usize; 3],
    pub profile: &'a [i64],
    pub top: usize,
    pub mean_diameter: f64,
    pub centres_z: &'a [f64],
    pub moore: &'a [u32],
    pub face: &'a [u32],
    pub walls: &'a [u32],
}

fn hist(v: impl Iterator<Item = u32>) -> Vec<u64> {
    let mut h: Vec<u64> = Vec::new();
    for x in v {
        let x = x as usize;
        if h.len() <= x {
            h.resize(x + 1, 0);
        }
        h[x] += 1;
    }
    h
}

fn mean_of(h: &[u64]) -> f64 {
    let n: u64 = h.iter().sum();
    if n == 0 {
        return 0.0;
    }
    h.iter()
        .enumerate()
        .map(|(k, &c)| k as f64 * c as f64)
        .sum::<f64>()
        / n as f64
}

pub(crate) fn compute(inp: Input) -> Measures {
    let area = (inp.dims[0] * inp.dims[1]) as f64;
    let top = inp.top.min(inp.profile.len()).max(1);
    let phi = |w: &Window| {
        let z1 = w.z1.min(inp.profile.len());
        let z0 = w.z0.min(z1);
        let s: i64 = inp.profile[z0..z1].iter().sum();
        s as f64 / (area * (z1 - z0).max(1) as f64)
    };
    let bulk = bulk_window(top, inp.mean_diameter, 2.0);
    let deep = bulk_window(top, inp.mean_diameter, 4.0);
    let in_bulk: Vec<usize> = (0..inp.centres_z.len())
        .filter(|&i| {
            let z = inp.centres_z[i];
            z >= bulk.z0 as f64 && z < bulk.z1 as f64
        })
        .collect();
    let ch = hist(in_bulk.iter().map(|&i| inp.moore[i]));
    let fh = hist(in_bulk.iter().map(|&i| inp.face[i]));
    let rattlers = in_bulk
        .iter()
        .filter(|&&i| inp.moore[i] + inp.walls[i] < 4)
        .count();
    let bed_solid: i64 = inp.profile[..top].iter().sum();
    Measures {
        packing_fraction_bulk: phi(&bulk),
        packing_fraction_deep: phi(&deep),
        packing_fraction_bed: bed_solid as f64 / (area * top as f64),
        bed_top: top,
        mean_diameter: inp.mean_diameter,
        bed_height_diameters: top as f64 / inp.mean_diameter.max(1e-9),
        bulk_particles: in_bulk.len(),
        coordination_mean: mean_of(&ch),
        coordination_histogram: ch,
        face_contacts_mean: mean_of(&fh),
        face_contacts_histogram: fh,
        rattlers,
        rattler_fraction: rattlers as f64 / in_bulk.len().max(1) as f64,
        profile: inp.profile[..top]
            .iter()
            .map(|&v| v as f64 / area)
            .collect(),
        bulk_window: bulk,
        deep_window: deep,
    }
}
