//! The packing engine: no overlap, mode and friction ordering, free fall, periodic
//! wrap, exactness of the free-fall skip, determinism, the CLI.

use crate::common::{cempack, cempack_env, kill_past_checkpoint, scratch, stderr};
use cempack::engine::{self, Bed, BedSpec, GrainClass, Mode, PackParams};
use cempack::grain::Digitisation;
use cempack::particle::Particle;
use cempack::progress::Silent;

fn spec(dims: [usize; 3], rule: Digitisation, classes: &[(u32, usize)]) -> BedSpec {
    BedSpec {
        dims,
        resolution_um: 1.0,
        digitisation: rule,
        classes: classes
            .iter()
            .map(|&(size, count)| GrainClass { size, count })
            .collect(),
    }
}

fn params(mode: Mode, cof: f64, seed: u64) -> PackParams {
    let mut p = PackParams {
        mode,
        cof,
        seed,
        ..PackParams::default()
    };
    // Shorter stop windows than the default keep the suite fast on small beds.
    p.stop.window = 200;
    p.stop.max_iterations = 3000;
    p
}

#[test]
fn no_overlap_after_every_iteration() {
    // Mono and polydisperse (genmic 3..11 voxels), with friction, through the fall and
    // the settling.
    for (rule, classes, cof) in [
        (Digitisation::Paper, vec![(3, 70)], 0.3),
        (
            Digitisation::Genmic,
            vec![(11, 6), (7, 20), (4, 60), (3, 80)],
            0.0,
        ),
    ] {
        let s = spec([30, 30, 120], rule, &classes);
        let mut bed = Bed::from_rsa(&params(Mode::Contact, cof, 5), &s).unwrap();
        bed.check_no_overlap().unwrap();
        for _ in 0..400 {
            bed.step();
            if let Err(e) = bed.check_no_overlap() {
                panic!("iteration {}: {e}", bed.iteration());
            }
        }
        let r = bed.finish();
        assert!(
            r.measures.packing_fraction_bulk > 0.35,
            "{}",
            r.measures.packing_fraction_bulk
        );
    }
}

fn bulk(mode: Mode, cof: f64, seed: u64) -> f64 {
    let s = spec([40, 40, 600], Digitisation::Paper, &[(4, 350)]);
    let mut p = params(mode, cof, seed);
    if mode == Mode::Rsa {
        p.rsa_tries = 20_000;
    }
    let s = if mode == Mode::Rsa {
        spec([40, 40, 80], Digitisation::Paper, &[(4, 2000)])
    } else {
        s
    };
    engine::run(&p, &s, &Silent)
        .unwrap()
        .measures
        .packing_fraction_bulk
}

#[test]
#[ignore = "slow: an RSA, a gravity and a contact bed of 350 to 2000 grains, run by .ci/run with --ignored"]
fn rsa_below_gravity_below_contact() {
    let rsa = bulk(Mode::Rsa, 0.0, 1);
    let gravity = bulk(Mode::Gravity, 0.0, 1);
    let contact = bulk(Mode::Contact, 0.0, 1);
    assert!(rsa < 0.40, "rsa {rsa}");
    assert!(
        rsa < gravity && gravity < contact,
        "rsa {rsa} gravity {gravity} contact {contact}"
    );
}

#[test]
#[ignore = "slow: three contact-mode beds of 350 grains in 40x40x600, run by .ci/run with --ignored"]
fn phi_falls_as_cof_rises() {
    let phis: Vec<f64> = [0.0, 0.7, 2.0]
        .iter()
        .map(|&c| bulk(Mode::Contact, c, 2))
        .collect();
    assert!(phis[0] > phis[1] && phis[1] > phis[2], "{phis:?}");
}

