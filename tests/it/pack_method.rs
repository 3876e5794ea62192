//! `generate --method pack|auto`: a target reached through the calibrated cof, the box
//! cut from the bulk of a packed bed, the fines added by RSA, every fall-back and error.

use crate::common::{cempack, fixture, kill_past_checkpoint, scratch, stderr};
use serde_json::Value;
use std::path::Path;

/// The mono-sized r = 9 grains of the built-in table (paper rule, d = 18 voxels).
const MONO_R9: [&str; 6] = [
    "--psd-model",
    "mono",
    "--diameter-um",
    "18",
    "--digitisation",
    "paper",
];

fn generate(out: &Path, extra: &[&str]) -> std::process::Output {
    // These cases are the bed protocol's (the box cut from a walled bed).
    let mut args = vec![
        "generate",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--protocol",
        "bed",
    ];
    args.extend_from_slice(extra);
    cempack(&args)
}

fn summary(out: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(out.join("microstructure.json")).unwrap()).unwrap()
}

/// Solid voxels of the written image and the particle ids it holds, read back from the files.
fn solid_of_files(out: &Path) -> (f64, usize) {
    let (_, img) =
        cempack::io::vcctl::read_img_file(&out.join("microstructure.img"), None).unwrap();
    let (_, pimg) =
        cempack::io::vcctl::read_pimg_file(&out.join("microstructure.pimg"), None).unwrap();
    let solid = img.voxels.iter().filter(|&&v| v != 0).count();
    for (v, id) in img.voxels.iter().zip(&pimg.ids) {
        assert_eq!(*v != 0, *id != 0, "phase and particle images disagree");
    }
    (
        solid as f64 / img.voxels.len() as f64,
        pimg.max_id() as usize,
    )
}

#[test]
fn builtin_mono_table_reaches_three_targets() {
    let cache = scratch("pm-cache-unused");
    for (k, target) in [0.45, 0.52, 0.58].into_iter().enumerate() {
        let out = scratch(&format!("pm-mono-{k}"));
        let t = target.to_string();
        // 40^3, the bed above and below the cut two diameters deep as at any size.
        let mut args = vec![
            "--method",
            "pack",
            "--size",
            "40",
            "--solid-fraction",
            &t,
            "--calibration-cache",
            cache.to_str().unwrap(),
        ];
        args.extend_from_slice(&MONO_R9);
        let o = generate(&out, &args);
        assert!(o.status.success(), "{}", stderr(&o));
        let s = summary(&out);
        assert_eq!(s["method"], "pack");
        let p = &s["packing"];
        assert_eq!(p["table"], "built-in mono-r9", "{p}");
        assert_eq!(p["z_periodic"], false);
        let achieved = s["solid_fraction"].as_f64().unwrap();
        // Small box: a looser bound than the 0.005 of the full-size benchmark.
        assert!(
            (achieved - target).abs() <= 0.01,
            "target {target}, achieved {achieved}: {p}"
        );
        let (from_files, _) = solid_of_files(&out);
        assert!((from_files - achieved).abs() < 1e-12);
        // The cut lies inside the bed, the margin kept from the floor and the top.
        let margin = p["margin_voxels"].as_u64().unwrap();
        let cut = p["cut_z"].as_array().unwrap();
        let (z0, z1) = (cut[0].as_u64().unwrap(), cut[1].as_u64().unwrap());
        assert_eq!(z1 - z0, 40);
        assert!(z0 >= margin && z1 + margin <= p["bed_top"].as_u64().unwrap());
        assert!(margin >= 36, "two diameters at least: {margin}");
        // Every round is recorded and the delivered one is the nearest.
        let rounds = p["rounds"].as_array().unwrap();
        let best = rounds
            .iter()
            .map(|r| (r["solid_fraction"].as_f64().unwrap() - target).abs())
            .fold(f64::INFINITY, f64::min);
        assert!((achieved - target).abs() <= best + 1e-12);
        assert!(s["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains("z is not periodic")));
    }
    assert!(
        std::fs::read_dir(&cache).unwrap().next().is_none(),
        "a built-in table needs no cache"
    );
}

#[test]
fn auto_uses_rsa_below_the_range_and_refuses_above_it() {
    let cache = scratch("pm-auto-cache");
    let out = scratch("pm-auto-rsa");
    let mut args = vec![
        "--method",
        "auto",
        "--size",
        "80",
        "--solid-fraction",
        "0.2",
        "--calibration-cache",
        cache.to_str().unwrap(),
    ];
    args.extend_from_slice(&MONO_R9);
    let o = generate(&out, &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["method"], "rsa");
    let why = s["method_reason"].as_str().unwrap();
    assert!(why.contains("RSA") && why.contains("loosest"), "{why}");
    assert!(s.get("packing").is_none());
    assert!((s["solid_fraction"].as_f64().unwrap() - 0.2).abs() < 1e-3);

    let out = scratch("pm-auto-dense");
    let mut args = vec![
        "--method",
        "auto",
        "--size",
        "80",
        "--porosity",
        "0.25",
        "--calibration-cache",
        cache.to_str().unwrap(),
    ];
    args.extend_from_slice(&MONO_R9);
    let o = generate(&out, &args);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("denser than the densest calibrated packing") && e.contains("reachable"),
        "{e}"
    );
    assert!(!out.join("microstructure.img").exists());

    // --method pack refuses a target beyond the table the same way.
    let mut args = vec![
        "--method",
        "pack",
        "--size",
        "80",
        "--porosity",
        "0.25",
        "--calibration-cache",
        cache.to_str().unwrap(),
    ];
    args.extend_from_slice(&MONO_R9);
    let o = generate(&out, &args);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("denser than the densest"),
        "{}",
        stderr(&o)
    );
}

