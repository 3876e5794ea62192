//! Coordination numbers from a particle image.
//!
//! The paper's rule (section 2.3): particle B touches particle A when a voxel of B lies
//! in A's Moore neighbourhood (the 26-neighbour shell of A's body): two bodies at most
//! one voxel apart diagonally. The strict rule counts only face neighbours (a voxel of
//! B one step along x, y or z from a voxel of A). Each contact is counted once per
//! particle. Particles with fewer than 4 contacts are rattlers. Axes are periodic or
//! walled as the lattice says.

use crate::grain::{FACES, MOVES};
use crate::image::ParticleImage;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Coordination statistics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Coordination {
    /// Particles counted (ids with at least `min_voxels` voxels).
    pub particles: usize,
    /// Mean contacts per particle, paper (Moore) rule.
    pub mean_moore: f64,
    /// Mean contacts per particle, face rule.
    pub mean_face: f64,
    /// Number of particles with k contacts (Moore rule), k ascending.
    pub histogram_moore: BTreeMap<usize, usize>,
    /// Number of particles with k contacts (face rule).
    pub histogram_face: BTreeMap<usize, usize>,
    /// Particles with fewer than 4 contacts (Moore rule).
    pub rattlers: usize,
    /// Mean contacts excluding rattlers (Moore rule).
    pub mean_moore_without_rattlers: f64,
    /// Smallest particle counted, in voxels.
    pub min_voxels: u32,
}

/// Contacts of every particle: `(moore, face)` neighbour sets as sorted id lists.
///
/// ```
/// // Two one-voxel particles diagonal to each other: Moore contact, no face contact.
/// let mut p = cempack::ParticleImage::empty(cempack::Lattice::periodic([4, 4, 4], 1.0));
/// p.ids[p.lattice.index(0, 0, 0)] = 2;
/// p.ids[p.lattice.index(1, 1, 0)] = 3;
/// let c = cempack::analysis::coordination::contacts(&p);
/// assert_eq!(c[&2].0, vec![3]);
/// assert!(c[&2].1.is_empty());
/// ```
pub fn contacts(p: &ParticleImage) -> BTreeMap<u32, (Vec<u32>, Vec<u32>)> {
    let l = p.lattice;
    let mut out: BTreeMap<u32, (Vec<u32>, Vec<u32>)> = BTreeMap::new();
    for i in 0..l.len() {
        let a = p.ids[i];
        if a == 0 {
            continue;
        }
        let [x, y, z] = l.coords(i);
        let e = out.entry(a).or_default();
        for m in MOVES {
            let Some(j) = l.index_wrapped([
                x as i64 + m[0] as i64,
                y as i64 + m[1] as i64,
                z as i64 + m[2] as i64,
            ]) else {
                continue;
            };
            let b = p.ids[j];
            if b != 0 && b != a {
                e.0.push(b);
                if FACES.contains(&m) {
                    e.1.push(b);
                }
            }
        }
    }
    for (moore, face) in out.values_mut() {
        moore.sort_unstable();
        moore.dedup();
        face.sort_unstable();
        face.dedup();
    }
    out
}

/// Coordination statistics of the particles with at least `min_voxels` voxels
/// (contacts with smaller particles still count).
///
/// ```
/// let mut p = cempack::ParticleImage::empty(cempack::Lattice::periodic([6, 6, 6], 1.0));
/// p.ids[p.lattice.index(0, 0, 0)] = 2;
/// p.ids[p.lattice.index(1, 0, 0)] = 3;
/// let c = cempack::analysis::coordination::coordination(&p, 1);
/// assert_eq!((c.particles, c.mean_moore, c.mean_face, c.rattlers), (2, 1.0, 1.0, 2));
/// ```
pub fn coordination(p: &ParticleImage, min_voxels: u32) -> Coordination {
    let mut size: BTreeMap<u32, u32> = BTreeMap::new();
    for &id in &p.ids {
        if id != 0 {
            *size.entry(id).or_default() += 1;
        }
    }
    let all = contacts(p);
    let mut hm = BTreeMap::new();
    let mut hf = BTreeMap::new();
    let (mut n, mut sm, mut sf, mut rattlers, mut s_nr, mut n_nr) =
        (0usize, 0usize, 0usize, 0usize, 0usize, 0usize);
    for (id, (m, f)) in &all {
        if size[id] < min_voxels {
            continue;
        }
        n += 1;
        sm += m.len();
        sf += f.len();
        *hm.entry(m.len()).or_insert(0) += 1;
        *hf.entry(f.len()).or_insert(0) += 1;
        if m.len() < 4 {
            rattlers += 1;
        } else {
            s_nr += m.len();
            n_nr += 1;
        }
    }
    let mean = |s: usize, n: usize| if n > 0 { s as f64 / n as f64 } else { 0.0 };
    Coordination {
        particles: n,
        mean_moore: mean(sm, n),
        mean_face: mean(sf, n),
        histogram_moore: hm,
        histogram_face: hf,
        rattlers,
        mean_moore_without_rattlers: mean(s_nr, n_nr),
        min_voxels,
    }
}