#[test]
fn a_free_falling_particle_only_moves_down() {
    for skip in [true, false] {
        let s = spec([40, 40, 200], Digitisation::Paper, &[]);
        let mut p = params(Mode::Contact, 0.0, 3);
        p.free_fall_skip = skip;
        // Two grains far apart and one pair about to touch, high in the box.
        let mut bed = Bed::from_grains(&p, &s, &[(4, [10, 10, 150]), (4, [30, 30, 100])]).unwrap();
        let mut prev = bed.centres();
        for _ in 0..90 {
            bed.step();
            let now = bed.centres();
            for (a, b) in prev.iter().zip(&now) {
                assert_eq!((a[0], a[1]), (b[0], b[1]), "moved sideways while falling");
                assert_eq!(b[2], a[2] - 1.0, "did not fall one voxel");
            }
            prev = now;
        }
        assert_eq!(prev[1][2], 10.0);
    }
}

/// The event-driven skip of provably isolated falling grains changes nothing.
#[test]
fn free_fall_skip_is_exact() {
    // Two sizes; then a wide PSD over four grid levels, whose RSA cloud holds many
    // candidates at once (falling candidates are seen by each other's horizon search
    // only within 2 voxels; a failing one clamps the others).
    for (dims, classes, iterations) in [
        ([36, 36, 400], vec![(9, 40), (5, 60)], 700),
        (
            [48, 48, 360],
            vec![(15, 3), (7, 20), (3, 150), (2, 400)],
            500,
        ),
    ] {
        let s = spec(dims, Digitisation::Genmic, &classes);
        let run = |skip: bool| {
            let mut p = params(Mode::Contact, 0.3, 9);
            p.free_fall_skip = skip;
            p.stop.max_iterations = iterations;
            let r = engine::run(&p, &s, &Silent).unwrap();
            (r.particles, r.iterations, r.moves)
        };
        assert_eq!(run(true), run(false), "{classes:?}");
    }
}

/// A run interrupted twice and restored from its checkpoints (through the file
/// format, on another thread count) ends in the bed of the uninterrupted run: the same
/// grains, iterations, moves and stop; interrupted in the fall (free-fall certificates
/// in flight) and once settled enough for the stop rule's windows to matter.
#[test]
#[ignore = "slow: two beds run whole and restored twice from checkpoints, run by .ci/run with --ignored"]
fn run_restored_from_checkpoints_gives_the_uninterrupted_bed() {
    let mut reasons = Vec::new();
    for (dims, rule, classes, cof, stops) in [
        (
            [48, 48, 360],
            Digitisation::Genmic,
            vec![(15, 3), (7, 20), (3, 150), (2, 400)],
            0.3,
            [120, 310],
        ),
        (
            [30, 30, 200],
            Digitisation::Paper,
            vec![(3, 200)],
            0.0,
            [40, 450],
        ),
    ] {
        let s = spec(dims, rule, &classes);
        let mut p = params(Mode::Contact, cof, 5);
        p.stop.window = 60;
        p.stop.max_iterations = 700;
        let whole = engine::run(&p, &s, &Silent).unwrap();
        let mut bed = Bed::from_rsa(&p, &s).unwrap();
        for (piece, &at) in stops.iter().enumerate() {
            let r = bed.run_with(
                &Silent,
                |b| {
                    if b.iteration() == at {
                        Err(at)
                    } else {
                        Ok(())
                    }
                },
            );
            assert_eq!(r, Err(at), "{classes:?}: the run stopped before {at}");
            if piece == 0 {
                assert!(bed.falling_count() > 0, "no grain in free fall at {at}");
            }
            let mut file = Vec::new();
            engine::checkpoint::write(&mut file, &bed.checkpoint(at as f64)).unwrap();
            let ck = engine::checkpoint::read(&file[..]).unwrap();
            assert_eq!((ck.iteration, ck.seconds), (at, at as f64));
            let mut q = p.clone();
            q.threads = 1 + (piece + 1) % 2;
            bed = Bed::restore(&q, &s, &ck).unwrap();
        }
        bed.run(&Silent);
        let again = bed.finish();
        assert_eq!(again.particles, whole.particles, "{classes:?}");
        assert_eq!(
            (again.iterations, again.moves, again.stop_reason),
            (whole.iterations, whole.moves, whole.stop_reason),
            "{classes:?}"
        );
        assert_eq!(
            again.measures.packing_fraction_bulk,
            whole.measures.packing_fraction_bulk
        );
        reasons.push(whole.stop_reason);
    }
    assert!(
        reasons.contains(&engine::StopReason::Settled),
        "no bed stopped by the window rule ({reasons:?}): the restored history is not tested"
    );
}

