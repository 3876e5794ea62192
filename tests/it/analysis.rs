//! Analyses on images with known answers: porosity profile and wall effect, REV
//! (Eq. 9), coordination by the Moore and face rules.

use crate::common::{cempack, scratch, stderr};
use cempack::analysis::{coordination, profile, rev};
use cempack::{Lattice, ParticleImage, PhaseImage};
use rand::Rng as _;

#[test]
fn wall_layer_thickness_is_found() {
    // 40 slices along z: porosity 1.0, 0.8, 0.6 in the first three, 0.4 elsewhere; at
    // the top a 2-slice loose layer.
    let l = Lattice::walled_z([20, 20, 40], 0.5);
    let mut img = PhaseImage::pore(l);
    let mut rng = cempack::rng::seeded(3);
    for i in 0..l.len() {
        let z = l.coords(i)[2];
        let p = match z {
            0 => 1.0,
            1 => 0.8,
            2 => 0.6,
            38 | 39 => 0.9,
            _ => 0.4,
        };
        if rng.random::<f64>() >= p {
            img.voxels[i] = 1;
        }
    }
    let prof = profile::porosity_profile(&img, 2);
    assert_eq!(prof[0], 1.0);
    let w = profile::wall_effect(&prof, 2, 0.05, 1, 0.5);
    assert!((w.bulk_porosity - 0.4).abs() < 0.02, "{}", w.bulk_porosity);
    assert_eq!(w.thickness_low, Some(3));
    assert_eq!(w.thickness_high, Some(2));
}

#[test]
fn rev_shrinks_chi2_with_size() {
    let l = Lattice::periodic([60, 60, 60], 1.0);
    let mut img = PhaseImage::pore(l);
    let mut rng = cempack::rng::seeded(11);
    for v in img.voxels.iter_mut() {
        if rng.random::<bool>() {
            *v = 1;
        }
    }
    let r = rev::rev(
        &img,
        &[5, 10, 20, 30, 60],
        [[0, 60]; 3],
        rev::PAPER_CRITERION,
    );
    assert_eq!(r.rows.len(), 5);
    assert!(r.rows[0].chi2 > r.rows[3].chi2);
    // Binomial statistics: chi^2 ~ 8 p(1-p) / (L^3 p) = 4 / L^3 for p = 1/2.
    assert!(r.rows[1].chi2 > rev::PAPER_CRITERION, "{:?}", r.rows[1]);
    assert!(r.rows[4].chi2 < 1e-20); // the 8 "sub-samples" of the whole box are the same
    let size = r.rev_size.unwrap();
    assert!((20..=30).contains(&size), "REV {size}");
}

#[test]
fn coordination_of_a_cubic_lattice_of_cubes() {
    // 2x2x2 cubes tiling a periodic 8^3 box: 6 face neighbours, 26 in the Moore shell.
    let l = Lattice::periodic([8, 8, 8], 1.0);
    let mut p = ParticleImage::empty(l);
    for i in 0..l.len() {
        let [x, y, z] = l.coords(i);
        p.ids[i] = 2 + ((x / 2) * 16 + (y / 2) * 4 + z / 2) as u32;
    }
    let c = coordination::coordination(&p, 1);
    assert_eq!(c.particles, 64);
    assert_eq!(c.mean_face, 6.0);
    assert_eq!(c.mean_moore, 26.0);
    assert_eq!(c.rattlers, 0);
    // With walls in z, the bottom and top layers lose their neighbours across the wall.
    p.lattice = Lattice::walled_z(l.dims, 1.0);
    let w = coordination::coordination(&p, 1);
    assert_eq!(w.histogram_face.get(&5), Some(&32));
}

#[test]
fn analyze_command_writes_json_and_csv() {
    let dir = scratch("analyze-all");
    let d = dir.to_str().unwrap();
    let o = cempack(&[
        "generate",
        "--method",
        "rsa",
        "--size",
        "40",
        "--max-diameter-um",
        "30",
        "--out",
        d,
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let img = dir.join("microstructure.img");
    let pimg = dir.join("microstructure.pimg");
    let csv = dir.join("csv");
    let o = cempack(&[
        "analyze",
        img.to_str().unwrap(),
        "--pimg",
        pimg.to_str().unwrap(),
        "--rev",
        "--itz",
        "z",
        "--coordination",
        "--json",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["porosity_profile"].as_array().unwrap().len(), 3);
    assert_eq!(r["rev"]["rows"].as_array().unwrap().len(), 4);
    assert!(
        r["coordination"]["mean_moore"].as_f64().unwrap()
            >= r["coordination"]["mean_face"].as_f64().unwrap()
    );
    for f in ["profile.csv", "rev.csv", "coordination.csv"] {
        assert!(csv.join(f).exists(), "{f}");
    }
    let prof = std::fs::read_to_string(csv.join("profile.csv")).unwrap();
    assert_eq!(prof.lines().count(), 1 + 3 * 40);
    let o = cempack(&["analyze", img.to_str().unwrap(), "--coordination"]);
    assert!(!o.status.success());
}

#[test]
fn every_image_command_has_a_dry_run() {
    let img = crate::common::fixture("tiny_v7.img");
    let i = img.to_str().unwrap();
    let out = scratch("dry-runs").join("never.vti");
    for args in [
        vec!["convert", i, out.to_str().unwrap(), "--dry-run"],
        vec!["distribute", i, "--clinker", "cement140", "--dry-run"],
        vec!["render", i, "--dry-run"],
        vec!["analyze", i, "--dry-run"],
    ] {
        let o = cempack(&args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            text.contains("2x2x2 voxels") && text.contains("estimated peak memory"),
            "{args:?}: {text}"
        );
    }
    assert!(!out.exists());
}
