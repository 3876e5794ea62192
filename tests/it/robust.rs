//! Whole output sets (issue 24, formats/limits.md): concurrent runs into one folder, runs
//! killed at any moment, and the limits checked before allocation.

use crate::common::{cempack, cempack_env, scratch, stderr};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// A quick job: RSA, 60^3, the tail folded to fit.
fn job(out: &Path, seed: u32) -> Vec<String> {
    [
        "generate",
        "--method",
        "rsa",
        "--size",
        "60",
        "--max-diameter-um",
        "40",
        "-q",
        "--seed",
        &seed.to_string(),
        "--out",
        &out.display().to_string(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn run(args: &[String]) -> std::process::Output {
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    cempack(&a)
}

/// The bytes of the set's images and the seed of its summary (None when absent).
fn set_of(dir: &Path) -> (Option<Vec<u8>>, Option<Vec<u8>>, Option<u64>) {
    let read = |n: &str| std::fs::read(dir.join(n)).ok();
    let seed = read("microstructure.json").map(|j| {
        let v: serde_json::Value = serde_json::from_slice(&j).unwrap();
        v["seed"].as_u64().unwrap()
    });
    (
        read("microstructure.img"),
        read("microstructure.pimg"),
        seed,
    )
}

/// Leftovers of a run: stage folders and temporary files.
fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|r| {
            r.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(".cempack-stage-") || n.contains(".tmp-"))
                .collect()
        })
        .unwrap_or_default()
}

fn references(root: &Path) -> [(Vec<u8>, Vec<u8>); 2] {
    [1, 2].map(|s| {
        let d = root.join(format!("ref{s}"));
        let o = run(&job(&d, s));
        assert!(o.status.success(), "{}", stderr(&o));
        let (img, pimg, _) = set_of(&d);
        (img.unwrap(), pimg.unwrap())
    })
}

#[test]
fn two_concurrent_runs_into_one_folder_one_succeeds_the_other_is_refused() {
    let root = scratch("robust-concurrent");
    let refs = references(&root);
    let mut in_use = 0;
    for trial in 0..20 {
        let out = root.join(format!("t{trial}"));
        let spawn = |seed| {
            Command::new(env!("CARGO_BIN_EXE_cempack"))
                .args(job(&out, seed))
                .env("CEMPACK_CACHE", root.join("cache"))
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (a, b) = (spawn(1), spawn(2));
        let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
        let ok: Vec<bool> = [&a, &b].iter().map(|o| o.status.success()).collect();
        assert_eq!(
            ok.iter().filter(|&&s| s).count(),
            1,
            "trial {trial}: exactly one run succeeds: {} / {}",
            stderr(&a),
            stderr(&b)
        );
        let (won, lost) = if ok[0] { (1, &b) } else { (2, &a) };
        let msg = stderr(lost);
        assert_eq!(lost.status.code(), Some(2));
        assert!(
            msg.contains("is in use by another cempack run (pid ") || msg.contains("exists"),
            "trial {trial}: {msg}"
        );
        in_use += msg.contains("is in use") as usize;
        let (img, pimg, seed) = set_of(&out);
        assert_eq!(seed, Some(won), "trial {trial}");
        assert!(
            img.as_ref() == Some(&refs[won as usize - 1].0),
            "trial {trial}: .img of seed {won}"
        );
        assert!(
            pimg.as_ref() == Some(&refs[won as usize - 1].1),
            "trial {trial}: .pimg of seed {won}"
        );
        assert!(
            leftovers(&out).is_empty(),
            "trial {trial}: {:?}",
            leftovers(&out)
        );
    }
    // The rest were refused because the first run had already written its set.
    eprintln!("20 trials: {in_use} refused by the lock of the running first run");
}

/// After a run into `out` over the seed-1 set died: the folder holds the old set, the
/// new one, or a set whose files the readers refuse (a commit cut short), never a mix
/// that reads as a set.
fn check_after_kill(out: &Path, refs: &[(Vec<u8>, Vec<u8>); 2], what: &str) -> &'static str {
    let (img, pimg, seed) = set_of(out);
    match seed {
        Some(s) => {
            let r = &refs[s as usize - 1];
            assert!(
                img.as_ref() == Some(&r.0),
                "{what}: .img is not of seed {s}"
            );
            assert!(
                pimg.as_ref() == Some(&r.1),
                "{what}: .pimg is not of seed {s}"
            );
            if s == 1 {
                "old set"
            } else {
                "new set"
            }
        }
        None => {
            // No completion record: the readers refuse the folder's files.
            let o = cempack(&[
                "analyze",
                &out.join("microstructure.img").display().to_string(),
            ]);
            assert_eq!(o.status.code(), Some(2), "{what}: analyze must refuse");
            assert!(stderr(&o).contains("killed run"), "{what}: {}", stderr(&o));
            "commit cut short (refused)"
        }
    }
}

