//! Jam fractions of the periodic cell for a built-in cement's packed grains (the
//! default 100^3 box at 1 um/voxel, w/c 0.40 plan) at the given cofs and seeds:
//! `cargo run --release --example cell_calibrate -- CEMENT COFS SEEDS [START CUT_EVERY PATIENCE]`
//! (COFS and SEEDS comma separated). Prints one line per run and the seconds.
use cempack::generate::example_job;
use cempack::pack_method::{cell, CofSource, PackMethod};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let mut job = example_job([100, 100, 100], 0.4);
    job.max_diameter_um = None;
    job.phases[0].psd = cempack::io::psd_table::builtin(&a[1]).expect("built-in PSD");
    let cofs: Vec<f64> = a[2].split(',').map(|v| v.parse().unwrap()).collect();
    let seeds: Vec<u64> = a[3].split(',').map(|v| v.parse().unwrap()).collect();
    let mut m = PackMethod::new(CofSource::Fixed(0.0));
    if a.len() > 6 {
        m.cell.start_fraction = a[4].parse().unwrap();
        m.cell.cut_every = a[5].parse().unwrap();
        m.cell.patience = a[6].parse().unwrap();
    }
    let plan = cempack::generate::plan(&job, &cempack::GrainLibrary::new()).unwrap();
    let mut cp = cell::cell_for(&job, &plan, m.min_diameter, 1).unwrap();
    cp.spec.to_jam = true;
    for &cof in &cofs {
        for &seed in &seeds {
            let mut p = m.cell.clone();
            p.contact = m.params.clone();
            p.contact.cof = cof;
            p.contact.seed = seed;
            let t = std::time::Instant::now();
            let r = cempack::engine::cell::run(&p, &cp.spec, &cempack::progress::Silent).unwrap();
            println!(
                "{} cof {cof} seed {seed}: phi {:.4} stop {} it {} Z {:.2} face {:.2} q6 {:.4} {:.1}s",
                a[1], r.packing_fraction, r.stop.name(), r.iterations, r.coordination_mean,
                r.face_contacts_mean, r.q6, t.elapsed().as_secs_f64()
            );
        }
    }
}
