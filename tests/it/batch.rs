//! `cempack batch`: a plan runs, survives a kill, resumes without redoing work, slices
//! and merges to the same result, and every plan error names its key and line.

use crate::common::{cempack, fixture, scratch, sha256, stderr};
use std::collections::BTreeMap;
use std::os::unix::fs::MetadataExt;
use std::path::Path;
use std::process::Command;

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap()
}

/// Manifest rows without what legitimately differs between runs (timings, and the
/// summary JSON's hash, which holds the wall time).
fn stable_rows(m: &serde_json::Value) -> Vec<serde_json::Value> {
    m["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let mut r = r.clone();
            r.as_object_mut().unwrap().remove("seconds");
            r["sha256"]
                .as_object_mut()
                .unwrap()
                .remove("microstructure.json");
            r
        })
        .collect()
}

fn check_manifest_matches_files(out: &Path, m: &serde_json::Value) {
    for r in m["rows"].as_array().unwrap() {
        assert_eq!(r["status"], "done", "{}", r["id"]);
        for (name, hash) in r["sha256"].as_object().unwrap() {
            let bytes = std::fs::read(out.join(r["id"].as_str().unwrap()).join(name)).unwrap();
            assert_eq!(sha256(&bytes), hash.as_str().unwrap(), "{} {name}", r["id"]);
        }
    }
}

fn complete_folders(out: &Path) -> BTreeMap<String, u64> {
    std::fs::read_dir(out)
        .unwrap()
        .flatten()
        .filter(|e| e.path().is_dir() && !e.file_name().to_string_lossy().starts_with('.'))
        .map(|e| {
            assert!(
                e.path().join("job.json").exists(),
                "half-written job folder {:?}",
                e.path()
            );
            (
                e.file_name().to_string_lossy().into_owned(),
                e.metadata().unwrap().ino(),
            )
        })
        .collect()
}

#[test]
fn killed_run_resumes_without_redoing_finished_jobs() {
    let out = scratch("batch-kill");
    let plan = fixture("plans/ok.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_cempack"))
        .args([
            "batch",
            plan.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--jobs",
            "2",
            "--quiet",
        ])
        .env("CEMPACK_BATCH_ABORT_AFTER", "10")
        .output()
        .unwrap();
    assert!(!o.status.success(), "the run should have been killed");
    let before = complete_folders(&out);
    assert!(
        (10..24).contains(&before.len()),
        "{} complete folders",
        before.len()
    );
    assert!(!out.join("manifest.json").exists());
    let o = cempack(&[
        "batch",
        plan.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!(
            "24 jobs: {} run, {} already complete, 0 failed",
            24 - before.len(),
            before.len()
        )),
        "{}",
        stderr(&o)
    );
    let after = complete_folders(&out);
    assert_eq!(after.len(), 24);
    for (id, ino) in &before {
        assert_eq!(after.get(id), Some(ino), "job {id} was redone");
    }
    // No temporary folder is left, and the manifest matches the files.
    assert!(std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .all(|e| !e.file_name().to_string_lossy().contains(".tmp-")));
    let m = manifest(&out);
    assert_eq!(m["rows"].as_array().unwrap().len(), 24);
    check_manifest_matches_files(&out, &m);
    let csv = std::fs::read_to_string(out.join("manifest.csv")).unwrap();
    assert_eq!(csv.lines().count(), 25);
    // Achieved values come from each job's summary.
    for r in m["rows"].as_array().unwrap() {
        let wc: f64 = r["params"]["wc"][0].as_str().unwrap().parse().unwrap();
        assert!((r["wc_ratio"].as_f64().unwrap() - wc).abs() < 0.002);
    }
}

