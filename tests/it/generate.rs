//! `cempack generate` and `cempack analyze` end to end: targets, ownership,
//! determinism, snapshots, and one test per kind of bad input.

use crate::common::{cempack, fixture, scratch, sha256, stderr};
use cempack::io::vcctl;
use std::collections::HashMap;
use std::path::Path;

fn out_files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|r| {
            r.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn run_ok(args: &[&str]) {
    let o = cempack(args);
    assert!(
        o.status.success(),
        "cempack {args:?} failed: {}",
        stderr(&o)
    );
}

/// Runs a failing command and returns its stderr; asserts non-zero exit and no output left.
fn run_err(name: &str, extra: &[&str]) -> String {
    let dir = scratch(name);
    let d = dir.to_str().unwrap();
    let mut args = vec!["generate", "--method", "rsa", "--out", d, "--quiet"];
    args.extend_from_slice(extra);
    let o = cempack(&args);
    assert!(!o.status.success(), "expected failure for {extra:?}");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        out_files(&dir).is_empty(),
        "files left behind: {:?}",
        out_files(&dir)
    );
    stderr(&o)
}

#[test]
fn cements_hit_their_targets_and_every_solid_voxel_is_owned() {
    for cement in ["cement140", "cement141", "cement152"] {
        for wc in ["0.30", "0.40", "0.60"] {
            let dir = scratch(&format!("target-{cement}-{wc}"));
            let d = dir.to_str().unwrap();
            // One cement phase, nothing added: the solid target is pure cement's.
            run_ok(&[
                "generate",
                "--method",
                "rsa",
                "--psd",
                cement,
                "--wc",
                wc,
                "--out",
                d,
                "--quiet",
                "--seed",
                "3",
                "--no-clinker",
                "--no-sulfates",
            ]);
            let (_, img) = vcctl::read_img_file(&dir.join("microstructure.img"), None).unwrap();
            let (_, pimg) = vcctl::read_pimg_file(&dir.join("microstructure.pimg"), None).unwrap();
            let w: f64 = wc.parse().unwrap();
            let target = (1.0 / (1.0 + w * 3.15) * 1e6).round();
            let solid = img.voxels.iter().filter(|&&v| v != 0).count() as f64;
            assert!(
                (solid - target).abs() <= 1.0,
                "{cement} w/c {wc}: {solid} solid voxels vs {target}"
            );
            // Ownership: solid <=> owned by a particle; one phase per particle.
            let mut phase_of: HashMap<u32, u8> = HashMap::new();
            for (v, id) in img.voxels.iter().zip(&pimg.ids) {
                assert_eq!(*v != 0, *id != 0);
                if *id != 0 {
                    assert!(*id >= 2);
                    assert_eq!(*phase_of.entry(*id).or_insert(*v), *v);
                }
            }
            // Ids are unique: the particle list has each id once, and its voxel counts match the image.
            let csv = std::fs::read(dir.join("microstructure.particles.csv")).unwrap();
            let ps = cempack::io::particles::read(csv.as_slice()).unwrap();
            let mut seen = std::collections::HashSet::new();
            let mut voxels_of: HashMap<u32, u32> = HashMap::new();
            for id in &pimg.ids {
                if *id != 0 {
                    *voxels_of.entry(*id).or_default() += 1;
                }
            }
            for p in &ps {
                assert!(seen.insert(p.id), "duplicate id {}", p.id);
                assert_eq!(
                    voxels_of.get(&p.id).copied(),
                    Some(p.voxels),
                    "particle {}",
                    p.id
                );
            }
            assert_eq!(seen.len(), voxels_of.len());
            let json: serde_json::Value =
                serde_json::from_slice(&std::fs::read(dir.join("microstructure.json")).unwrap())
                    .unwrap();
            assert_eq!(json["particles"].as_u64().unwrap() as usize, ps.len());
            assert!((json["wc_ratio"].as_f64().unwrap() - w).abs() < 0.001);
        }
    }
}

#[test]
fn phases_get_their_own_voxel_targets() {
    let dir = scratch("phases");
    let d = dir.to_str().unwrap();
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "60",
        "--max-diameter-um",
        "50",
        "--phase",
        "gypsum:0.05",
        "--phase",
        "caco3:0.1:cement141",
        "--no-clinker",
        "--out",
        d,
        "--quiet",
    ]);
    let (_, img) = vcctl::read_img_file(&dir.join("microstructure.img"), None).unwrap();
    let c = img.counts();
    let rho = 0.85 * 3.15 + 0.05 * 2.32 + 0.1 * 2.71;
    let solid = 1.0 / (1.0 + 0.4 * rho) * 216_000.0;
    for (id, f) in [(1usize, 0.85f64), (7, 0.05), (33, 0.1)] {
        assert!(
            (c[id] as f64 - (f * solid).round()).abs() <= 1.0,
            "phase {id}: {} vs {}",
            c[id],
            f * solid
        );
    }
}

