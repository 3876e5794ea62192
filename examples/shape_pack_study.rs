//! Packed fraction against cof for cement140's real shapes beside spheres of the same
//! volumes: the same PSD classes, the same protocol (the periodic cell compressed until
//! it jams, `generate`'s calibration protocol), the same box, three seeds.
//!
//! `cargo run --release --example shape_pack_study -- [SIDE] [DMIN] [DMAX] [SEEDS] [ORIENTATIONS]`
//! (defaults 40, 4, 16, 3, 4: a cell planned at 40^3 voxels of 1 um, cement140's PSD
//! classes of 4-16 voxels, seeds 1-3, up to 24 distinct (shape, orientation) bodies per
//! class drawn from 4 orientations per shape). Prints a Markdown table
//! (`reports/shape-packing.md`).

use cempack::engine::cell::{self, CellParams, CellResult, CellSpec};
use cempack::engine::{BodyClass, GrainClass};
use cempack::grain::{Digitisation, Grain};
use cempack::progress::Silent;
use cempack::shape::{builtin, BodyCache};
use rand::Rng as _;
use std::sync::Arc;

/// One packing: (phi at the jam, stop, iterations, Moore coordination, seconds).
type Row = (f64, &'static str, u64, f64, f64);

fn arg<T: std::str::FromStr>(k: usize, default: T) -> T {
    std::env::args()
        .nth(k)
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let side: usize = arg(1, 40);
    let dmin: u32 = arg(2, 4);
    let dmax: u32 = arg(3, 16);
    let seeds: u64 = arg(4, 3);
    let orientations: u32 = arg(5, 4);
    let rule = Digitisation::Genmic;
    let psd = cempack::io::psd_table::builtin("cement140").expect("cement140 PSD");
    let classes: Vec<(u32, f64)> = psd
        .classes(rule, 1.0)
        .into_iter()
        .filter(|c| c.0 >= dmin && c.0 <= dmax)
        .collect();
    let ftot: f64 = classes.iter().map(|c| c.1).sum();
    // Solid of a cell planned at a packed fraction of 0.5 of SIDE^3.
    let solid = 0.5 * (side * side * side) as f64;
    let mut spheres = Vec::new();
    for &(d, f) in &classes {
        let v = Grain::new(rule, d).volume() as f64;
        let n = (solid * f / ftot / v).round() as usize;
        if n > 0 {
            spheres.push(GrainClass { size: d, count: n });
        }
    }
    let n_grains: usize = spheres.iter().map(|c| c.count).sum();
    let sphere_voxels: usize = spheres
        .iter()
        .map(|c| c.count * Grain::new(rule, c.size).volume())
        .sum();
    println!(
        "cement140 classes {dmin}-{dmax} voxels (1 um/voxel): {} classes, {n_grains} grains, {sphere_voxels} sphere voxels; cell planned at {side}^3, compressed to the jam",
        spheres.len()
    );
    let set = builtin("cement140").expect("cement140 shapes");
    let cofs = [0.0, 0.7, 2.0];
    let mut jobs: Vec<(f64, u64, bool)> = Vec::new();
    for &cof in &cofs {
        for seed in 1..=seeds {
            jobs.push((cof, seed, false));
            jobs.push((cof, seed, true));
        }
    }
    let spec = CellSpec {
        dims: [side; 3],
        resolution_um: 1.0,
        digitisation: rule,
        classes: spheres.clone(),
        to_jam: true,
    };
    let run = |cof: f64, seed: u64, real: bool| -> (Row, usize, usize) {
        let mut p = CellParams::default();
        p.contact.cof = cof;
        p.contact.seed = seed;
        let t = std::time::Instant::now();
        let (r, distinct, voxels): (CellResult, usize, usize) = if real {
            // Per class: up to 24 (shape, orientation) bodies at the class's sphere
            // volume, drawn from the seed; the grains take them in turn.
            let mut cache = BodyCache::new(1.0, seed);
            let mut rng = cempack::rng::stream(seed, "study-shapes");
            let mut bodies = Vec::new();
            for c in &spheres {
                let v = Grain::new(rule, c.size).volume() as u64;
                let kinds = c.count.min(24);
                let picks: Vec<Arc<cempack::shape::Body>> = (0..kinds)
                    .map(|_| {
                        let s = rng.random_range(0..set.len());
                        let k = rng.random_range(0..orientations);
                        cache.get(&set, s, v, k)
                    })
                    .collect();
                for (q, b) in picks.iter().enumerate() {
                    let count = c.count / kinds + usize::from(q < c.count % kinds);
                    bodies.push(BodyClass {
                        body: b.clone(),
                        diameter: c.size,
                        count,
                    });
                }
            }
            let voxels = bodies.iter().map(|b| b.count * b.body.volume).sum();
            let none = CellSpec {
                classes: vec![],
                ..spec.clone()
            };
            let r = cell::run_with_bodies(&p, &none, &bodies, &Silent).expect("real-shape cell");
            (r, cache.len(), voxels)
        } else {
            (
                cell::run(&p, &spec, &Silent).expect("sphere cell"),
                spheres.len(),
                sphere_voxels,
            )
        };
        assert_eq!(r.rejected_cuts, 0);
        (
            (
                r.packing_fraction,
                r.stop.name(),
                r.iterations,
                r.coordination_mean,
                t.elapsed().as_secs_f64(),
            ),
            distinct,
            voxels,
        )
    };
    // Two at a time (each run is deterministic on its own).
    let t0 = std::time::Instant::now();
    let mut results: Vec<Option<(Row, usize, usize)>> = vec![None; jobs.len()];
    for pair in (0..jobs.len()).collect::<Vec<_>>().chunks(2) {
        let out: Vec<(usize, (Row, usize, usize))> = std::thread::scope(|s| {
            let hs: Vec<_> = pair
                .iter()
                .map(|&j| {
                    let (cof, seed, real) = jobs[j];
                    s.spawn(move || (j, run(cof, seed, real)))
                })
                .collect();
            hs.into_iter().map(|h| h.join().expect("run")).collect()
        });
        for (j, r) in out {
            let (cof, seed, real) = jobs[j];
            eprintln!(
                "cof {cof} seed {seed} {}: phi {:.4} {} it {} Z {:.2} bodies {} voxels {} {:.1}s",
                if real { "real" } else { "spheres" },
                r.0 .0,
                r.0 .1,
                r.0 .2,
                r.0 .3,
                r.1,
                r.2,
                r.0 .4
            );
            results[j] = Some(r);
        }
    }
    println!();
    println!("| cof | spheres phi (seeds) | mean | real shapes phi (seeds) | mean | real - spheres | Z spheres | Z real |");
    println!("|---|---|---|---|---|---|---|---|");
    for &cof in &cofs {
        let pick = |real: bool| -> Vec<(Row, usize, usize)> {
            jobs.iter()
                .zip(&results)
                .filter(|(j, _)| j.0 == cof && j.2 == real)
                .map(|(_, r)| r.expect("result"))
                .collect()
        };
        let (s, r) = (pick(false), pick(true));
        let mean = |v: &[(Row, usize, usize)], f: fn(&Row) -> f64| {
            v.iter().map(|x| f(&x.0)).sum::<f64>() / v.len() as f64
        };
        let list = |v: &[(Row, usize, usize)]| {
            v.iter()
                .map(|x| format!("{:.3}", x.0 .0))
                .collect::<Vec<_>>()
                .join(" / ")
        };
        let (ms, mr) = (mean(&s, |x| x.0), mean(&r, |x| x.0));
        println!(
            "| {cof} | {} | {ms:.3} | {} | {mr:.3} | {:+.3} | {:.2} | {:.2} |",
            list(&s),
            list(&r),
            mr - ms,
            mean(&s, |x| x.3),
            mean(&r, |x| x.3)
        );
    }
    let stops: Vec<&str> = results
        .iter()
        .map(|r| r.as_ref().expect("r").0 .1)
        .collect();
    println!();
    println!(
        "stops: {:?}; distinct real bodies per run: {:?}; real-shape solid voxels per seed: {:?}; wall {:.0} s (two runs at a time), CPU {:.0} s",
        stops.iter().fold(std::collections::BTreeMap::new(), |mut m, s| {
            *m.entry(*s).or_insert(0) += 1;
            m
        }),
        results
            .iter()
            .zip(&jobs)
            .filter(|(_, j)| j.2 && j.0 == 0.0)
            .map(|(r, _)| r.as_ref().expect("r").1)
            .collect::<Vec<_>>(),
        results
            .iter()
            .zip(&jobs)
            .filter(|(_, j)| j.2 && j.0 == 0.0)
            .map(|(r, _)| r.as_ref().expect("r").2)
            .collect::<Vec<_>>(),
        t0.elapsed().as_secs_f64(),
        results
            .iter()
            .map(|r| r.as_ref().expect("r").0 .4)
            .sum::<f64>()
    );
}
