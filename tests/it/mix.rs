//! The mix a job carries: the built-in cements' clinker phases and calcium sulfates by
//! default, the flags that turn them off, and the w/c of an image with clinker phases.

use crate::common::{cempack, fixture, scratch, stderr};
use cempack::io::vcctl;
use std::path::Path;

/// cempack's densities, written out here so the w/c below is recomputed from the image
/// independently of the library (formats/phases.md).
fn rho(id: usize) -> f64 {
    match id {
        1 => 3.15,
        2 => 3.28,
        3 => 3.03,
        4 => 3.73,
        5 => 2.66,
        6 => 2.68,
        7 => 2.32,
        8 => 2.74,
        9 => 2.61,
        other => panic!("unexpected phase {other} in the image"),
    }
}

/// CEMHYD3D 3.0's specific gravities (disrealnew's specgrav), for the same phases.
fn sg_cemhyd3d(id: usize) -> f64 {
    match id {
        1 => 3.21,
        2 => 3.28,
        3 => 3.038,
        4 => 3.73,
        7 => 2.32,
        8 => 2.74,
        9 => 2.61,
        other => rho(other),
    }
}

fn wc_of(counts: &[u64; 256], rho: impl Fn(usize) -> f64) -> f64 {
    let mass: f64 = (1..256)
        .filter(|&i| counts[i] > 0)
        .map(|i| counts[i] as f64 * rho(i))
        .sum();
    counts[0] as f64 / mass
}

fn run(dir: &Path, args: &[&str]) -> (serde_json::Value, [u64; 256]) {
    let mut a = vec!["generate", "--out", dir.to_str().unwrap(), "--quiet"];
    a.extend_from_slice(args);
    let o = cempack(&a);
    assert!(o.status.success(), "cempack {a:?}: {}", stderr(&o));
    let s =
        serde_json::from_slice(&std::fs::read(dir.join("microstructure.json")).unwrap()).unwrap();
    let (_, img) = vcctl::read_img_file(&dir.join("microstructure.img"), None).unwrap();
    (s, img.counts())
}

/// One row of fixtures/cements.csv (a copy of the shared VCCTL database export).
struct CsvCement {
    name: String,
    sulfates: [(usize, f64); 3],
}

fn cements_csv() -> Vec<CsvCement> {
    let text = std::fs::read_to_string(fixture("cements.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |name: &str| f[col(name)].parse::<f64>().unwrap();
            CsvCement {
                name: f[col("cement")].to_string(),
                sulfates: [
                    (7, num("gypsum_mass")),
                    (8, num("hemihydrate_mass")),
                    (9, num("anhydrite_mass")),
                ],
            }
        })
        .collect()
}

/// Volume fractions of a `.pfc` file (first column).
fn pfc(name: &str) -> Vec<f64> {
    std::fs::read_to_string(fixture(&format!("{name}.pfc")))
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split_whitespace().next().unwrap().parse().unwrap())
        .collect()
}

/// The mass fractions of the cement a built-in cement should hold: the sulfates as in
/// cements.csv, the clinker the rest, split by the `.pfc` volume fractions.
fn expected_cement(c: &CsvCement) -> Vec<(usize, f64)> {
    let v = pfc(&c.name);
    let total: f64 = v.iter().sum();
    let clinker_mass: f64 = v.iter().enumerate().map(|(i, f)| f * rho(i + 1)).sum();
    let sulf: f64 = c.sulfates.iter().map(|s| s.1).sum();
    let mut out: Vec<(usize, f64)> = v
        .iter()
        .enumerate()
        .filter(|(_, &f)| f > 0.0)
        .map(|(i, f)| (i + 1, (1.0 - sulf) * f * rho(i + 1) / clinker_mass))
        .collect();
    assert!((total - 1.0).abs() < 0.02);
    out.extend(c.sulfates.iter().copied().filter(|s| s.1 > 0.0));
    out
}

/// Mass fractions of the cement (phases 1 to 9) counted from an image.
fn cement_mass_fractions(counts: &[u64; 256]) -> Vec<(usize, f64)> {
    let mass: f64 = (1..=9).map(|i| counts[i] as f64 * rho(i)).sum();
    (1..=9)
        .filter(|&i| counts[i] > 0)
        .map(|i| (i, counts[i] as f64 * rho(i) / mass))
        .collect()
}