#[test]
fn same_seed_same_bytes_for_any_thread_count() {
    let a = scratch("det-1");
    let b = scratch("det-2");
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "50",
        "--max-diameter-um",
        "40",
        "--seed",
        "11",
        "--threads",
        "1",
        "--out",
        a.to_str().unwrap(),
        "--quiet",
    ]);
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "50",
        "--max-diameter-um",
        "40",
        "--seed",
        "11",
        "--threads",
        "2",
        "--out",
        b.to_str().unwrap(),
        "--quiet",
    ]);
    for f in [
        "microstructure.img",
        "microstructure.pimg",
        "microstructure.particles.csv",
    ] {
        assert_eq!(
            sha256(&std::fs::read(a.join(f)).unwrap()),
            sha256(&std::fs::read(b.join(f)).unwrap()),
            "{f}"
        );
    }
    let c = scratch("det-3");
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "50",
        "--max-diameter-um",
        "40",
        "--seed",
        "12",
        "--out",
        c.to_str().unwrap(),
        "--quiet",
    ]);
    assert_ne!(
        std::fs::read(a.join("microstructure.img")).unwrap(),
        std::fs::read(c.join("microstructure.img")).unwrap()
    );
}

#[test]
fn summary_and_particle_list_snapshots() {
    let dir = scratch("snap");
    let d = dir.to_str().unwrap();
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "12",
        "--psd-model",
        "mono",
        "--diameter-um",
        "5",
        "--wc",
        "0.6",
        "--seed",
        "5",
        "--out",
        d,
        "--quiet",
    ]);
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("microstructure.json")).unwrap()).unwrap();
    insta::assert_json_snapshot!("summary_json", json, {
        ".wall_seconds" => "[seconds]",
        ".config.out" => "[out]",
        ".outputs" => "[outputs]",
        ".cempack_version" => "[version]",
    });
    let csv = std::fs::read_to_string(dir.join("microstructure.particles.csv")).unwrap();
    insta::assert_snapshot!("particles_csv", csv);
}

#[test]
fn help_text() {
    let o = cempack(&["generate", "--method", "rsa", "--help"]);
    assert!(o.status.success());
    insta::assert_snapshot!("generate_help", String::from_utf8_lossy(&o.stdout));
    let o = cempack(&["--help"]);
    insta::assert_snapshot!("main_help", String::from_utf8_lossy(&o.stdout));
}

#[test]
fn config_file_sets_options_and_flags_override() {
    let dir = scratch("config");
    let d = dir.to_str().unwrap();
    let cfg = fixture("paste.toml");
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--config",
        cfg.to_str().unwrap(),
        "--seed",
        "8",
        "--out",
        d,
        "--quiet",
    ]);
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("microstructure.json")).unwrap()).unwrap();
    assert_eq!(json["seed"], 8);
    assert_eq!(json["config"]["psd"], "cement141");
    assert_eq!(json["config"]["wc"], 0.45);
    assert_eq!(json["dims"], serde_json::json!([40, 40, 40]));
    assert!(json["phases"]
        .as_array()
        .unwrap()
        .iter()
        .any(|p| p["id"] == 7));
    let bad = fixture("bad_key.toml");
    let e = run_err("config-bad", &["--config", bad.to_str().unwrap()]);
    assert!(e.contains("bad_key.toml:2: colour: unknown key"), "{e}");
}

#[test]
fn config_errors_name_the_file_line_and_key() {
    let err = |name: &str| {
        let cfg = fixture(&format!("config/{name}"));
        run_err(
            &format!("config-{name}"),
            &["--config", cfg.to_str().unwrap()],
        )
    };
    let e = err("wrong_type.toml");
    assert!(
        e.contains("wrong_type.toml:2: wc: invalid type: string \"lots\", expected f64"),
        "{e}"
    );
    let e = err("negative.toml");
    assert!(
        e.contains("negative.toml:3: wc: -0.3: must be a water/solids mass ratio above 0"),
        "{e}"
    );
    let e = err("duplicate.toml");
    assert!(
        e.contains("duplicate.toml:3: wc:") && e.contains("duplicate key"),
        "{e}"
    );
    // A negative number on the command line reaches the range check too.
    let e = run_err("negative-flag", &["--wc", "-0.4"]);
    assert!(
        e.contains("invalid --wc -0.4: must be a water/solids mass ratio"),
        "{e}"
    );
}

