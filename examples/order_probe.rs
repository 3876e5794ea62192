//! Bond order of mono packings by one rule for the periodic cell and the paper's walled
//! bed (issue 23: "the cell must stay disordered" at cof 0):
//! `cargo run --release --example order_probe -- cell|bed SIZE COUNT COF SEED [CUT_EVERY PATIENCE]`.
//!
//! Bonds are the centre-to-centre vectors of pairs closer than 1.1 d (d the digitised
//! diameter), periodic where the box is; in the bed only pairs with both centres in the
//! bulk window count. Prints phi, the global Q6 of those bonds ([`q6_global`]), the mean
//! number of such neighbours and the fraction of grains with 10 or more (crystal-like).
use cempack::engine::cell::order::q6_global;
use cempack::engine::cell::{self, CellParams, CellSpec};
use cempack::engine::{BedSpec, GrainClass, PackParams};
use cempack::grain::Digitisation;

fn bonds(
    c: &[[f64; 3]],
    dims: [usize; 3],
    periodic: [bool; 3],
    d: f64,
    keep: &dyn Fn(usize) -> bool,
) -> (Vec<[f64; 3]>, Vec<u32>) {
    let cut2 = (1.1 * d) * (1.1 * d);
    let mut out = Vec::new();
    let mut near = vec![0u32; c.len()];
    for i in 0..c.len() {
        for j in i + 1..c.len() {
            let v: [f64; 3] = std::array::from_fn(|a| {
                let mut x = c[j][a] - c[i][a];
                if periodic[a] {
                    let l = dims[a] as f64;
                    x -= l * (x / l).round();
                }
                x
            });
            if v.iter().map(|x| x * x).sum::<f64>() < cut2 {
                near[i] += 1;
                near[j] += 1;
                if keep(i) && keep(j) {
                    out.push(v);
                }
            }
        }
    }
    (out, near)
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let which = a[1].as_str();
    let size: u32 = a[2].parse().unwrap();
    let count: usize = a[3].parse().unwrap();
    let cof: f64 = a[4].parse().unwrap();
    let seed: u64 = a[5].parse().unwrap();
    let grain = cempack::grain::Grain::new(Digitisation::Paper, size);
    let d = grain.diameter() as f64;
    let vol = grain.volume() as f64;
    let t = std::time::Instant::now();
    let (phi, centres, dims, periodic, window) = if which == "cell" {
        let mut p = CellParams::default();
        if a.len() > 7 {
            p.cut_every = a[6].parse().unwrap();
            p.patience = a[7].parse().unwrap();
        }
        p.contact.cof = cof;
        p.contact.seed = seed;
        let side = ((count as f64 * vol / 0.6).cbrt()).ceil() as usize;
        let spec = CellSpec {
            dims: [side; 3],
            resolution_um: 1.0,
            digitisation: Digitisation::Paper,
            classes: vec![GrainClass { size, count }],
            to_jam: true,
        };
        let r = cell::run(&p, &spec, &cempack::progress::Silent).unwrap();
        let c: Vec<[f64; 3]> = r.particles.iter().map(|p| p.centre).collect();
        println!(
            "cell stop {} iterations {} dims {:?} Z(Moore) {:.2} Z(faces) {:.2} q6(Moore bonds) {:.4}",
            r.stop.name(), r.iterations, r.dims, r.coordination_mean, r.face_contacts_mean, r.q6
        );
        (r.packing_fraction, c, r.dims, [true; 3], None)
    } else {
        let p = PackParams {
            cof,
            seed,
            ..Default::default()
        };
        // A base of about 11 d, RSA-loose start four times as tall as the packed bed.
        let side = (11.0 * d).round() as usize;
        let h = (4.0 * count as f64 * vol / 0.6 / (side * side) as f64).ceil() as usize;
        let spec = BedSpec {
            dims: [side, side, h],
            resolution_um: 1.0,
            digitisation: Digitisation::Paper,
            classes: vec![GrainClass { size, count }],
        };
        let r = cempack::engine::run(&p, &spec, &cempack::progress::Silent).unwrap();
        let c: Vec<[f64; 3]> = r.particles.iter().map(|p| p.centre).collect();
        let w = &r.measures.bulk_window;
        println!(
            "bed stop {} iterations {} dims {:?} Z(paper rule) {:.2}",
            r.stop_reason.name(),
            r.iterations,
            r.dims,
            r.measures.coordination_mean
        );
        (
            r.measures.packing_fraction_bulk,
            c,
            r.dims,
            [true, true, false],
            Some((w.z0 as f64, w.z1 as f64)),
        )
    };
    let keep = |i: usize| window.is_none_or(|(z0, z1)| centres[i][2] >= z0 && centres[i][2] < z1);
    let (b, near) = bonds(&centres, dims, periodic, d, &keep);
    let kept: Vec<u32> = (0..centres.len())
        .filter(|&i| keep(i))
        .map(|i| near[i])
        .collect();
    let mean = kept.iter().map(|&v| v as f64).sum::<f64>() / kept.len().max(1) as f64;
    let crystal = kept.iter().filter(|&&v| v >= 10).count() as f64 / kept.len().max(1) as f64;
    println!(
        "{which} size {size} n {count} cof {cof} seed {seed}: phi {phi:.4} q6 {:.4} bonds {} near {mean:.2} ge10 {crystal:.3} grains {} {:.1}s",
        q6_global(&b), b.len(), kept.len(), t.elapsed().as_secs_f64()
    );
}