/// The phases of the cement in an image are those of `want`, in its mass proportions
/// within `tol`.
fn assert_cement(counts: &[u64; 256], want: &[(usize, f64)], tol: f64, what: &str) {
    let got = cement_mass_fractions(counts);
    let ids = |v: &[(usize, f64)]| v.iter().map(|e| e.0).collect::<Vec<_>>();
    assert_eq!(ids(&got), ids(want), "{what}: phases in the image");
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g.1 - w.1).abs() <= tol,
            "{what}: phase {} mass fraction {} vs {}",
            g.0,
            g.1,
            w.1
        );
    }
}

#[test]
fn the_builtin_cement_table_is_the_database_export() {
    let csv = cements_csv();
    assert_eq!(csv.len(), cempack::cement::BUILTIN.len());
    for (row, c) in csv.iter().zip(cempack::cement::BUILTIN) {
        assert_eq!(row.name, c.name);
        for (a, b) in row.sulfates.iter().zip(&c.sulfates) {
            assert_eq!((a.0 as u8, a.1), *b, "{}", c.name);
        }
    }
}

/// The default job, only smaller (80^3 holds cement140's coarsest grain without folding)
/// and placed by RSA (the method does not matter here: the phases come from the plan and
/// the clinker split, which every method shares).
///
/// Tolerance: every phase's voxel count is planned exactly (sulfates: the rounded
/// target; clinker phases: each split rounds its side to the nearest voxel), so the
/// counted mass fractions can miss the database's only by the rounding of a few voxels
/// in the ~220,000 of the cement: 1e-5. The test allows 1e-4.
#[test]
fn the_default_job_holds_the_cements_clinker_phases_and_sulfates() {
    let dir = scratch("mix-default");
    let (s, counts) = run(&dir, &["--size", "80", "--method", "rsa"]);
    let c140 = cements_csv()
        .into_iter()
        .find(|c| c.name == "cement140")
        .unwrap();
    let want = expected_cement(&c140);
    assert_eq!(
        want.iter().map(|w| w.0).collect::<Vec<_>>(),
        [1, 2, 3, 4, 7, 8, 9],
        "C3S, C2S, C3A, C4AF, gypsum, hemihydrate, anhydrite"
    );
    assert_cement(&counts, &want, 1e-4, "default job");
    // The summary lists them with the same numbers.
    assert_eq!(s["cement"]["name"], "cement140");
    assert_eq!(s["cement"]["clinker"], "default (cement140)");
    assert_eq!(s["cement"]["sulfates"], "default (cement140)");
    let rows = s["cement"]["phases"].as_array().unwrap();
    assert_eq!(rows.len(), want.len());
    for (r, (id, m)) in rows.iter().zip(&want) {
        assert_eq!(r["id"].as_u64().unwrap() as usize, *id);
        assert_eq!(r["voxels"].as_u64().unwrap(), counts[*id]);
        assert!((r["target_mass_fraction"].as_f64().unwrap() - m).abs() < 1e-9);
        assert!((r["mass_fraction"].as_f64().unwrap() - m).abs() <= 1e-4);
    }
    // And the w/c is the default's.
    assert!((wc_of(&counts, rho) - 0.40).abs() < 0.002);
}

#[test]
fn each_builtin_cement_carries_its_own_phases() {
    for c in cements_csv().iter().filter(|c| c.name != "cement140") {
        let dir = scratch(&format!("mix-{}", c.name));
        let (s, counts) = run(
            &dir,
            &[
                "--psd",
                &c.name,
                "--size",
                "40",
                "--max-diameter-um",
                "30",
                "--method",
                "rsa",
            ],
        );
        // 40^3 holds ~28,000 cement voxels: a few voxels of rounding are 2e-4.
        assert_cement(&counts, &expected_cement(c), 5e-4, &c.name);
        // Their correlation functions are cement140's, and the summary says so.
        let w = s["warnings"].as_array().unwrap();
        assert!(
            w.iter().any(|w| w
                .as_str()
                .unwrap()
                .contains("cement140's correlation functions")),
            "{w:?}"
        );
        assert_eq!(s["clinker"]["correlations_borrowed_from"], "cement140");
        assert!((wc_of(&counts, rho) - 0.40).abs() < 0.002);
    }
}

