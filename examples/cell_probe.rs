//! Probe the periodic cell: `cargo run --release --example cell_probe -- SIZE COUNT COF SEED [CUT_EVERY PATIENCE]`
//! (paper digitisation, one class, compressed until jammed). Prints one line of figures.
use cempack::engine::cell::{self, CellParams, CellSpec};
use cempack::engine::GrainClass;
use cempack::grain::Digitisation;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let size: u32 = a[1].parse().unwrap();
    let count: usize = a[2].parse().unwrap();
    let cof: f64 = a[3].parse().unwrap();
    let seed: u64 = a[4].parse().unwrap();
    let mut p = CellParams::default();
    if a.len() > 6 {
        p.cut_every = a[5].parse().unwrap();
        p.patience = a[6].parse().unwrap();
    }
    p.contact.cof = cof;
    p.contact.seed = seed;
    let vol = cempack::grain::Grain::new(Digitisation::Paper, size).volume() as f64;
    let side = ((count as f64 * vol / 0.6).cbrt()).ceil() as usize;
    let spec = CellSpec {
        dims: [side; 3],
        resolution_um: 1.0,
        digitisation: Digitisation::Paper,
        classes: vec![GrainClass { size, count }],
        to_jam: true,
    };
    let t = std::time::Instant::now();
    let r = cell::run(&p, &spec, &cempack::progress::Silent).unwrap();
    println!(
        "size {size} n {count} cof {cof} seed {seed}: phi {:.4} stop {} it {} dims {:?} cuts {:?} failed {:?} Z {:.2} face {:.2} q6 {:.4} rejected {} {:.1}s",
        r.packing_fraction, r.stop.name(), r.iterations, r.dims, r.cuts, r.failed_cuts,
        r.coordination_mean, r.face_contacts_mean, r.q6, r.rejected_cuts, t.elapsed().as_secs_f64()
    );
}