#[test]
fn a_json_job_runs_like_the_same_flags() {
    let a = scratch("json-job");
    let b = scratch("json-job-flags");
    let job = fixture("config/job.json");
    run_ok(&[
        "generate",
        "--config",
        job.to_str().unwrap(),
        "--out",
        a.to_str().unwrap(),
        "--quiet",
    ]);
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "30",
        "--max-diameter-um",
        "22",
        "--wc",
        "0.5",
        "--seed",
        "4",
        "--out",
        b.to_str().unwrap(),
        "--quiet",
    ]);
    for f in [
        "microstructure.img",
        "microstructure.pimg",
        "microstructure.particles.csv",
    ] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn threads_reach_the_packing_engine() {
    let dir = scratch("pack-threads");
    run_ok(&[
        "generate",
        "--protocol",
        "bed",
        "--method",
        "pack",
        "--cof",
        "2",
        "--size",
        "40",
        "--max-diameter-um",
        "20",
        "--threads",
        "2",
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("microstructure.json")).unwrap()).unwrap();
    let rounds = json["packing"]["rounds"].as_array().unwrap();
    assert!(!rounds.is_empty());
    assert!(rounds.iter().all(|r| r["threads"] == 2), "{rounds:?}");
}

#[test]
fn refuses_to_overwrite_without_force() {
    let dir = scratch("force");
    let d = dir.to_str().unwrap();
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "20",
        "--max-diameter-um",
        "15",
        "--out",
        d,
        "--quiet",
    ]);
    let o = cempack(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "20",
        "--max-diameter-um",
        "15",
        "--out",
        d,
        "--quiet",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("exists; pass --force"),
        "{}",
        stderr(&o)
    );
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "20",
        "--max-diameter-um",
        "15",
        "--out",
        d,
        "--quiet",
        "--force",
    ]);
}

#[test]
fn shared_fine_ids_keep_ids_small() {
    let dir = scratch("fines-id");
    let d = dir.to_str().unwrap();
    let o = cempack(&["generate", "--method", "rsa", "--out", d]);
    assert!(o.status.success());
    assert!(stderr(&o).contains("above 32,767"), "{}", stderr(&o));
    let dir2 = scratch("fines-id-2");
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--out",
        dir2.to_str().unwrap(),
        "--fines-share-id",
        "--quiet",
    ]);
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir2.join("microstructure.json")).unwrap()).unwrap();
    assert!(json["max_particle_id"].as_u64().unwrap() <= 32_767);
    assert!(json["warnings"].as_array().unwrap().is_empty());
}

#[test]
fn cemhyd3d_output_loads_as_cemhyd3d_expects() {
    let dir = scratch("cemhyd3d");
    let d = dir.to_str().unwrap();
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--ids",
        "cemhyd3d",
        "--phase",
        "gypsum:0.05",
        "--no-clinker",
        "--out",
        d,
        "--quiet",
    ]);
    let text = std::fs::read_to_string(dir.join("microstructure.img")).unwrap();
    assert!(!text.starts_with("Version"));
    let (_, img) = vcctl::read_img(text.as_bytes(), Some(vcctl::VoxelOrder::ZFastest)).unwrap();
    let (_, pimg) = vcctl::read_pimg_file(
        &dir.join("microstructure.pimg"),
        Some(vcctl::VoxelOrder::ZFastest),
    )
    .unwrap();
    assert!(img.voxels.iter().all(|&v| [0, 1, 5].contains(&v)));
    let ids: std::collections::HashSet<u32> = pimg.ids.iter().copied().collect();
    assert!(ids.iter().all(|&i| i == 0 || (100..=32_767).contains(&i)));
    // Fines are id 0 but solid.
    assert!(img
        .voxels
        .iter()
        .zip(&pimg.ids)
        .any(|(&v, &i)| v != 0 && i == 0));
}

