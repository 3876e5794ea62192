//! Release benchmark of the clinker distribution (reports/clinker-bench.md):
//! `cargo bench --bench clinker -- [N] [SEED]`.

#[path = "../tests/it/spheres.rs"]
mod spheres;

use cempack::clinker::{distribute_with_particles, ClinkerData};
use cempack::progress::Progress;
use std::sync::Mutex;
use std::time::Instant;

/// Records when each split starts.
struct Clock(Mutex<Vec<(String, Instant)>>);

impl Progress for Clock {
    fn update(&self, _stage: &str, _done: u64, _total: u64, message: &str) {
        self.0
            .lock()
            .unwrap()
            .push((message.to_string(), Instant::now()));
    }
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let n: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(100);
    let seed: u64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(1);
    // w/c 0.40: cement volume fraction 1/3.15 / (1/3.15 + 0.40)
    let solid = (1.0 / 3.15) / (1.0 / 3.15 + 0.40);
    let t0 = Instant::now();
    let (mut img, pimg) = spheres::sphere_paste(
        n,
        solid,
        &spheres::cement140_classes(n as u32 * 2 / 5),
        seed,
    );
    let t_build = t0.elapsed().as_secs_f64();
    let data = ClinkerData::builtin("cement140").unwrap();
    let t1 = Instant::now();
    let clock = Clock(Mutex::new(Vec::new()));
    // CLINKER_BENCH_UNIFORM=1: no particle image, fines treated like every voxel.
    let rep = if std::env::var("CLINKER_BENCH_UNIFORM").is_ok() {
        cempack::clinker::distribute(&mut img, &data, seed, &clock).unwrap()
    } else {
        distribute_with_particles(&mut img, &pimg, &data, seed, &clock).unwrap()
    };
    let t_dist = t1.elapsed().as_secs_f64();
    let marks = clock.0.into_inner().unwrap();
    println!("box {n}^3, seed {seed}, solid fraction {:.4} (target {solid:.4}), test image built in {t_build:.2} s", img.solid_fraction());
    println!(
        "distribute: {t_dist:.3} s for {} splits, {} clinker voxels ({} fines)",
        rep.splits.len(),
        rep.clinker_voxels,
        rep.fine_voxels
    );
    let mut prev = t1;
    for (name, t) in &marks {
        print!("{:.3} s before `{name}`; ", (*t - prev).as_secs_f64());
        prev = *t;
    }
    println!(
        "{:.3} s for the final measurements",
        (Instant::now() - prev).as_secs_f64() - 0.0
    );
    println!("| phase | target vol | vol | err | target surf | surf | err |");
    println!("|---|---|---|---|---|---|---|");
    for p in &rep.phases {
        println!(
            "| {} | {:.4} | {:.4} | {:+.4} | {:.4} | {:.4} | {:+.4} |",
            p.phase,
            p.target_volume,
            p.volume,
            p.volume - p.target_volume,
            p.target_surface,
            p.surface,
            p.surface - p.target_surface
        );
    }
    println!();
    println!("| split | file | passes (kept) | field xi um | alpha | swaps | surface met | max err normalised S(r), r<=10um | rms normalised | max err raw S(r), r<=10um |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for s in &rep.splits {
        println!(
            "| {} | {} | {} ({}) | {:.2} | {:.2} | {} | {} | {:.4} | {:.4} | {:.4} |",
            s.name,
            s.file,
            s.passes,
            s.kept_pass,
            s.field_length_um,
            s.field_exponent,
            s.swaps,
            s.surface_met,
            s.max_error_10um,
            s.rms_error,
            s.max_raw_error_10um
        );
    }
    // Ceiling of the silicates' normalised S(r) for a field independent of the cement
    // structure: J perfectly smooth gives (S_P(r) - p phi_P^2) / (phi_P (1 - p phi_P)).
    let sp = cempack::analysis::correlation::two_point(&img, &[1, 2, 3, 4, 5, 6], 10);
    let phi_p = sp.fraction();
    let p = rep.splits[0].target_volume;
    let ceiling: Vec<String> = (1..=5)
        .map(|k| {
            format!(
                "r={k}: {:.3} (target {:.3})",
                (sp.s[k] - p * phi_p * phi_p) / (phi_p * (1.0 - p * phi_p)),
                rep.splits[0].target_s[k]
            )
        })
        .collect();
    println!(
        "cement (parent) normalised S(1) {:.3}; silicate ceiling for an independent field: {}",
        sp.normalised()[1],
        ceiling.join(", ")
    );
    if let Ok(dir) = std::env::var("CLINKER_BENCH_OUT") {
        let dir = std::path::PathBuf::from(dir);
        std::fs::create_dir_all(&dir).unwrap();
        let files = cempack::render::write_pictures(&img, &dir, "bench", &[], 4).unwrap();
        for s in rep.splits.iter().filter(|s| !s.r_um.is_empty()) {
            let p = dir.join(format!("bench-sr-{}.svg", s.name));
            let svg = cempack::render::svg::correlation_plot(
                &s.name,
                &s.r_um,
                &s.target_s,
                &s.measured_s,
            );
            cempack::render::write_svg(&p, &svg).unwrap();
        }
        let p = dir.join("bench.img");
        cempack::io::atomic::write_file(&p, |w| {
            cempack::io::vcctl::write_img(w, &img, Default::default())
        })
        .unwrap();
        println!("pictures: {files:?}");
    }
    for s in &rep.splits {
        println!(
            "\n{}: r_um, target and measured normalised S(r), target and measured raw S(r):",
            s.name
        );
        for k in 0..s.r_um.len().min(16) {
            println!(
                "  {:>4} {:.4} {:.4} {:.4} {:.4}",
                s.r_um[k], s.target_s[k], s.measured_s[k], s.target_raw_s[k], s.measured_raw_s[k]
            );
        }
    }
}