/// A checkpoint restores only the run that wrote it, and a damaged one is refused
/// with a reason.
#[test]
fn restore_refuses_a_checkpoint_of_another_run_or_a_damaged_one() {
    let s = spec([24, 24, 80], Digitisation::Paper, &[(3, 30)]);
    let p = params(Mode::Contact, 0.3, 2);
    let mut bed = Bed::from_rsa(&p, &s).unwrap();
    for _ in 0..5 {
        bed.step();
    }
    let ck = bed.checkpoint(0.0);
    let refused =
        |p: &PackParams, s: &BedSpec, ck: &engine::Checkpoint| match Bed::restore(p, s, ck) {
            Ok(_) => panic!("a checkpoint of another run or a damaged one was accepted"),
            Err(e) => e.to_string(),
        };
    let mut other = p.clone();
    other.seed = 3;
    assert!(refused(&other, &s, &ck).contains("of another run"));
    let s2 = spec([24, 24, 80], Digitisation::Paper, &[(3, 31)]);
    assert!(refused(&p, &s2, &ck).contains("of another run"));
    let mut e = ck.clone();
    e.engine = "cempack-engine r0".into();
    assert!(refused(&p, &s, &e).contains("written by cempack-engine r0"));
    let mut e = ck.clone();
    e.grains[4][3] = 79;
    assert!(refused(&p, &s, &e).contains("grain 4 at"));
    let mut e = ck.clone();
    e.grains.pop();
    assert!(refused(&p, &s, &e).contains("holds 29 grains, the bed 30"));
    let mut e = ck.clone();
    e.grains[1] = e.grains[0];
    assert!(refused(&p, &s, &e).contains("overlap"));
    let mut e = ck.clone();
    e.grains[2][0] = 1;
    assert!(refused(&p, &s, &e).contains("grain 2: no size class 1"));
    let mut e = ck.clone();
    e.grains[3][1] = 24;
    assert!(refused(&p, &s, &e).contains("grain 3 at"));
    let mut e = ck.clone();
    e.grains[3][3] = i64::MAX;
    assert!(refused(&p, &s, &e).contains("outside the box"));
    let mut e = ck.clone();
    e.history.pop();
    assert!(refused(&p, &s, &e).contains("4 history rows for 5 iterations"));
    let mut text = Vec::new();
    engine::checkpoint::write(&mut text, &ck).unwrap();
    let text = String::from_utf8(text)
        .unwrap()
        .replace("\"version\":1", "\"version\":9");
    let err = engine::checkpoint::read(text.as_bytes())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("version: 9: this build reads version 1"),
        "{err}"
    );
    let err = engine::checkpoint::read(&b"{\"format\":\"cempack-checkpoint\",\"vers"[..])
        .unwrap_err()
        .to_string();
    assert!(err.contains("checkpoint"), "a truncated file: {err}");
}

