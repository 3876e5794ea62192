//! The paper's benchmark: 6000 spheres r = 9 in 400x400x2300, RSA to stable.
//!
//! `cargo bench --bench pack_benchmark -- [--cof C] [--seed S] [--count N] [--size LXxLYxLZ] [--radius R] [--classes SIZE:COUNT,...] [--threads T] [--no-skip] [--trace K] [--trace-deep K [--slab V]] [--no-settle] [--max N]`
//!
//! Prints one line per K iterations (moving, free fall, phi) with `--trace K`, then a
//! summary line with the wall seconds of the RSA start and of the run. The engine's
//! large tables and the heap are in transparent huge pages, as in the `cempack` binary
//! (`cempack::engine::heap_in_huge_pages`; `CEMPACK_HUGE_PAGES=0`: not).
//!
//! `--trace-deep K` prints every K iterations a line `deep it N bulk .. deep .. lower ..
//! upper .. top .. h .. slabs ..`: the bulk and deep phi of [`Measures`], the solid
//! fraction of the lower and upper halves of the bulk window, the bed top, the mean
//! reference height, and the solid fraction of slabs of V voxels (default 18, one
//! diameter of r = 9) from the floor up to the bed top (the last slab may be shorter;
//! its length is printed after a `/`). `--no-settle` runs to `--max N` iterations; with
//! `--trace-deep` it also prints a `settled:` line at the first iteration where the
//! default stop rule would have stopped the run.

use cempack::engine::{Bed, BedSpec, GrainClass, PackParams};
use cempack::grain::Digitisation;
use std::time::Instant;

fn main() {
    // The heap in huge pages, as the `cempack` commands that run the engine have it.
    cempack::engine::heap_in_huge_pages();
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
    let dims: Vec<usize> = get("--size")
        .unwrap_or_else(|| "400x400x2300".into())
        .split('x')
        .map(|v| v.parse().expect("--size"))
        .collect();
    let no_settle = args.iter().any(|a| a == "--no-settle");
    if let Some(v) = get("--phi-tol") {
        params.stop.phi_rel_tol = v.parse().expect("--phi-tol");
    }
    let trace: u64 = get("--trace")
        .map(|v| v.parse().expect("--trace"))
        .unwrap_or(0);
    let trace_deep: u64 = get("--trace-deep")
        .map(|v| v.parse().expect("--trace-deep"))
        .unwrap_or(0);
    let slab: usize = get("--slab")
        .map(|v| v.parse().expect("--slab"))
        .unwrap_or(18);
    assert!(slab > 0, "--slab must be positive");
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
    if trace > 0 || trace_deep > 0 {
        let mut first_settled: Option<u64> = None;
        loop {
            let s = bed.step();
            if trace_deep > 0
                && no_settle
                && first_settled.is_none()
                && s.iteration > 2 * params.stop.window
                && s.iteration < params.stop.max_iterations
                && bed.settled()
            {
                first_settled = Some(s.iteration);
                let m = bed.measures();
                println!(
                    "settled: the default stop rule first fires at it {} (bulk {:.4} deep {:.4})",
                    s.iteration, m.packing_fraction_bulk, m.packing_fraction_deep
                );
            }
            if trace_deep > 0 && s.iteration.is_multiple_of(trace_deep) {
                print_deep(
                    &mut bed,
                    s.iteration,
                    s.mean_height,
                    slab,
                    t1.elapsed().as_secs_f64(),
                );
            }
            if trace > 0 && s.iteration.is_multiple_of(trace) {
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
    eprintln!("{:?}", bed.diag);
    let r = bed.finish();
    let m = &r.measures;
    println!(
        "benchmark r={radius} n={count} box={:?} cof={} seed={}: rsa {:.2} s, run {:.2} s, total {:.2} s, {} iterations ({:?}), bulk phi {:.4}, deep phi {:.4}, Z {:.2}, face Z {:.2}, pair entries {}",
        spec.dims, params.cof, params.seed, rsa, run, rsa + run, r.iterations, r.stop_reason,
        m.packing_fraction_bulk, m.packing_fraction_deep, m.coordination_mean, m.face_contacts_mean, r.pair_entries
    );
}

/// One `--trace-deep` line (see the header).
fn print_deep(bed: &mut Bed, iteration: u64, mean_height: f64, slab: usize, secs: f64) {
    let m = bed.measures();
    let p = &m.profile;
    let mean = |z0: usize, z1: usize| {
        let z1 = z1.min(p.len());
        let z0 = z0.min(z1);
        p[z0..z1].iter().sum::<f64>() / (z1 - z0).max(1) as f64
    };
    let (b0, b1) = (m.bulk_window.z0, m.bulk_window.z1);
    let mid = (b0 + b1) / 2;
    let mut line = format!(
        "deep it {:6} bulk {:.4} deep {:.4} lower {:.4} upper {:.4} top {} h {:.1} t {:.2}s slabs",
        iteration,
        m.packing_fraction_bulk,
        m.packing_fraction_deep,
        mean(b0, mid),
        mean(mid, b1),
        m.bed_top,
        mean_height,
        secs
    );
    let mut z = 0;
    while z < p.len() {
        let z1 = (z + slab).min(p.len());
        line.push_str(&format!(" {:.4}", mean(z, z1)));
        if z1 - z < slab {
            line.push_str(&format!("/{}", z1 - z));
        }
        z = z1;
    }
    println!("{line}");
}