#[test]
fn analyze_reports_fractions_and_particles() {
    let dir = scratch("analyze");
    let d = dir.to_str().unwrap();
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "30",
        "--max-diameter-um",
        "25",
        "--out",
        d,
        "--quiet",
    ]);
    let img = dir.join("microstructure.img");
    let pimg = dir.join("microstructure.pimg");
    let o = cempack(&[
        "analyze",
        img.to_str().unwrap(),
        "--pimg",
        pimg.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("microstructure.json")).unwrap()).unwrap();
    assert_eq!(r["porosity"], s["porosity"]);
    assert_eq!(r["particles"], s["particles"]);
    assert_eq!(r["solid_voxels_without_particle"], 0);
    let o = cempack(&["analyze", fixture("tiny_thames.img").to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("Thames") && text.contains("porosity 0.3750"),
        "{text}"
    );
}

// ---- bad input: one test per case, each asserting the message ----

/// Generating with the PSD table `fixture_name` fails with a message containing `want`.
fn assert_psd_error(scratch_name: &str, fixture_name: &str, want: &[&str]) {
    let e = run_err(
        scratch_name,
        &["--psd", fixture(fixture_name).to_str().unwrap()],
    );
    for w in want {
        assert!(e.contains(w), "expected `{w}` in: {e}");
    }
}

#[test]
fn error_negative_size_in_psd() {
    assert_psd_error(
        "e-neg",
        "bad_negative.psd",
        &["bad_negative.psd:3: size: -2 must be positive"],
    );
}

#[test]
fn error_nan_size_in_psd() {
    assert_psd_error(
        "e-nan",
        "bad_nan.psd",
        &["bad_nan.psd:2: size: `NaN` is not a finite number"],
    );
}

#[test]
fn error_fractions_sum_to_zero() {
    assert_psd_error(
        "e-zero",
        "bad_zero.psd",
        &["bad_zero.psd", "the fractions sum to zero"],
    );
}

#[test]
fn error_unknown_unit() {
    assert_psd_error(
        "e-unit",
        "bad_unit.csv",
        &["bad_unit.csv:1: Size (inch): unknown unit `inch`"],
    );
}

#[test]
fn error_empty_psd_file() {
    assert_psd_error(
        "e-empty",
        "empty.psd",
        &["empty.psd:0: table: the PSD table holds no data rows"],
    );
}

#[test]
fn error_missing_psd_file() {
    let e = run_err("e-missing", &["--psd", "no/such/file.psd"]);
    assert!(
        e.contains("no/such/file.psd") && e.contains("No such file"),
        "{e}"
    );
}

#[test]
fn error_particle_larger_than_box() {
    let e = run_err(
        "e-big",
        &["--size", "20", "--psd-model", "mono", "--diameter-um", "30"],
    );
    assert!(e.contains("diameter 30 voxels (30 um, phase C3S) is larger than the box's smallest edge of 20 voxels"), "{e}");
    // Folding the tail makes it fit, and the summary says so.
    let dir = scratch("e-big-fold");
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "20",
        "--psd-model",
        "mono",
        "--diameter-um",
        "30",
        "--max-diameter-um",
        "9",
        "--wc",
        "0.8",
        "--quiet",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("microstructure.json")).unwrap()).unwrap();
    assert!(
        s["warnings"][0]
            .as_str()
            .unwrap()
            .contains("above --max-diameter-um 9"),
        "{}",
        s["warnings"]
    );
}

#[test]
fn error_wc_not_positive() {
    let e = run_err("e-wc0", &["--wc", "0"]);
    assert!(
        e.contains("invalid --wc 0: must be a water/solids mass ratio above 0"),
        "{e}"
    );
    let e = run_err("e-wcneg", &["--wc=-0.2"]);
    assert!(e.contains("invalid --wc -0.2"), "{e}");
}

#[test]
fn error_solid_fraction_rsa_cannot_reach() {
    let e = run_err(
        "e-dense",
        &[
            "--size",
            "30",
            "--psd-model",
            "mono",
            "--diameter-um",
            "9",
            "--solid-fraction",
            "0.6",
            "--max-tries",
            "20000",
        ],
    );
    assert!(
        e.contains("could not place a particle of phase C3S with diameter 9 voxels"),
        "{e}"
    );
    assert!(e.contains("of the target 0.6000"), "{e}");
    // With --allow-shortfall the run completes and reports it.
    let dir = scratch("e-dense-ok");
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "30",
        "--psd-model",
        "mono",
        "--diameter-um",
        "9",
        "--solid-fraction",
        "0.6",
        "--max-tries",
        "20000",
        "--allow-shortfall",
        "--quiet",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("microstructure.json")).unwrap()).unwrap();
    assert_eq!(s["shortfalls"].as_array().unwrap().len(), 1);
    assert!(s["warnings"][0]
        .as_str()
        .unwrap()
        .starts_with("shortfall: placed"));
    assert!(s["solid_fraction"].as_f64().unwrap() < 0.6);
}