#[test]
#[ignore = "slow: calibrates a table on the fly (every cof of the calibration) before packing, run by .ci/run with --ignored"]
fn a_psd_without_a_table_is_calibrated_once_and_cached() {
    let cache = scratch("pm-fly-cache");
    let grains = [
        "--psd-model",
        "mono",
        "--diameter-um",
        "8",
        "--digitisation",
        "paper",
        "--size",
        "40",
    ];
    let run = |name: &str, target: &str| {
        let out = scratch(name);
        let mut args = vec![
            "--method",
            "pack",
            "--solid-fraction",
            target,
            "--calibration-cache",
            cache.to_str().unwrap(),
        ];
        args.extend_from_slice(&grains);
        let o = generate(&out, &args);
        assert!(o.status.success(), "{}", stderr(&o));
        summary(&out)
    };
    let first = run("pm-fly-1", "0.5");
    let table = first["packing"]["table"].as_str().unwrap().to_string();
    assert!(table.starts_with("calibrated now, cached at "), "{table}");
    let files: Vec<_> = std::fs::read_dir(&cache).unwrap().collect();
    assert_eq!(files.len(), 1);
    let t = cempack::pack_method::read_table(&files[0].as_ref().unwrap().path()).unwrap();
    t.check_current("paper").unwrap();
    assert_eq!(t.points.len(), cempack::pack_method::CALIBRATION_COFS.len());
    let second = run("pm-fly-2", "0.45");
    assert!(
        second["packing"]["table"]
            .as_str()
            .unwrap()
            .starts_with("cached "),
        "{}",
        second["packing"]
    );
    for (s, target) in [(&first, 0.5), (&second, 0.45)] {
        let a = s["solid_fraction"].as_f64().unwrap();
        assert!(
            (a - target).abs() <= 0.015,
            "{target} {a}: {}",
            s["packing"]
        );
    }
}

/// `generate` options packing mono-sized r = 9 grains to solid fraction 0.5 in 40^3
/// with the calibration table `file` (`file` is element 7).
fn pack_with_table(file: &str) -> Vec<&str> {
    let mut args = vec![
        "--method",
        "pack",
        "--size",
        "40",
        "--solid-fraction",
        "0.5",
        "--calibration",
        file,
    ];
    args.extend_from_slice(&MONO_R9);
    args
}

#[test]
fn calibration_file_is_used_and_a_stale_or_broken_one_is_refused() {
    let dir = scratch("pm-file");
    let mut t = cempack::calibrate::builtin("mono-r9").unwrap();
    let good = dir.join("good.json");
    std::fs::write(&good, serde_json::to_vec_pretty(&t).unwrap()).unwrap();
    let out = dir.join("out");
    let mut args = pack_with_table(good.to_str().unwrap());
    let o = generate(&out, &args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        summary(&out)["packing"]["table"],
        format!("file {}", good.display())
    );

    t.engine = "cempack-engine r0".into();
    let stale = dir.join("stale.json");
    std::fs::write(&stale, serde_json::to_vec_pretty(&t).unwrap()).unwrap();
    args[7] = stale.to_str().unwrap();
    let o = generate(&dir.join("out2"), &args);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("stale") && e.contains("stale.json"), "{e}");

    let broken = dir.join("broken.json");
    std::fs::write(
        &broken,
        "{\n  \"schema_version\": 1,\n  \"points\": [oops]\n}\n",
    )
    .unwrap();
    args[7] = broken.to_str().unwrap();
    let o = generate(&dir.join("out3"), &args);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("broken.json") && e.contains("line 3"), "{e}");
}