/// `cempack pack --checkpoint`: a run killed in the middle and started again with the
/// same command goes on from its checkpoint and writes the bed of an uninterrupted run.
#[test]
#[ignore = "slow: cempack pack of 400 grains whole, killed and resumed, run by .ci/run with --ignored"]
fn pack_killed_and_started_again_goes_on_from_its_checkpoint() {
    let dir = scratch("pack_checkpoint_kill");
    let ck = dir.join("bed.ckpt.json");
    let (a, b) = (dir.join("whole"), dir.join("pieces"));
    let common = [
        "pack",
        "--radius",
        "3",
        "--count",
        "400",
        "--size",
        "40x40x300",
        "--cof",
        "0.3",
        "--seed",
        "4",
        "--max-iterations",
        "700",
        "--window",
        "100",
        "--no-image",
        "-q",
    ];
    let run = |out: &std::path::Path, extra: &[&str]| {
        let mut args: Vec<&str> = common.to_vec();
        args.extend(["--out", out.to_str().unwrap()]);
        args.extend(extra);
        args.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let o = cempack(&run(&a, &[]).iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    let pieces = run(
        &b,
        &[
            "--checkpoint",
            ck.to_str().unwrap(),
            "--checkpoint-every",
            "0",
        ],
    );
    // Killed once its checkpoint (written after every iteration) is past iteration 50.
    kill_past_checkpoint(&pieces, || vec![ck.clone()], 50);
    assert!(!b.join("bed.json").exists());
    // The checkpoint of this run is refused by a run with other options, naming it.
    let other_ck = dir.join("other.ckpt.json");
    std::fs::copy(&ck, &other_ck).unwrap();
    let mut other = run(
        &dir.join("other"),
        &["--checkpoint", other_ck.to_str().unwrap()],
    );
    let k = other.iter().position(|a| a == "--cof").unwrap();
    other[k + 1] = "0.4".into();
    let o = cempack(&other.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("other.ckpt.json")
            && e.contains("of another run")
            && e.contains("delete the file"),
        "{e}"
    );
    let o = cempack(&pieces.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!ck.exists(), "the checkpoint is removed when the run ends");
    let csv = |d: &std::path::Path| std::fs::read(d.join("bed.particles.csv")).unwrap();
    assert_eq!(csv(&a), csv(&b));
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(b.join("bed.json")).unwrap()).unwrap();
    assert!(
        json["resumed_from_iteration"].as_u64().unwrap() > 50,
        "{json}"
    );
    let whole: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("bed.json")).unwrap()).unwrap();
    assert!(whole.get("resumed_from_iteration").is_none());
    assert_eq!(json["iterations"], whole["iterations"]);
    assert_eq!(json["moves"], whole["moves"]);
    // A file that is no checkpoint is refused, naming it (--force: the finished run's
    // outputs are in the folder).
    std::fs::copy(dir.join("pieces").join("bed.json"), &ck).unwrap();
    let mut again = pieces.clone();
    again.push("--force".into());
    let o = cempack(&again.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("bed.ckpt.json") && e.contains("not a cempack checkpoint"),
        "{e}"
    );
    // --checkpoint-every out of range.
    let bad = run(
        &b,
        &["--checkpoint", "x.json", "--checkpoint-every", "1e30"],
    );
    let o = cempack(&bad.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(!o.status.success());
    assert!(stderr(&o).contains("checkpoint-every"), "{}", stderr(&o));
}

/// Particles, iterations and moves of a contact-mode bed run on `threads` workers.
fn run_with_threads(
    s: &BedSpec,
    cof: f64,
    seed: u64,
    max_iterations: u64,
    threads: usize,
) -> (Vec<Particle>, u64, u64) {
    let mut p = params(Mode::Contact, cof, seed);
    p.threads = threads;
    p.stop.max_iterations = max_iterations;
    let r = engine::run(&p, s, &Silent).unwrap();
    (r.particles, r.iterations, r.moves)
}