#[test]
fn error_img_shorter_than_header() {
    let o = cempack(&["analyze", fixture("short.img").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("short.img:12: phase id: the header says 2x2x2 = 8 voxels but the file ends after 7 values"), "{e}");
}

#[test]
fn error_pimg_size_differs_from_img() {
    let o = cempack(&[
        "analyze",
        fixture("tiny_v7.img").to_str().unwrap(),
        "--pimg",
        fixture("mismatch.pimg").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("mismatch.pimg:2: X_Size/Y_Size/Z_Size: the particle image is 2x2x3 but its phase image is 2x2x2"), "{e}");
}

#[test]
fn error_bad_size_and_phase() {
    let e = run_err("e-size", &["--size", "10x0x10"]);
    assert!(e.contains("invalid --size `10x0x10`"), "{e}");
    let e = run_err("e-phase", &["--phase", "kryptonite:0.1"]);
    assert!(e.contains("`kryptonite` is not a phase"), "{e}");
}

#[test]
fn dispersion_keeps_particles_apart() {
    let dir = scratch("dispersion");
    let d = dir.to_str().unwrap();
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "40",
        "--psd-model",
        "mono",
        "--diameter-um",
        "5",
        "--porosity",
        "0.8",
        "--dispersion",
        "1",
        "--out",
        d,
        "--quiet",
    ]);
    let (_, img) = vcctl::read_img_file(&dir.join("microstructure.img"), None).unwrap();
    let (_, pimg) = vcctl::read_pimg_file(&dir.join("microstructure.pimg"), None).unwrap();
    assert!((img.solid_fraction() - 0.2).abs() < 1e-6);
    let csv = std::fs::read(dir.join("microstructure.particles.csv")).unwrap();
    let fines: std::collections::HashSet<u32> = cempack::io::particles::read(csv.as_slice())
        .unwrap()
        .into_iter()
        .filter(|p| p.voxels == 1)
        .map(|p| p.id)
        .collect();
    let l = pimg.lattice;
    let mut touching = 0;
    for i in 0..l.len() {
        let a = pimg.ids[i];
        if a == 0 || fines.contains(&a) {
            continue;
        }
        let [x, y, z] = l.coords(i);
        for m in cempack::grain::FACES {
            let j = l
                .index_wrapped([
                    x as i64 + m[0] as i64,
                    y as i64 + m[1] as i64,
                    z as i64 + m[2] as i64,
                ])
                .unwrap();
            let b = pimg.ids[j];
            if b != 0 && b != a && !fines.contains(&b) {
                touching += 1;
            }
        }
    }
    assert_eq!(touching, 0, "grains placed with --dispersion 1 touch");
    // Without dispersion, at this density some grains do touch: the check can fail.
    let dir0 = scratch("dispersion-0");
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "40",
        "--psd-model",
        "mono",
        "--diameter-um",
        "5",
        "--solid-fraction",
        "0.35",
        "--out",
        dir0.to_str().unwrap(),
        "--quiet",
    ]);
    let (_, p0) = vcctl::read_pimg_file(&dir0.join("microstructure.pimg"), None).unwrap();
    let touching0 = (0..l.len())
        .filter(|&i| {
            let a = p0.ids[i];
            let [x, y, z] = l.coords(i);
            a != 0
                && cempack::grain::FACES.iter().any(|m| {
                    let b = p0.ids[l
                        .index_wrapped([
                            x as i64 + m[0] as i64,
                            y as i64 + m[1] as i64,
                            z as i64 + m[2] as i64,
                        ])
                        .unwrap()];
                    b != 0 && b != a
                })
        })
        .count();
    assert!(touching0 > 0);
}

