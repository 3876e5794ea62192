//! The paper's benchmark: 6000 spheres r = 9 in 400x400x2300, RSA to stable.
//!
//! `cargo bench --bench pack_benchmark -- [--cof C] [--seed S] [--count N] [--box LXxLYxLZ] [--radius R] [--classes SIZE:COUNT,...] [--threads T] [--no-skip] [--trace K]`
//!
//! Prints one line per K iterations (moving, free fall, phi) with `--trace K`, then a
//! summary line with the wall seconds of the RSA start and of the run.

use cempack::grain::Digitisation;
use cempack::pack::{Bed, BedSpec, GrainClass, PackParams};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let get = |k: &str| {
        args.iter()
            .position(|a| a == k)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let mut params = PackParams::default();
    if let Some(c) = get("--cof") {
        params.cof = c.parse().expect("--cof");
    }
    if let Some(s) = get("--seed") {
        params.seed = s.parse().expect("--seed");
    }
    if let Some(g) = get("--gravity") {
        params.gravity = g.parse().expect("--gravity");
    }
    if let Some(m) = get("--max") {
        params.stop.max_iterations = m.parse().expect("--max");
    }
    if let Some(t) = get("--threads") {
        params.threads = t.parse().expect("--threads");
    }
    if args.iter().any(|a| a == "--no-skip") {
        params.free_fall_skip = false;
    }
    let radius: u32 = get("--radius")
        .map(|v| v.parse().expect("--radius"))
        .unwrap_or(9);
    let count: usize = get("--count")
        .map(|v| v.parse().expect("--count"))
        .unwrap_or(6000);
    let dims: Vec<usize> = get("--box")
        .unwrap_or_else(|| "400x400x2300".into())
        .split('x')
        .map(|v| v.parse().expect("--box"))
        .collect();
    let no_settle = args.iter().any(|a| a == "--no-settle");
    if let Some(v) = get("--phi-tol") {
        params.stop.phi_rel_tol = v.parse().expect("--phi-tol");
    }
    let trace: u64 = get("--trace")
        .map(|v| v.parse().expect("--trace"))
        .unwrap_or(0);
    // `--classes SIZE:COUNT,...` (genmic diameters, e.g. from `cempack pack --dry-run`)
    // replaces the mono-sized bed.
    let spec = match get("--classes") {
        Some(list) => BedSpec {
            dims: [dims[0], dims[1], dims[2]],
            resolution_um: 1.0,
            digitisation: Digitisation::Genmic,
            classes: list
                .split(',')
                .map(|t| {
                    let (s, c) = t.split_once(':').expect("--classes SIZE:COUNT,...");
                    GrainClass {
                        size: s.trim().parse().expect("size"),
                        count: c.trim().parse().expect("count"),
                    }
                })
                .collect(),
        },
        None => BedSpec {
            dims: [dims[0], dims[1], dims[2]],
            resolution_um: 1.0,
            digitisation: Digitisation::Paper,
            classes: vec![GrainClass {
                size: radius,
                count,
            }],
        },
    };
    let t0 = Instant::now();
    let mut bed = Bed::from_rsa(&params, &spec).expect("rsa");
    let rsa = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    if trace > 0 {
        loop {
            let s = bed.step();
            if s.iteration % trace == 0 {
                println!(
                    "it {:6} moved {:5} falling {:5} phi {:.4} h {:.1} t {:.2}s",
                    s.iteration,
                    s.moved,
                    s.falling,
                    s.phi_bulk,
                    s.mean_height,
                    t1.elapsed().as_secs_f64()
                );
            }
            if s.iteration >= params.stop.max_iterations {
                break;
            }
            if !no_settle && s.iteration > 2 * params.stop.window && bed.settled() {
                break;
            }
        }
    } else {
        bed.run(&cempack::progress::Silent);
    }
    let run = t1.elapsed().as_secs_f64();
    eprintln!(
        "diag [horizon tries, wall, falling-near, active-near, ok, sum h; parallel iterations, levels, parallel levels, particles in parallel levels]: {:?}",
        bed.diag
    );
    let r = bed.finish();
    let m = &r.measures;
    println!(
        "benchmark r={radius} n={count} box={:?} cof={} seed={}: rsa {:.2} s, run {:.2} s, total {:.2} s, {} iterations ({:?}), bulk phi {:.4}, deep phi {:.4}, Z {:.2}, face Z {:.2}, pair entries {}",
        spec.dims, params.cof, params.seed, rsa, run, rsa + run, r.iterations, r.stop_reason,
        m.packing_fraction_bulk, m.packing_fraction_deep, m.coordination_mean, m.face_contacts_mean, r.pair_entries
    );
}