#[test]
fn a_run_killed_at_any_moment_leaves_the_old_set_or_the_new_one_never_a_mix() {
    let root = scratch("robust-kill");
    let refs = references(&root);
    let mut seen = Vec::new();
    // Killed with SIGKILL after a delay, and aborted inside the commit after K renames.
    let kills: Vec<(Option<u64>, Option<usize>)> = [0u64, 20, 80, 200]
        .iter()
        .map(|&ms| (Some(ms), None))
        .chain((0..4).map(|k| (None, Some(k))))
        .collect();
    for (i, (ms, moves)) in kills.iter().enumerate() {
        let out = root.join(format!("k{i}"));
        let o = run(&job(&out, 1));
        assert!(o.status.success(), "{}", stderr(&o));
        let mut args = job(&out, 2);
        args.push("--force".into());
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_cempack"));
        cmd.args(&args)
            .env("CEMPACK_CACHE", root.join("cache"))
            .stderr(std::process::Stdio::null());
        if let Some(k) = moves {
            cmd.env("CEMPACK_TEST_ABORT_AFTER_MOVES", k.to_string());
        }
        let mut child = cmd.spawn().unwrap();
        if let Some(ms) = ms {
            std::thread::sleep(Duration::from_millis(*ms));
            let _ = child.kill();
        }
        let status = child.wait().unwrap();
        // A timed kill may come after the run ended: then the new set is there.
        assert!(
            !status.success() || ms.is_some(),
            "kill {i}: the abort did not stop the run"
        );
        let what = format!("kill {i} ({ms:?} ms, {moves:?} moves)");
        seen.push(check_after_kill(&out, &refs, &what));
        // The next run into the folder tidies what the dead one left and writes its set.
        let o = run(&args);
        assert!(o.status.success(), "{what}: {}", stderr(&o));
        assert_eq!(set_of(&out).2, Some(2));
        assert!(leftovers(&out).is_empty(), "{what}: {:?}", leftovers(&out));
    }
    // The commit aborted after 1-3 renames is the case that needs the readers' check.
    assert!(seen.contains(&"commit cut short (refused)"), "{seen:?}");
    assert!(seen.contains(&"old set"), "{seen:?}");
}

#[test]
fn a_stale_lock_and_temp_files_of_dead_runs_do_not_block_the_next_run() {
    let root = scratch("robust-stale");
    let out = root.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // What a crashed run leaves: its lock file (unlocked), a temporary file with a pid
    // that is not running, an incomplete stage folder.
    std::fs::write(out.join(".cempack.lock"), "pid 4000000\n").unwrap();
    std::fs::write(out.join(".microstructure.img.tmp-4000000"), "half").unwrap();
    std::fs::create_dir_all(out.join(".cempack-stage-4000000")).unwrap();
    std::fs::write(
        out.join(".cempack-stage-4000000/microstructure.img"),
        "half",
    )
    .unwrap();
    let o = run(&job(&out, 1));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(leftovers(&out).is_empty(), "{:?}", leftovers(&out));
    assert_eq!(set_of(&out).2, Some(1));
}