#[test]
fn flags_and_config_keys_turn_the_defaults_off() {
    let small = ["--size", "30", "--max-diameter-um", "20", "--method", "rsa"];
    let case = |name: &str, extra: &[&str]| {
        let mut a: Vec<&str> = small.to_vec();
        a.extend_from_slice(extra);
        run(&scratch(&format!("mix-{name}")), &a)
    };
    let present = |c: &[u64; 256]| (1..256).filter(|&i| c[i] > 0).collect::<Vec<_>>();
    let (s, c) = case("none", &["--no-clinker", "--no-sulfates"]);
    assert_eq!(present(&c), [1]);
    assert_eq!(
        (
            s["cement"]["clinker"].as_str(),
            s["cement"]["sulfates"].as_str()
        ),
        (Some("none"), Some("none"))
    );
    assert!(s.get("clinker").is_none());
    let (_, c) = case("no-sulfates", &["--no-sulfates"]);
    assert_eq!(present(&c), [1, 2, 3, 4]);
    let (_, c) = case("no-clinker", &["--no-clinker"]);
    assert_eq!(present(&c), [1, 7, 8, 9]);
    // A --phase of a calcium sulfate replaces the default sulfates.
    let (s, c) = case("phase", &["--no-clinker", "--phase", "gypsum:0.05"]);
    assert_eq!(present(&c), [1, 7]);
    assert_eq!(s["cement"]["sulfates"], "--phase");
    // Another cement's clinker on this PSD.
    let (s, _) = case("other", &["--no-sulfates", "--clinker", "cement141"]);
    assert_eq!(s["cement"]["clinker"], "--clinker cement141");
    assert_eq!(s["clinker"]["cement"], "cement141");
    // A PSD model is no built-in cement: nothing is added.
    let (s, c) = run(
        &scratch("mix-model"),
        &[
            "--size",
            "20",
            "--method",
            "rsa",
            "--psd-model",
            "mono",
            "--diameter-um",
            "5",
            "--wc",
            "0.6",
        ],
    );
    assert_eq!(present(&c), [1]);
    assert!(s["cement"]["name"].is_null());
    // The same keys in a TOML and a JSON config.
    let dir = scratch("mix-config");
    let toml = dir.join("job.toml");
    std::fs::write(
        &toml,
        "size = 30\nmax-diameter-um = 20\nmethod = \"rsa\"\nno-clinker = true\nno-sulfates = true\n",
    )
    .unwrap();
    let (_, c) = run(&dir.join("t"), &["--config", toml.to_str().unwrap()]);
    assert_eq!(present(&c), [1]);
    let json = dir.join("job.json");
    std::fs::write(
        &json,
        r#"{"size": 30, "max-diameter-um": 20, "method": "rsa", "no-sulfates": true}"#,
    )
    .unwrap();
    let (_, c) = run(&dir.join("j"), &["--config", json.to_str().unwrap()]);
    assert_eq!(present(&c), [1, 2, 3, 4]);
    // --no-clinker with --clinker is refused, on the command line and in a config.
    let o = cempack(&[
        "generate",
        "--dry-run",
        "--no-clinker",
        "--clinker",
        "cement140",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "no-clinker = true\nclinker = \"cement140\"\n").unwrap();
    let o = cempack(&["generate", "--dry-run", "--config", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no-clinker"), "{}", stderr(&o));
}

/// With clinker phases the plan uses their densities: the w/c recomputed from the
/// written image (cempack's densities) is within 0.002 of the target at every w/c, and
/// the summary's CEMHYD3D w/c is the image's with disrealnew's specific gravities.
#[test]
fn clinker_pastes_hit_the_target_wc_in_the_image() {
    for (cement, wc) in [
        ("cement140", "0.25"),
        ("cement140", "0.30"),
        ("cement140", "0.40"),
        ("cement140", "0.50"),
        ("cement140", "0.60"),
        ("cement152", "0.45"),
    ] {
        for sulfates in [true, false] {
            let name = format!("mix-wc-{cement}-{wc}-{sulfates}");
            let mut a = vec![
                "--psd",
                cement,
                "--clinker",
                cement,
                "--wc",
                wc,
                "--size",
                "40",
                "--max-diameter-um",
                "30",
                "--method",
                "rsa",
                "--seed",
                "7",
            ];
            if !sulfates {
                a.push("--no-sulfates");
            }
            let (s, counts) = run(&scratch(&name), &a);
            let w: f64 = wc.parse().unwrap();
            let image = wc_of(&counts, rho);
            let summary = s["wc_ratio"].as_f64().unwrap();
            assert!((image - w).abs() < 0.002, "{name}: image w/c {image}");
            assert!(
                (summary - image).abs() < 1e-12,
                "{name}: summary {summary} vs {image}"
            );
            let cemhyd = s["wc_ratio_cemhyd3d"].as_f64().unwrap();
            assert!(
                (cemhyd - wc_of(&counts, sg_cemhyd3d)).abs() < 1e-12,
                "{name}"
            );
        }
    }
}
