//! Remake the built-in calibration tables of `src/tables/` (the ones `generate --method
//! pack|auto` uses without calibrating): the default 100^3 box at 1 um/voxel, the
//! default pack-method settings, the cofs of `cempack::pack_method::CALIBRATION_COFS`, two
//! seeds each.
//!
//! `cargo run --release --example builtin_tables -- [--cell [--size N]] [NAME ...]` (default: all four)
//! writes `src/tables/NAME.json`; then rebuild. With `--cell` the tables of the periodic
//! cell (`src/tables/cell-NAME.json`: the job's own 100^3 grains, mono-r9 in a 200^3
//! cell (L = 11 d), compressed until they jam, at `cell::CALIBRATION_COFS`, two seeds). Takes ~1 CPU-minute per run for the
//! cements (14 runs each, on all cores), a few seconds per run for mono-r9.

use cempack::generate::{example_job, Job};
use cempack::grain::Digitisation;
use cempack::pack_method::{calibrate_for, CofSource, PackMethod};

fn job(name: &str) -> (Job, String) {
    let mut job = example_job([100, 100, 100], 0.4);
    job.max_diameter_um = None;
    match name {
        "mono-r9" => {
            job.digitisation = Digitisation::Paper;
            job.phases[0].psd = cempack::psd::PsdModel::Mono { diameter_um: 18.0 }
                .to_psd(1.0, 400.0)
                .expect("mono PSD");
            job.phases[0].psd_label = "mono".into();
            (
                job,
                "mono-sized r = 9 (paper rule, d = 18 voxels), 100x100 bed".into(),
            )
        }
        cement => {
            job.phases[0].psd = cempack::io::psd_table::builtin(cement).expect("built-in PSD");
            job.phases[0].psd_label = cement.into();
            (job, format!("{cement} at 1 um/voxel, 100x100 bed"))
        }
    }
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    // `--rekey`: recompute the grains keys of the existing tables (after a change of the
    // key's spelling), no engine runs.
    let rekey = args.iter().any(|a| a == "--rekey");
    args.retain(|a| a != "--rekey");
    let cell = args.iter().any(|a| a == "--cell");
    args.retain(|a| a != "--cell");
    // `--size N`: a cell table for an N^3 box of the same cement (`cell-NAME-N`; the
    // grains of a larger box reach larger diameters, so its grains key differs).
    let size: Option<usize> = args.iter().position(|a| a == "--size").map(|k| {
        let v = args[k + 1].parse().expect("--size N");
        args.drain(k..k + 2);
        v
    });
    let names: Vec<String> = if args.is_empty() {
        cempack::calibrate::builtin_names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    } else {
        args
    };
    let names: Vec<String> = names
        .into_iter()
        .filter(|n| !n.starts_with("cell-"))
        .collect();
    let mut m = PackMethod::new(CofSource::Fixed(0.0));
    if !cell {
        m.protocol = cempack::pack_method::Protocol::Bed;
    }
    for name in names {
        let (mut job, label) = job(&name);
        let file = if let Some(n) = size {
            assert!(cell, "--size is for --cell tables");
            job.lattice.dims = [n, n, n];
            format!("cell-{name}-{n}")
        } else if cell {
            format!("cell-{name}")
        } else {
            name.clone()
        };
        if cell && name == "mono-r9" {
            job.lattice.dims = [200, 200, 200];
        }
        let label = if cell {
            label.replace(
                "100x100 bed",
                &format!("{}^3 periodic cell", job.lattice.dims[0]),
            )
        } else {
            label
        };
        let path = format!("{}/src/tables/{file}.json", env!("CARGO_MANIFEST_DIR"));
        if rekey {
            let mut t =
                cempack::pack_method::read_table(std::path::Path::new(&path)).expect("table");
            let plan = cempack::generate::plan(&job, &cempack::GrainLibrary::new()).expect("plan");
            t.grains_key = Some(
                cempack::pack_method::grains_key_for(&job, &plan, m.min_diameter).expect("key"),
            );
            let mut text = serde_json::to_string_pretty(&t).expect("json");
            text.push('\n');
            std::fs::write(&path, text).expect("write table");
            eprintln!("{name}: rekeyed");
            continue;
        }
        let t0 = std::time::Instant::now();
        let plan = cempack::generate::plan(&job, &cempack::GrainLibrary::new()).expect("plan");
        let t = calibrate_for(&job, &plan, &m, &label, &[1, 2]).expect("calibration");
        let mut text = serde_json::to_string_pretty(&t).expect("json");
        text.push('\n');
        std::fs::write(&path, text).expect("write table");
        eprintln!("{name}: {:.0} s", t0.elapsed().as_secs_f64());
        for p in &t.points {
            eprintln!(
                "  cof {:>4}: phi {:.4} +- {:.4} {:?} {:?}",
                p.cof,
                p.packing_fraction_mean,
                p.packing_fraction_std,
                p.iterations,
                p.stop_reasons
            );
        }
    }
}