#[test]
fn pack_and_distribute_refuse_to_replace_outputs_without_force_and_never_their_input() {
    let root = scratch("robust-force");
    let bed = root.join("bed");
    let pack = |extra: &[&str]| {
        let mut a = vec![
            "pack", "--radius", "3", "--count", "20", "--size", "20x20x40", "--out",
        ];
        let b = bed.display().to_string();
        a.push(&b);
        a.extend_from_slice(extra);
        cempack(&a)
    };
    assert!(pack(&[]).status.success());
    let o = pack(&[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("exists; pass --force"),
        "{}",
        stderr(&o)
    );
    assert!(pack(&["--force"]).status.success());
    let img = bed.join("bed.img").display().to_string();
    let o = cempack(&[
        "distribute",
        &img,
        "--clinker",
        "cement140",
        "--out",
        &img,
        "--force",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("is also this command's input"),
        "{}",
        stderr(&o)
    );
    let out = root.join("d.img").display().to_string();
    std::fs::write(&out, "keep").unwrap();
    let o = cempack(&[
        "distribute",
        &img,
        "--clinker",
        "cement140",
        "--out",
        &out,
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("exists; pass --force"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(&out).unwrap(), b"keep");
}

#[test]
fn sizes_are_refused_before_allocation_naming_the_limit() {
    let root = scratch("robust-sizes");
    let write = |n: &str, t: &str| -> PathBuf {
        let p = root.join(n);
        std::fs::write(&p, t).unwrap();
        p
    };
    let huge = write(
        "huge.img",
        "Version: 7.0\nX_Size: 100000\nY_Size: 100000\nZ_Size: 100000\nImage_Resolution: 1.00\n1\n0\n",
    );
    let over = write(
        "over.img",
        "Version: 7.0\nX_Size: 4294967296\nY_Size: 4294967296\nZ_Size: 1\nImage_Resolution: 1.00\n1\n",
    );
    let short = write(
        "short.img",
        "Version: 7.0\nX_Size: 1000\nY_Size: 1000\nZ_Size: 1000\nImage_Resolution: 1.00\n1\n0\n",
    );
    for (p, want) in [
        (&huge, "at most 2147483648"),
        (&over, "at most 2147483648"),
        (&short, "hold at most 3 values"),
    ] {
        for cmd in ["analyze", "render"] {
            let o = cempack(&[cmd, &p.display().to_string()]);
            assert_eq!(o.status.code(), Some(2), "{cmd} {}", p.display());
            assert!(stderr(&o).contains(want), "{cmd}: {}", stderr(&o));
        }
        let npy = root.join("x.npy");
        let o = cempack(&[
            "convert",
            &p.display().to_string(),
            &npy.display().to_string(),
        ]);
        assert_eq!(o.status.code(), Some(2));
        assert!(!npy.exists(), "convert left {}", npy.display());
    }
    let o = cempack_env(&["generate", "--size", "3000000", "--dry-run"], &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("at most 2147483648"), "{}", stderr(&o));
}

#[test]
fn a_psd_in_the_wrong_unit_is_said_in_the_summary_and_an_empty_paste_refused() {
    let root = scratch("robust-degenerate");
    let psd = root.join("nm.csv");
    // Sizes that are plainly um, headed nm: every grain becomes a one-voxel fine.
    std::fs::write(&psd, "Diameter (nm),fraction\n1,0.2\n5,0.3\n20,0.5\n").unwrap();
    let out = root.join("fines");
    let o = cempack(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "20",
        "--no-clinker",
        "--no-sulfates",
        "--psd",
        &psd.display().to_string(),
        "--out",
        &out.display().to_string(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("microstructure.json")).unwrap()).unwrap();
    let w = s["warnings"].to_string();
    assert!(
        w.contains("is one-voxel fines") && w.contains("unit of the PSD"),
        "{w}"
    );
    let out = root.join("empty");
    let o = cempack(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "20",
        "--max-diameter-um",
        "10",
        "--solid-fraction",
        "1e-6",
        "--out",
        &out.display().to_string(),
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("is no solid voxel: nothing to place"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
}

#[test]
fn a_full_disk_leaves_the_old_set_whole() {
    let root = scratch("robust-full-disk");
    let out = root.join("out");
    let o = run(&job(&out, 1));
    assert!(o.status.success(), "{}", stderr(&o));
    let old = set_of(&out);
    // A file-size limit of 600 KiB: the new .img (about 430 KB) fits, its .pimg does not.
    let mut args = job(&out, 2);
    args.push("--force".into());
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -f 600 && exec '{}' \"$@\"",
            env!("CARGO_BIN_EXE_cempack")
        ))
        .arg("sh")
        .args(&args)
        .env("CEMPACK_CACHE", root.join("cache"))
        .output()
        .unwrap();
    assert!(!o.status.success(), "the limit did not stop the run");
    assert_eq!(set_of(&out), old, "the old set is untouched");
    // The next run without the limit tidies the stage folder and writes its set.
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(set_of(&out).2, Some(2));
    assert!(leftovers(&out).is_empty(), "{:?}", leftovers(&out));
}

#[test]
fn an_export_into_a_folder_that_does_not_exist_yet_is_written() {
    let root = scratch("robust-new-folder");
    let out = root.join("new/deeper");
    let mut args = job(&out, 1);
    args.extend(["--export".into(), "npy".into()]);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("microstructure.npy").exists());
    assert!(leftovers(&out).is_empty(), "{:?}", leftovers(&out));
}

#[test]
fn a_long_path_is_named_whole_in_errors() {
    // a checkout deep in long folders (CI's is) must not have its paths cut
    let root = scratch("robust-long-path");
    let deep = root.join("a-folder-with-a-long-name/and-another-long-one/and-one-more");
    std::fs::create_dir_all(&deep).unwrap();
    let missing = deep.join("missing-phase-image.img");
    let p = missing.display().to_string();
    assert!(p.chars().count() > 80, "{p}");
    let o = cempack(&["analyze", &p]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains(&p), "{}", stderr(&o));
    // an existing output named in a refusal
    let img = deep.join("x.img");
    std::fs::write(&img, "x").unwrap();
    let e = cempack::export::check_writable(&img, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains(&img.display().to_string()), "{e}");
}
