//! Benchmark of the RSA job (`generate --method rsa`; the default job before `--method
//! auto`): cement140, w/c 0.40, 100^3 at 1 um, files written.
//!
//! `cargo bench --bench generate` (release profile). Prints the median, min and max wall
//! time of the library call plus the writes, over several runs. Peak memory is measured
//! on the binary: `/usr/bin/time -v target/release/cempack generate --method rsa --force --out DIR`.

use cempack::generate::{self, Job, OutputSpec};
use std::time::Instant;

fn main() {
    let runs: usize = std::env::var("CEMPACK_BENCH_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(11);
    let dir = std::env::temp_dir().join(format!("cempack-bench-{}", std::process::id()));
    let mut job: Job = generate::example_job([100, 100, 100], 0.40);
    job.max_diameter_um = None; // the whole cement140 PSD, as generate does
    let out = OutputSpec {
        dir: dir.clone(),
        name: "microstructure".into(),
        write: Default::default(),
        force: true,
    };
    out.check().unwrap();
    let mut times = Vec::new();
    for seed in 0..runs as u64 {
        job.seed = seed + 1;
        let t = Instant::now();
        let g = generate::run(&job, &cempack::progress::Silent).unwrap();
        let paths = generate::write_images(&g, &out, 1).unwrap();
        let s = generate::summarize(&g, serde_json::json!({}), vec![], t.elapsed().as_secs_f64());
        generate::write_summary(&out.paths()[3], &s).unwrap();
        times.push(t.elapsed().as_secs_f64());
        assert_eq!(paths.len(), 3);
    }
    times.sort_by(|a, b| a.total_cmp(b));
    println!(
        "RSA job (cement140, w/c 0.40, 100^3, files written): median {:.3} s, min {:.3} s, max {:.3} s over {runs} runs",
        times[runs / 2],
        times[0],
        times[runs - 1]
    );
    let _ = std::fs::remove_dir_all(&dir);
}