#[test]
fn a_calibration_file_made_with_other_engine_settings_is_refused() {
    let dir = scratch("pm-settings");
    let base = cempack::calibrate::builtin("mono-r9").unwrap();
    // A table whose stop rule watched the deep window, and one made with s_v = 2.
    for (change, option) in [
        (
            (|t: &mut cempack::calibrate::CalibrationTable| {
                t.engine_settings.stop_on = cempack::engine::StopMeasure::Deep
            }) as fn(&mut cempack::calibrate::CalibrationTable),
            "--stop-on=deep",
        ),
        (|t| t.engine_settings.sv = 2.0, "--sv=2"),
    ] {
        let mut t = base.clone();
        change(&mut t);
        let file = dir.join(format!("{}.json", &option[2..4]));
        std::fs::write(&file, serde_json::to_vec_pretty(&t).unwrap()).unwrap();
        let args = pack_with_table(file.to_str().unwrap());
        let o = generate(&dir.join(&option[2..4]), &args);
        assert!(!o.status.success(), "{option}");
        let e = stderr(&o);
        assert!(
            e.contains(option) && e.contains(file.file_name().unwrap().to_str().unwrap()),
            "{e}"
        );
    }
}

#[test]
fn pack_method_is_the_same_for_any_thread_count() {
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let out = scratch(&format!("pm-threads-{threads}"));
        let mut args = vec![
            "--method",
            "pack",
            "--cof",
            "0.7",
            "--size",
            "60",
            "--solid-fraction",
            "0.5",
            "--threads",
            threads,
        ];
        args.extend_from_slice(&MONO_R9);
        let o = generate(&out, &args);
        assert!(o.status.success(), "{}", stderr(&o));
        outs.push(out);
    }
    for f in [
        "microstructure.img",
        "microstructure.pimg",
        "microstructure.particles.csv",
    ] {
        assert_eq!(
            std::fs::read(outs[0].join(f)).unwrap(),
            std::fs::read(outs[1].join(f)).unwrap(),
            "{f}"
        );
    }
    let s = summary(&outs[0]);
    assert_eq!(s["packing"]["rounds"].as_array().unwrap().len(), 1);
    assert_eq!(s["packing"]["cof_used"], 0.7);
    // The fines are counted in the target: packed voxels in the box plus fines = solid.
    let n = 60.0f64.powi(3);
    let packed = s["packing"]["rounds"][0]["packed_fraction"]
        .as_f64()
        .unwrap()
        * n;
    let fines = s["packing"]["fines_voxels"].as_f64().unwrap();
    let solid = s["solid_fraction"].as_f64().unwrap() * n;
    assert!(
        (packed + fines - solid).abs() < 0.5,
        "{packed} + {fines} != {solid}"
    );
}