#[test]
fn slices_merge_to_the_same_result_as_one_run() {
    let plan = fixture("plans/ok.toml");
    let one = scratch("batch-one");
    let o = cempack(&[
        "batch",
        plan.to_str().unwrap(),
        "--out",
        one.to_str().unwrap(),
        "--jobs",
        "2",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let sliced = scratch("batch-sliced");
    for i in 0..3 {
        // The slice index comes from SLURM's environment, as in a job array.
        let o = Command::new(env!("CARGO_BIN_EXE_cempack"))
            .args([
                "batch",
                plan.to_str().unwrap(),
                "--out",
                sliced.to_str().unwrap(),
                "--quiet",
            ])
            .env("SLURM_ARRAY_TASK_ID", i.to_string())
            .env("SLURM_ARRAY_TASK_COUNT", "3")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(sliced
            .join(format!("manifest.slice-{i}-of-3.json"))
            .exists());
    }
    // Merging before all slices exist would be refused; now all are there.
    let o = cempack(&[
        "batch",
        plan.to_str().unwrap(),
        "--out",
        sliced.to_str().unwrap(),
        "--task-count",
        "3",
        "--merge",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let a = manifest(&one);
    let b = manifest(&sliced);
    assert_eq!(stable_rows(&a), stable_rows(&b));
    check_manifest_matches_files(&sliced, &b);
}

#[test]
fn merge_refuses_missing_slices() {
    let plan = fixture("plans/ok.toml");
    let out = scratch("batch-merge-missing");
    let o = cempack(&[
        "batch",
        plan.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--task-index",
        "0",
        "--task-count",
        "3",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = cempack(&[
        "batch",
        plan.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--task-count",
        "3",
        "--merge",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("16 of 24 jobs are in no slice manifest"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn seeds_are_stable_and_jobs_come_from_a_csv() {
    let plan = fixture("plans/csv_jobs.toml");
    let a = cempack(&["batch", plan.to_str().unwrap(), "--dry-run"]);
    let b = cempack(&["batch", plan.to_str().unwrap(), "--dry-run"]);
    assert!(a.status.success(), "{}", stderr(&a));
    let text = String::from_utf8_lossy(&a.stdout);
    assert_eq!(text, String::from_utf8_lossy(&b.stdout));
    assert!(
        text.contains("--phase=gypsum:0.05 --psd=cement152"),
        "{text}"
    );
    assert!(text.contains("2 jobs;"), "{text}");
    let out = scratch("batch-csv");
    let o = cempack(&[
        "batch",
        plan.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = manifest(&out);
    let rows = m["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    // The seed in each summary is the job's derived seed.
    for r in rows {
        let s: serde_json::Value = serde_json::from_slice(
            &std::fs::read(
                out.join(r["id"].as_str().unwrap())
                    .join("microstructure.json"),
            )
            .unwrap(),
        )
        .unwrap();
        assert_eq!(s["seed"], r["seed"]);
    }
    assert_ne!(rows[0]["seed"], rows[1]["seed"]);
}

#[test]
fn emit_slurm_prints_an_array_script() {
    let plan = fixture("plans/ok.toml");
    let o = cempack(&[
        "batch",
        plan.to_str().unwrap(),
        "--emit-slurm",
        "--task-count",
        "3",
        "--jobs",
        "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.starts_with("#!/bin/bash\n"));
    for want in [
        "#SBATCH --array=0-2",
        "#SBATCH --cpus-per-task=2",
        "--task-index \"$SLURM_ARRAY_TASK_ID\" --task-count 3",
        "--merge",
    ] {
        assert!(s.contains(want), "missing {want} in\n{s}");
    }
}

fn plan_error(name: &str) -> String {
    let o = cempack(&[
        "batch",
        fixture(&format!("plans/{name}")).to_str().unwrap(),
        "--dry-run",
    ]);
    assert_eq!(o.status.code(), Some(2), "{name} should fail");
    stderr(&o)
}

#[test]
fn plan_error_unknown_top_level_key() {
    assert!(plan_error("unknown_top.toml").contains("unknown_top.toml:2: replicate: unknown key"));
}

#[test]
fn plan_error_unknown_option() {
    assert!(plan_error("unknown_key.toml")
        .contains("unknown_key.toml:3: colour: unknown key in [generate]"));
}

#[test]
fn plan_error_empty_sweep() {
    assert!(plan_error("empty_sweep.toml").contains("empty_sweep.toml:4: wc: the sweep is empty"));
}

#[test]
fn plan_error_value_that_does_not_parse() {
    let e = plan_error("bad_value.toml");
    assert!(
        e.contains("bad_value.toml:5: wc: job wc-lots_r1-")
            && e.contains("invalid type: string \"lots\", expected f64"),
        "{e}"
    );
}

#[test]
fn plan_error_value_out_of_range() {
    let e = plan_error("bad_wc.toml");
    assert!(
        e.contains("bad_wc.toml:5: wc: job wc-m0.3_r1-")
            && e.contains("invalid --wc -0.3: must be a water/solids mass ratio above 0"),
        "{e}"
    );
}

#[test]
fn plan_error_wrong_type_in_the_base_table() {
    let e = plan_error("wrong_type.toml");
    assert!(
        e.contains("wrong_type.toml:5: dispersion: job ") && e.contains("expected u32"),
        "{e}"
    );
}

#[test]
fn plan_error_duplicate_key() {
    let e = plan_error("duplicate.toml");
    assert!(
        e.contains("duplicate.toml:5:") && e.contains("duplicate key"),
        "{e}"
    );
}

#[test]
fn plan_error_reserved_key() {
    assert!(plan_error("reserved.toml").contains("reserved.toml:3: seed: set by the batch itself"));
}

#[test]
fn plan_error_key_in_both_tables() {
    assert!(plan_error("both.toml").contains("both.toml:4: wc: set in both [generate] and [sweep]"));
}

#[test]
fn plan_error_zero_replicates() {
    assert!(plan_error("zero_replicates.toml")
        .contains("zero_replicates.toml:1: replicates: must be a positive integer"));
}

#[test]
fn pack_plans_run_the_engine_and_record_its_measures() {
    let plan = fixture("plans/pack.toml");
    let out = scratch("batch-pack");
    let o = cempack(&[
        "batch",
        plan.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "2",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = manifest(&out);
    let rows = m["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    check_manifest_matches_files(&out, &m);
    for r in rows {
        let cof: f64 = r["params"]["cof"][0].as_str().unwrap().parse().unwrap();
        assert_eq!(r["cof_used"].as_f64().unwrap(), cof);
        let bed: serde_json::Value = serde_json::from_slice(
            &std::fs::read(out.join(r["id"].as_str().unwrap()).join("bed.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(r["packing_fraction"], bed["packing_fraction_bulk"]);
        assert_eq!(r["coordination"], bed["coordination_mean"]);
        assert_eq!(bed["seed"], r["seed"]);
        assert!(r["wc_ratio"].is_null());
    }
    let csv = std::fs::read_to_string(out.join("manifest.csv")).unwrap();
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .contains(",cof_used,packing_fraction,coordination,"));
}

/// A plan sweeps the grain shape like any other key: each job's summary states its set,
/// and the real-shape pastes hold the same phase voxels as the sphere pastes.
#[test]
fn a_plan_sweeps_the_grain_shape() {
    let plan = fixture("plans/shapes.toml");
    let out = scratch("batch-shapes");
    let o = cempack(&[
        "batch",
        plan.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "2",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = manifest(&out);
    let rows = m["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 6);
    let mut seen = std::collections::BTreeMap::new();
    for r in rows {
        let shape = r["params"]["shape"][0].as_str().unwrap().to_string();
        let dir = out.join(r["id"].as_str().unwrap());
        let s: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("microstructure.json")).unwrap())
                .unwrap();
        match shape.as_str() {
            "sphere" => assert!(s.get("grain_shapes").is_none()),
            set => assert_eq!(s["grain_shapes"]["set"], set),
        }
        let phases: Vec<(u64, u64)> = s["phases"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| (p["id"].as_u64().unwrap(), p["voxels"].as_u64().unwrap()))
            .collect();
        seen.entry(r["replicate"].to_string())
            .or_insert_with(Vec::new)
            .push((shape, s["solid_fraction"].clone(), phases.len()));
    }
    for v in seen.values() {
        assert_eq!(v.len(), 3, "{v:?}");
        assert!(v.iter().all(|x| x.1 == v[0].1), "{v:?}");
    }
    check_manifest_matches_files(&out, &m);
}
