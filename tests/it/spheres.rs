//! A tiny deterministic test microstructure: random non-overlapping digitised spheres
//! (genmic rule) in a periodic box, all cement (phase 1), with one-voxel fines, and its
//! particle image (ids from 2). Used by the clinker tests and the clinker benchmark.
#![allow(dead_code)]

use cempack::grain::{Digitisation, Grain};
use cempack::{Lattice, ParticleImage, PhaseImage};
use rand::Rng as _;

/// The cement140 PSD as genmic classes (diameter in voxels at 1 um, volume share),
/// largest first, classes above `max_d` merged into `max_d`; diameter 1 = fines.
pub fn cement140_classes(max_d: u32) -> Vec<(u32, f64)> {
    let psd = cempack::io::psd_table::builtin("cement140").unwrap();
    let mut out: Vec<(u32, f64)> = Vec::new();
    for (d, f) in psd.classes(Digitisation::Genmic, 1.0) {
        let d = d.min(max_d);
        match out.iter_mut().find(|c| c.0 == d) {
            Some(c) => c.1 += f,
            None => out.push((d, f)),
        }
    }
    out
}

/// Spheres of `classes` placed largest first by random sequential addition until
/// each class's share of `solid * box` voxels is reached.
pub fn sphere_paste(
    n: usize,
    solid: f64,
    classes: &[(u32, f64)],
    seed: u64,
) -> (PhaseImage, ParticleImage) {
    let lattice = Lattice::periodic([n, n, n], 1.0);
    let mut img = PhaseImage::pore(lattice);
    let mut pimg = ParticleImage::empty(lattice);
    let mut rng = cempack::rng::stream(seed, "test/spheres");
    let target = solid * lattice.len() as f64;
    let mut next_id = 2u32;
    let mut carry = 0.0;
    for &(d, share) in classes {
        let body: Vec<[i32; 3]> = if d == 1 {
            vec![[0, 0, 0]]
        } else {
            Grain::new(Digitisation::Genmic, d).body
        };
        let want = share * target + carry;
        let count = (want / body.len() as f64).round() as usize;
        carry = want - (count * body.len()) as f64;
        let mut placed = 0;
        let mut tries = 0u64;
        while placed < count && tries < 2_000_000 {
            tries += 1;
            let c = [
                rng.random_range(0..n) as i64,
                rng.random_range(0..n) as i64,
                rng.random_range(0..n) as i64,
            ];
            let idx: Vec<usize> = body
                .iter()
                .map(|o| {
                    lattice
                        .index_wrapped([c[0] + o[0] as i64, c[1] + o[1] as i64, c[2] + o[2] as i64])
                        .unwrap()
                })
                .collect();
            if idx.iter().any(|&i| img.voxels[i] != 0) {
                continue;
            }
            for &i in &idx {
                img.voxels[i] = 1;
                pimg.ids[i] = next_id;
            }
            next_id += 1;
            placed += 1;
        }
    }
    (img, pimg)
}
