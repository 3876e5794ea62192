//! `generate --method pack` in the periodic cell: every planned grain whole and wrapped,
//! every phase's voxels as planned, the same files for any thread count.

use crate::common::{cempack, scratch, stderr};
use serde_json::Value;
use std::collections::HashMap;
use std::path::Path;

fn generate(out: &Path, extra: &[&str]) -> Value {
    let mut args = vec!["generate", "--out", out.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    let o = cempack(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&std::fs::read(out.join("microstructure.json")).unwrap()).unwrap()
}

/// Planned voxels per phase id: the classes' counts times their voxels.
fn planned(s: &Value) -> HashMap<u64, u64> {
    let mut out = HashMap::new();
    for p in s["psd"].as_array().unwrap() {
        let v: u64 = p["classes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["count"].as_u64().unwrap() * c["voxels_each"].as_u64().unwrap())
            .sum();
        *out.entry(p["id"].as_u64().unwrap()).or_default() += v;
    }
    out
}

/// A mix with calcium sulfates, fly ash and the clinker phases: the packed image holds
/// every phase's planned voxels exactly (the clinker phases share the cement's), every
/// particle has all its voxels (none cut at a face), and the summary says the box is
/// periodic in z.
#[test]
fn a_cell_paste_holds_every_planned_phase_and_grain() {
    let out = scratch("cell-phases");
    let s = generate(
        &out,
        &[
            "--size",
            "60",
            "--max-diameter-um",
            "30",
            "--method",
            "pack",
            "--cof",
            "0.3",
            "--phase",
            "gypsum:0.03",
            "--phase",
            "hemihydrate:0.03",
            "--phase",
            "anhydrite:0.01",
            "--phase",
            "flyash:0.10",
            "--clinker",
            "cement140",
        ],
    );
    let p = &s["packing"];
    assert_eq!(p["protocol"], "cell");
    assert_eq!(p["z_periodic"], true);
    assert_eq!(p["cell"]["stop"], "target");
    assert!(
        !s["warnings"].to_string().contains("z is not periodic"),
        "{}",
        s["warnings"]
    );
    let (_, img) =
        cempack::io::vcctl::read_img_file(&out.join("microstructure.img"), None).unwrap();
    let (_, pimg) =
        cempack::io::vcctl::read_pimg_file(&out.join("microstructure.pimg"), None).unwrap();
    let counts = img.counts();
    let plan = planned(&s);
    let cement: u64 = [1u8, 2, 3, 4].iter().map(|&k| counts[k as usize]).sum();
    for (&id, &want) in &plan {
        let got = if id == 1 { cement } else { counts[id as usize] };
        assert_eq!(got, want, "phase {id}: {got} voxels, planned {want}");
    }
    assert!(
        counts[2] > 0 && counts[3] > 0 && counts[4] > 0,
        "clinker split"
    );
    // Every particle whole: its voxels in the particle image are those listed.
    let mut voxels: HashMap<u32, u64> = HashMap::new();
    for &id in &pimg.ids {
        if id >= 2 {
            *voxels.entry(id).or_default() += 1;
        }
    }
    let csv = std::fs::read_to_string(out.join("microstructure.particles.csv")).unwrap();
    let mut crossing_z = 0;
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let id: u32 = f[0].parse().unwrap();
        let want: u64 = f[6].parse().unwrap();
        assert_eq!(voxels.get(&id).copied().unwrap_or(0), want, "particle {id}");
        let d: f64 = f[5].parse().unwrap();
        let z: f64 = f[4].parse().unwrap();
        if d >= 5.0 && (z < d / 2.0 || z > 60.0 - d / 2.0) {
            crossing_z += 1;
        }
    }
    assert!(crossing_z > 0, "no packed grain crosses the z faces");
}

/// The cell packs the same grains to the same places for any thread count.
#[test]
fn a_cell_paste_is_the_same_for_any_thread_count() {
    let a = scratch("cell-threads-1");
    let b = scratch("cell-threads-2");
    let args = [
        "--size",
        "50",
        "--max-diameter-um",
        "20",
        "--method",
        "pack",
        "--cof",
        "0.3",
        "--seed",
        "7",
    ];
    let mut one = args.to_vec();
    one.extend(["--threads", "1"]);
    let mut two = args.to_vec();
    two.extend(["--threads", "2"]);
    generate(&a, &one);
    generate(&b, &two);
    for f in ["microstructure.img", "microstructure.pimg"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
}

/// A given cof that jams the cell before it reaches the box is an error that states the
/// packed fraction it reached and the tolerance.
#[test]
fn a_fixed_cof_that_jams_the_cell_says_how_far_it_got() {
    let out = scratch("cell-jam");
    let o = cempack(&[
        "generate",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--size",
        "60",
        "--max-diameter-um",
        "30",
        "--wc",
        "0.3",
        "--method",
        "pack",
        "--cof",
        "5",
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("jammed the cell at packed fraction") && e.contains("tolerance"),
        "{e}"
    );
}