/// The slab schedule gives the sequential bed for any thread count (mono and
/// polydisperse, with friction, through the fall and the settling).
#[test]
#[ignore = "slow: two 40x40x300 beds on 1, 2, 3 workers and the rayon pool, run by .ci/run with --ignored"]
fn bed_is_thread_count_independent() {
    for (rule, classes, cof) in [
        (Digitisation::Paper, vec![(3, 300)], 0.3),
        (Digitisation::Genmic, vec![(9, 10), (5, 60), (3, 200)], 0.0),
    ] {
        let s = spec([40, 40, 300], rule, &classes);
        let run = |threads: usize| run_with_threads(&s, cof, 11, 500, threads);
        let one = run(1);
        assert_eq!(one, run(2), "threads 2");
        assert_eq!(one, run(3), "threads 3");
        assert_eq!(one, run(0), "rayon pool");
    }
}

/// In a box wide enough that most grains are far from every slab edge (so workers run
/// ahead of each other and wait only at the edges), the slab schedule still gives the
/// sequential bed.
#[test]
fn slab_schedule_in_a_wide_box_is_thread_count_independent() {
    let s = spec([160, 40, 200], Digitisation::Paper, &[(3, 600)]);
    let run = |threads: usize| run_with_threads(&s, 0.3, 5, 300, threads);
    let one = run(1);
    assert!(one.2 > 600 * 100, "the bed barely moved: {} moves", one.2);
    assert_eq!(one, run(2), "threads 2");
    assert_eq!(one, run(3), "threads 3");
}

/// Shifting the initial state across the periodic x and y boundaries shifts the
/// result: contacts, moves and wrap are exact through the boundaries.
#[test]
fn periodic_wrap_in_x_and_y() {
    let s = spec([30, 26, 100], Digitisation::Paper, &[(3, 50)]);
    let p = params(Mode::Contact, 0.0, 4);
    let rsa = Bed::from_rsa(&p, &s).unwrap();
    let grains: Vec<(u32, [i32; 3])> = rsa
        .centres()
        .iter()
        .map(|c| (3, [c[0] as i32, c[1] as i32, c[2] as i32]))
        .collect();
    let shifted: Vec<(u32, [i32; 3])> = grains
        .iter()
        .map(|&(r, q)| (r, [q[0] + 17, q[1] + 11, q[2]]))
        .collect();
    let mut a = Bed::from_grains(&p, &s, &grains).unwrap();
    let mut b = Bed::from_grains(&p, &s, &shifted).unwrap();
    for _ in 0..300 {
        a.step();
        b.step();
    }
    for (ca, cb) in a.centres().iter().zip(&b.centres()) {
        assert_eq!((ca[0] + 17.0).rem_euclid(30.0), cb[0]);
        assert_eq!((ca[1] + 11.0).rem_euclid(26.0), cb[1]);
        assert_eq!(ca[2], cb[2]);
    }
    // A pair touching across the x boundary is a face contact.
    let mut c = Bed::from_grains(&p, &s, &[(3, [3, 10, 50]), (3, [26, 10, 50])]).unwrap();
    assert_eq!(c.contacts(), vec![(1, 1, 0), (1, 1, 0)]);
}

/// The engine advises its large tables for transparent huge pages (`engine::sys`): where
/// memory sits must not change a bed, whether the advice is given, turned off, or a
/// user's own `GLIBC_TUNABLES` is set.
#[test]
fn huge_pages_do_not_change_the_bed() {
    let envs: [&[(&str, &str)]; 3] = [
        &[],
        &[("CEMPACK_HUGE_PAGES", "0")],
        &[("GLIBC_TUNABLES", "glibc.malloc.arena_max=2")],
    ];
    let mut beds = Vec::new();
    for (i, env) in envs.iter().enumerate() {
        let dir = scratch(&format!("pack-huge-pages-{i}"));
        let o = cempack_env(
            &[
                "pack",
                "--psd-model",
                "lognormal",
                "--median-um",
                "6",
                "--sigma",
                "0.5",
                "--size",
                "30x30",
                "--bed-height",
                "30",
                "--cof",
                "0.3",
                "--max-iterations",
                "300",
                "--no-image",
                "--quiet",
                "--out",
                dir.to_str().unwrap(),
            ],
            env,
        );
        assert!(o.status.success(), "{env:?}: {}", stderr(&o));
        beds.push(std::fs::read(dir.join("bed.particles.csv")).unwrap());
    }
    assert!(beds[0].len() > 1000, "a bed of some size");
    assert_eq!(beds[0], beds[1], "with CEMPACK_HUGE_PAGES=0");
    assert_eq!(beds[0], beds[2], "with a GLIBC_TUNABLES of the user's");
}