#[test]
fn error_job_larger_than_max_memory() {
    let e = run_err(
        "e-mem",
        &["--size", "400", "--max-memory", "100M", "--no-clinker"],
    );
    assert!(
        e.contains(
            "the job needs about 0.43 GB of memory (estimated) but --max-memory allows 0.10 GB"
        ),
        "{e}"
    );
    // The default clinker split adds its FFT buffers, 80 bytes per voxel.
    let e = run_err("e-mem-clinker", &["--size", "400", "--max-memory", "100M"]);
    assert!(e.contains("the job needs about 5.54 GB of memory"), "{e}");
    let o = cempack(&["generate", "--method", "rsa", "--size", "1000", "--dry-run"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("box 1000x1000x1000") && text.contains("estimated peak memory"),
        "{text}"
    );
}

#[test]
fn exports_are_written_beside_the_image() {
    let dir = scratch("gen-export");
    let d = dir.to_str().unwrap();
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "30",
        "--max-diameter-um",
        "25",
        "--export",
        "npy,vti,vtp",
        "--out",
        d,
        "--quiet",
    ]);
    let (_, img) = vcctl::read_img_file(&dir.join("microstructure.img"), None).unwrap();
    let npy = std::fs::read(dir.join("microstructure.npy")).unwrap();
    assert_eq!(&npy[npy.len() - img.voxels.len()..], img.voxels.as_slice());
    assert!(dir.join("microstructure.vti").exists() && dir.join("microstructure.vtp").exists());
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("microstructure.json")).unwrap()).unwrap();
    assert_eq!(s["outputs"].as_array().unwrap().len(), 7);
    // An unknown format fails before anything is generated.
    let e = run_err("gen-export-bad", &["--export", "vti,bogus"]);
    assert!(e.contains("unknown export format `bogus`"), "{e}");
}

#[test]
fn clinker_phases_and_pictures_from_generate() {
    let plain = scratch("gen-plain");
    let dir = scratch("gen-clinker");
    let common = [
        "--size",
        "50",
        "--max-diameter-um",
        "40",
        "--seed",
        "4",
        "--quiet",
        "--no-sulfates",
        // A solid-fraction target: a w/c would plan the clinker paste with the density of
        // its split, and the two images would differ in more than the phase ids.
        "--solid-fraction",
        "0.44",
    ];
    let mut a = vec![
        "generate",
        "--method",
        "rsa",
        "--out",
        plain.to_str().unwrap(),
        "--no-clinker",
    ];
    a.extend(common);
    run_ok(&a);
    let mut b = vec![
        "generate",
        "--method",
        "rsa",
        "--out",
        dir.to_str().unwrap(),
        "--clinker",
        "cement140",
        "--render",
    ];
    b.extend(common);
    run_ok(&b);
    let (_, p) = vcctl::read_img_file(&plain.join("microstructure.img"), None).unwrap();
    let (_, c) = vcctl::read_img_file(&dir.join("microstructure.img"), None).unwrap();
    let (_, pimg) = vcctl::read_pimg_file(&dir.join("microstructure.pimg"), None).unwrap();
    // The pore is untouched and every clinker voxel still belongs to a particle.
    for i in 0..c.voxels.len() {
        assert_eq!(p.voxels[i] == 0, c.voxels[i] == 0);
        if c.voxels[i] != 0 {
            assert!((1..=4).contains(&c.voxels[i]));
            assert_ne!(pimg.ids[i], 0);
        }
    }
    // Volume fractions of the clinker as in cement140.pfc.
    let counts = c.counts();
    let clinker: u64 = (1..=4).map(|k| counts[k]).sum();
    for (k, target) in [(1, 0.6865), (2, 0.1611), (3, 0.0813), (4, 0.0711)] {
        let f = counts[k] as f64 / clinker as f64;
        assert!((f - target).abs() < 0.005, "phase {k}: {f} vs {target}");
    }
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("microstructure.json")).unwrap()).unwrap();
    assert_eq!(s["clinker"]["cement"], "cement140");
    for f in [
        "microstructure-xy-25.png",
        "microstructure-xz-25.png",
        "microstructure-yz-25.png",
        "microstructure-profile-z.svg",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    // analyze measures the same surface fractions the summary reports.
    let img = dir.join("microstructure.img");
    let o = cempack(&[
        "analyze",
        img.to_str().unwrap(),
        "--surface",
        "--two-point",
        "1,2",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let surf = r["surface_fractions"].as_array().unwrap();
    for (row, target) in surf.iter().zip([0.6878, 0.1195, 0.1107, 0.0820]) {
        assert!(
            (row["surface_fraction"].as_f64().unwrap() - target).abs() < 0.02,
            "{row}"
        );
    }
    let s0 = r["two_point"]["s"][0].as_f64().unwrap();
    assert!((s0 - (counts[1] + counts[2]) as f64 / c.voxels.len() as f64).abs() < 1e-9);
}