#[test]
#[ignore = "slow: reproduce-paper --scale tiny, every study, run by .ci/run with --ignored"]
fn reproduce_paper_tiny_runs_every_study() {
    let out = scratch("reproduce-tiny");
    let o = cempack(&[
        "reproduce-paper",
        "--scale",
        "tiny",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(out.join("reproduce-paper.md")).unwrap();
    assert_eq!(String::from_utf8_lossy(&o.stdout), md);
    for study in [
        "Fig. 7",
        "Fig. 8",
        "Fig. 5",
        "Fig. 6",
        "Fig. 9",
        "Wall effect",
    ] {
        assert!(
            md.contains(&format!("| {study} |")),
            "{study} missing:\n{md}"
        );
    }
    let rows: Vec<Value> =
        serde_json::from_slice(&std::fs::read(out.join("reproduce-paper.json")).unwrap()).unwrap();
    let phi = |case: &str| {
        rows.iter()
            .find(|r| r["case"].as_str().unwrap().starts_with(case))
            .and_then(|r| r["phi_bulk"].as_f64())
            .unwrap_or_else(|| panic!("{case}"))
    };
    // The paper's ordering holds even at this size: phi falls with cof, RSA is loosest
    // of the dense runs and below 0.45.
    assert!(phi("cof 0,") > phi("cof 0.7,") && phi("cof 0.7,") > phi("cof 2,"));
    assert!(phi("RSA only") < 0.45 && phi("RSA only") < phi("cof 0,"));
    assert_eq!(
        rows.iter().filter(|r| r["study"] == "Fig. 7").count(),
        5,
        "one row per cof"
    );
}

/// A table in the cache is found under the name the library gives the job
/// (`pack_method::cache_name`), whatever the thread count; a schema-1 table
/// (fixtures/calibration-cache/, written before the tables held typed settings) is read
/// from there.
#[test]
fn a_cached_table_is_found_under_its_name_and_a_schema_1_one_is_read() {
    let cache = scratch("old-cache");
    let toml = r#"
psd-model = "lognormal"
median-um = 6
sigma = 0.3
max-diameter-um = 24
size = 40
wc = 0.35
method = "auto"
protocol = "bed"
threads = 2
"#;
    let o: cempack::pipeline::GenerateOptions =
        cempack::pipeline::config::from_toml(toml, Path::new("job.toml")).unwrap();
    let job = cempack::pipeline::job_of(&o, None).unwrap();
    let plan = cempack::generate::plan(&job, &cempack::GrainLibrary::new()).unwrap();
    let name =
        cempack::pack_method::cache_name(&job, &plan, &cempack::pipeline::pack_method(&o)).unwrap();
    let old = std::fs::read_dir(fixture("calibration-cache"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    std::fs::copy(old, cache.join(&name)).unwrap();
    for threads in ["1", "2"] {
        let o = cempack(&[
            "generate",
            "--protocol",
            "bed",
            "--psd-model",
            "lognormal",
            "--median-um",
            "6",
            "--sigma",
            "0.3",
            "--max-diameter-um",
            "24",
            "--size",
            "40",
            "--wc",
            "0.35",
            "--method",
            "auto",
            "--threads",
            threads,
            "--calibration-cache",
            cache.to_str().unwrap(),
            "--out",
            cache.to_str().unwrap(),
            "--dry-run",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            text.contains(&format!(
                "calibration table cached {}",
                cache.join(&name).display()
            )),
            "{threads} threads: {text}"
        );
    }
}

/// A reproduction killed with a run in progress goes on, with `--resume`, from that
/// run's checkpoint (`runs/<key>.ckpt.json`) and gives the rows of an uninterrupted one.
#[test]
#[ignore = "slow: reproduce-paper --scale tiny fig8 three times (whole, killed, resumed) on one thread, run by .ci/run with --ignored"]
fn reproduce_paper_resume_goes_on_from_the_checkpoint_of_a_run_in_progress() {
    let (whole, pieces) = (
        scratch("reproduce-ck-whole"),
        scratch("reproduce-ck-pieces"),
    );
    let args = |out: &Path| -> Vec<String> {
        [
            "reproduce-paper",
            "--scale",
            "tiny",
            "--studies",
            "fig8",
            "--threads",
            "1",
            "--max-iterations",
            "3000",
            "--window",
            "3000",
            "--checkpoint-every",
            "0",
            "--resume",
            "--out",
            out.to_str().unwrap(),
        ]
        .map(String::from)
        .to_vec()
    };
    fn strs(v: &[String]) -> Vec<&str> {
        v.iter().map(String::as_str).collect()
    }
    let o = cempack(&strs(&args(&whole)));
    assert!(o.status.success(), "{}", stderr(&o));
    let checkpoints = || -> Vec<std::path::PathBuf> {
        std::fs::read_dir(pieces.join("runs"))
            .map(|d| {
                d.map(|e| e.unwrap().path())
                    .filter(|p| p.to_string_lossy().ends_with(".ckpt.json"))
                    .collect()
            })
            .unwrap_or_default()
    };
    kill_past_checkpoint(&args(&pieces), checkpoints, 20);
    let o = cempack(&strs(&args(&pieces)));
    assert!(o.status.success(), "{}", stderr(&o));
    // The run went on from a checkpoint past iteration 20 (said after the run, from
    // what the engine restored).
    let e = stderr(&o);
    let from: u64 = e
        .split("resumed from its checkpoint at iteration ")
        .nth(1)
        .and_then(|t| t.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no resumed run: {e}"));
    assert!(from > 20, "{e}");
    assert!(
        checkpoints().is_empty(),
        "checkpoints are removed: {:?}",
        checkpoints()
    );
    let rows = |out: &Path| -> Vec<Value> {
        let v: Vec<Value> =
            serde_json::from_slice(&std::fs::read(out.join("reproduce-paper.json")).unwrap())
                .unwrap();
        v.into_iter()
            .map(|mut r| {
                r["seconds"] = Value::Null;
                r
            })
            .collect()
    };
    assert_eq!(rows(&pieces), rows(&whole));
}

#[test]
fn reproduce_paper_resume_reuses_finished_runs_and_redoes_missing_ones() {
    let out = scratch("reproduce-resume");
    let args = |resume: bool| {
        let mut v = vec![
            "reproduce-paper",
            "--scale",
            "tiny",
            "--studies",
            "fig8",
            "--max-iterations",
            "300",
            "--window",
            "50",
            "--out",
            out.to_str().unwrap(),
        ];
        if resume {
            v.push("--resume");
        }
        v
    };
    let rows = || -> Vec<Value> {
        serde_json::from_slice(&std::fs::read(out.join("reproduce-paper.json")).unwrap()).unwrap()
    };
    let o = cempack(&args(false));
    assert!(o.status.success(), "{}", stderr(&o));
    let first = rows();
    let files: Vec<_> = std::fs::read_dir(out.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 2, "one file per run: {files:?}");

    let first_bytes = std::fs::read(out.join("reproduce-paper.json")).unwrap();
    let o = cempack(&args(true));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        stderr(&o).matches(" loaded (Fig. 8").count(),
        2,
        "{}",
        stderr(&o)
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("2 of 2 runs loaded"));
    assert_eq!(rows(), first);
    assert_eq!(
        std::fs::read(out.join("reproduce-paper.json")).unwrap(),
        first_bytes,
        "a resumed table is byte-identical"
    );

    std::fs::remove_file(&files[0]).unwrap();
    let o = cempack(&args(true));
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert_eq!(
        (e.matches(" loaded (").count(), e.matches(" done (").count()),
        (1, 1),
        "{e}"
    );
    let again = rows();
    let strip = |v: &[Value]| -> Vec<Value> {
        v.iter()
            .map(|r| {
                let mut r = r.clone();
                r["seconds"] = Value::Null;
                r
            })
            .collect()
    };
    assert_eq!(strip(&again), strip(&first), "the redone run is the same");

    // A damaged run file stops the resume before any run, naming the file.
    let kept = std::fs::read(&files[1]).unwrap();
    std::fs::write(&files[1], "{\"rows\": [").unwrap();
    let o = cempack(&args(true));
    assert!(!o.status.success());
    let e = stderr(&o);
    let name = files[1].file_name().unwrap().to_str().unwrap();
    assert!(e.contains(name) && e.contains("without --resume"), "{e}");
    assert!(!e.contains(" done ("), "no run started: {e}");
    std::fs::write(&files[1], kept).unwrap();

    // Another cap is another run: nothing is reused.
    let mut other = args(true);
    other[6] = "250";
    let o = cempack(&other);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stderr(&o).matches(" loaded (").count(), 0, "{}", stderr(&o));
}

#[test]
fn reproduce_paper_runs_only_the_studies_asked_for() {
    let out = scratch("reproduce-fig8");
    let o = cempack(&[
        "reproduce-paper",
        "--scale",
        "tiny",
        "--studies",
        "fig8",
        "--max-iterations",
        "400",
        "--window",
        "50",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows: Vec<Value> =
        serde_json::from_slice(&std::fs::read(out.join("reproduce-paper.json")).unwrap()).unwrap();
    let studies: Vec<&str> = rows.iter().map(|r| r["study"].as_str().unwrap()).collect();
    assert_eq!(studies, ["Fig. 8", "Fig. 8"], "gravity mode and RSA only");
    let md = String::from_utf8_lossy(&o.stdout);
    assert!(
        md.contains(
            "studies fig8, seed 1, stop on the deep window, windows of 50 iterations, cap 400,"
        ),
        "{md}"
    );
    assert!(rows
        .iter()
        .all(|r| r["iterations"].as_u64().unwrap() <= 400));
    let bad = cempack(&[
        "reproduce-paper",
        "--studies",
        "fig3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("fig3"), "{}", stderr(&bad));
}

#[test]
fn reproduce_paper_runs_only_the_cases_asked_for() {
    let out = scratch("reproduce-cases");
    let args = |cases: &[&str]| {
        let mut a = vec![
            "reproduce-paper",
            "--scale",
            "tiny",
            "--studies",
            "fig8,fig9",
            "--max-iterations",
            "200",
            "--window",
            "50",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ];
        for c in cases {
            a.extend(["--case", c]);
        }
        cempack(&a)
    };
    let o = args(&["RSA only", "Weibull, median 5 um, n 4, cof 0"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows: Vec<Value> =
        serde_json::from_slice(&std::fs::read(out.join("reproduce-paper.json")).unwrap()).unwrap();
    let cases: Vec<&str> = rows.iter().map(|r| r["case"].as_str().unwrap()).collect();
    assert_eq!(cases.len(), 2, "{cases:?}");
    assert!(cases[0].starts_with("RSA only"), "{cases:?}");
    assert!(
        cases[1].starts_with("Weibull, median 5 um, n 4, cof 0 ("),
        "{cases:?}"
    );
    let md = String::from_utf8_lossy(&o.stdout);
    assert!(
        md.contains("Only the runs whose case contains: \"RSA only\", "),
        "{md}"
    );
    // A text that no case contains is an error that lists the cases.
    let bad = args(&["RSA only", "n 7"]);
    assert!(!bad.status.success());
    let e = stderr(&bad);
    assert!(
        e.contains("\"n 7\"") && e.contains("Fig. 9: Weibull"),
        "{e}"
    );
}

#[test]
fn the_default_is_auto_and_finds_each_builtin_cement_table() {
    for cement in ["cement140", "cement141", "cement152"] {
        let o = cempack(&["generate", "--psd", cement, "--dry-run"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            text.contains(&format!(
                "method auto: calibration table built-in cell-{cement}"
            )),
            "{text}"
        );
        // w/c 0.40 lies inside every cement table: the default job packs.
        assert!(text.contains("packs: auto: pack"), "{text}");
    }
    // A PSD without a table says the run will calibrate first.
    let o = cempack(&[
        "generate",
        "--psd-model",
        "lognormal",
        "--median-um",
        "12",
        "--sigma",
        "0.3",
        "--dry-run",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("no calibration table"));
}

#[test]
#[ignore = "slow: packs cement140/141/152 in 80^3 and 90^3 boxes, already the smallest that hold their coarsest grains, run by .ci/run with --ignored"]
fn builtin_cement_tables_land_near_their_targets_in_a_smaller_box() {
    // One target per cement (three targets in all; three per table at 100^3 in
    // benches/pack_targets.sh and reports/pack-method.md).
    // The smallest boxes that hold each cement's coarsest class (74, 74 and 84 um).
    for (cement, wc, size) in [
        ("cement140", "0.35", "80"),
        ("cement141", "0.30", "80"),
        ("cement152", "0.40", "90"),
    ] {
        let cache = scratch(&format!("pm-{cement}-cache"));
        let out = scratch(&format!("pm-{cement}"));
        let o = generate(
            &out,
            &[
                "--method",
                "pack",
                "--psd",
                cement,
                "--wc",
                wc,
                "--size",
                size,
                "--calibration-cache",
                cache.to_str().unwrap(),
            ],
        );
        assert!(o.status.success(), "{cement}: {}", stderr(&o));
        let s = summary(&out);
        assert_eq!(s["packing"]["table"], format!("built-in {cement}"));
        assert_eq!(s["packing"]["protocol"], "bed");
        let target = s["solid_fraction_target"].as_f64().unwrap();
        let achieved = s["solid_fraction"].as_f64().unwrap();
        // An 80^3 or 90^3 box holds few coarse grains: a looser bound than at 100^3.
        assert!(
            (achieved - target).abs() <= 0.02,
            "{cement}: {target} {achieved}: {}",
            s["packing"]
        );
        // Every phase voxel belongs to a particle; ids are consecutive from 2.
        let (_, max_id) = solid_of_files(&out);
        assert_eq!(max_id, s["particles"].as_u64().unwrap() as usize + 1);
        assert!(std::fs::read_dir(&cache).unwrap().next().is_none());
    }
}