/// The binary does not start itself again: a running `cempack pack` has the
/// environment its parent gave it (read from `/proc`), with no `GLIBC_TUNABLES` added
/// that would leak to the programs it starts.
#[cfg(target_os = "linux")]
#[test]
fn the_binary_does_not_start_itself_again() {
    let dir = scratch("pack-no-reexec");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_cempack"))
        .args([
            "pack",
            "--radius",
            "4",
            "--count",
            "3000",
            "--size",
            "80x80x900",
        ])
        .args(["--no-image", "--quiet", "--out", dir.to_str().unwrap()])
        .env_remove("GLIBC_TUNABLES")
        .env("CEMPACK_TEST_MARKER", "1")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start cempack");
    let environ = format!("/proc/{}/environ", child.id());
    let exe = format!("/proc/{}/exe", child.id());
    let start = std::time::Instant::now();
    let mut seen = Vec::new();
    // Watch the process for a while (a re-exec would replace its environment within
    // milliseconds of the start).
    while start.elapsed() < std::time::Duration::from_millis(1500) {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        let vars: Vec<String> = std::fs::read(&environ)
            .unwrap_or_default()
            .split(|&b| b == 0)
            .filter(|v| !v.is_empty())
            .map(|v| String::from_utf8_lossy(v).into_owned())
            .collect();
        // (Between the fork and the exec the child is still the test binary.)
        let is_cempack =
            std::fs::read_link(&exe).is_ok_and(|p| p.file_name().is_some_and(|n| n == "cempack"));
        if is_cempack && !vars.is_empty() {
            seen.push(vars);
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    assert!(seen.len() > 5, "the running cempack was not seen");
    for vars in &seen {
        assert!(
            vars.iter().any(|v| v == "CEMPACK_TEST_MARKER=1"),
            "{vars:?}"
        );
        assert!(
            !vars.iter().any(|v| v.starts_with("GLIBC_TUNABLES")),
            "{vars:?}"
        );
    }
}

#[test]
fn pack_cli_writes_outputs_and_is_thread_independent() {
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let dir = scratch(&format!("pack-cli-{threads}"));
        let o = cempack(&[
            "pack",
            "--radius",
            "3",
            "--count",
            "60",
            "--size",
            "24x24x200",
            "--cof",
            "0.3",
            "--seed",
            "7",
            "--threads",
            threads,
            "--max-iterations",
            "800",
            "--quiet",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        outs.push(dir);
    }
    for f in ["bed.img", "bed.pimg", "bed.particles.csv"] {
        let a = std::fs::read(outs[0].join(f)).unwrap();
        let b = std::fs::read(outs[1].join(f)).unwrap();
        assert_eq!(a, b, "{f} differs between --threads 1 and 2");
    }
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(outs[0].join("bed.json")).unwrap()).unwrap();
    for key in [
        "packing_fraction_bulk",
        "bulk_window",
        "coordination_mean",
        "coordination_histogram",
        "iterations",
        "stop_reason",
        "particles",
        "wall_seconds",
        "seed",
        "params",
        "face_contacts_mean",
        "rattlers",
        "profile",
        "packing_fraction_deep",
    ] {
        assert!(json.get(key).is_some(), "bed.json lacks {key}");
    }
    assert_eq!(json["particles"], 60);
    assert_eq!(json["params"]["cof"], 0.3);
    let img = std::fs::read_to_string(outs[0].join("bed.img")).unwrap();
    assert!(img.starts_with("Version: 7.0\nX_Size: 24\nY_Size: 24\n"));
    let solid = img.lines().skip(5).filter(|l| *l == "1").count();
    assert_eq!(solid, 60 * 123);
}

#[test]
#[ignore = "slow: cempack pack of 400 grains in 30x30x400 to both stop rules, run by .ci/run with --ignored"]
fn pack_cli_stop_on_is_recorded_and_used() {
    let mut iterations = Vec::new();
    for stop_on in ["bulk", "deep"] {
        let dir = scratch(&format!("pack-stop-{stop_on}"));
        let o = cempack(&[
            "pack",
            "--radius",
            "3",
            "--count",
            "400",
            "--size",
            "30x30x400",
            "--cof",
            "0",
            "--seed",
            "3",
            "--window",
            "100",
            "--stop-on",
            stop_on,
            "--max-iterations",
            "3000",
            "--no-image",
            "--quiet",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("bed.json")).unwrap()).unwrap();
        assert_eq!(json["params"]["stop"]["measure"], stop_on);
        // The bed is tall enough for the real deep window (not the short-bed fall-back).
        let rule = json["deep_window"]["rule"].as_str().unwrap();
        assert!(rule.starts_with("4 d above"), "{rule}");
        assert_eq!(json["stop_reason"], "settled");
        iterations.push(json["iterations"].as_u64().unwrap());
    }
    // bed.json records the parameters the engine ran with. Here both rules fire when
    // the mean height settles, at the same iteration; the rule itself is tested on a
    // synthetic history in `engine::engine`.
    assert!(iterations.iter().all(|&i| i < 3000), "{iterations:?}");
}

#[test]
fn pack_cli_rejects_bad_input() {
    let dir = scratch("pack-bad");
    let out = dir.to_str().unwrap();
    let o = cempack(&[
        "pack", "--radius", "3", "--count", "5", "--size", "24xfoo", "--out", out,
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--size 24xfoo"), "{}", stderr(&o));
    let o = cempack(&[
        "pack",
        "--radius",
        "9",
        "--count",
        "5",
        "--size",
        "20x20x100",
        "--out",
        out,
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("too narrow"), "{}", stderr(&o));
    let o = cempack(&["pack", "--psd", "cement140", "--count", "5", "--out", out]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--bed-height"), "{}", stderr(&o));
    assert!(!dir.join("bed.json").exists());
}

#[test]
fn pack_dry_run_estimates_and_writes_nothing() {
    let out = crate::common::scratch("pack-dry").join("bed");
    let o = crate::common::cempack(&[
        "pack",
        "--radius",
        "9",
        "--count",
        "6000",
        "--size",
        "400x400x2300",
        "--out",
        out.to_str().unwrap(),
        "--dry-run",
    ]);
    assert!(o.status.success(), "{}", crate::common::stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("6000 grains (18426000 solid voxels)"),
        "{text}"
    );
    assert!(
        text.contains("estimated peak memory") && text.contains("time at most"),
        "{text}"
    );
    assert!(!out.exists());
}

/// `--box` is the former name of `pack --size`: it still works, gives the same bed,
/// and the binary says the flag is renamed.
#[test]
fn the_former_flag_box_still_works_and_warns() {
    let mut beds = Vec::new();
    for flag in ["--size", "--box"] {
        let dir = scratch(&format!("pack-renamed{flag}"));
        let o = cempack(&[
            "pack",
            "--radius",
            "3",
            "--count",
            "20",
            flag,
            "20x20x40",
            "--max-iterations",
            "200",
            "--no-image",
            "--quiet",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let warned = stderr(&o).contains("warning: --box is now --size");
        assert_eq!(warned, flag == "--box", "{}", stderr(&o));
        beds.push(std::fs::read(dir.join("bed.particles.csv")).unwrap());
    }
    assert_eq!(beds[0], beds[1]);
}
