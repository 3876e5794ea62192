//! Clinker phase distribution: readers, the distribution itself, analysis, CLI.

use crate::common::{cempack, fixture, scratch, stderr};
use crate::spheres::{cement140_classes, sphere_paste};
use cempack::analysis::{correlation, surface};
use cempack::clinker::{distribute, distribute_with_particles, ClinkerData, ClinkerReport};
use cempack::io::{correlation as corr_io, pfc, vcctl};
use cempack::progress::Silent;
use cempack::{Lattice, PhaseImage};
use std::fmt::Write as _;

/// Cement volume fraction of a paste at w/c 0.40 (cement density 3.15).
fn solid_040() -> f64 {
    (1.0 / 3.15) / (1.0 / 3.15 + 0.40)
}

#[test]
fn correlation_reader_good_files() {
    let mut out = String::new();
    for name in ["cement140.sil", "cement140.c3s", "cement140.c3a"] {
        let c = corr_io::read_file(&fixture(name)).unwrap();
        let _ = writeln!(
            out,
            "{name}: resolution {} um, {} points, S(0) {}, r {}..{}, S(last) {}",
            c.resolution_um,
            c.points.len(),
            c.s0(),
            c.points[0].0,
            c.max_r_um(),
            c.points.last().unwrap().1
        );
    }
    insta::assert_snapshot!(out);
}

#[test]
fn correlation_write_read_round_trip() {
    let c = corr_io::read_file(&fixture("cement140.sil")).unwrap();
    let mut buf = Vec::new();
    corr_io::write(&mut buf, &c).unwrap();
    assert_eq!(corr_io::read(buf.as_slice()).unwrap(), c);
}

#[test]
fn pfc_reader_good_files() {
    let mut out = String::new();
    for name in ["cement140.pfc", "cement141.pfc", "cement152.pfc"] {
        let f = pfc::read_file(&fixture(name)).unwrap();
        let _ = writeln!(out, "{name}:");
        for (p, v, s) in &f.rows {
            let _ = writeln!(
                out,
                "  {:<7} volume {v:.4} surface {s:.4}",
                cempack::phase::name(*p)
            );
        }
        assert_eq!(pfc::builtin(name.trim_end_matches(".pfc")).unwrap(), f);
    }
    insta::assert_snapshot!(out);
}

#[test]
fn malformed_files_give_file_line_field() {
    let mut out = String::new();
    for name in [
        "count.sil",
        "negative.c3s",
        "above-one.c3a",
        "s0.sil",
        "order.sil",
    ] {
        let rel = format!("fixtures/malformed/{name}");
        let f = std::fs::File::open(fixture(&format!("malformed/{name}"))).unwrap();
        let e = corr_io::read(std::io::BufReader::new(f))
            .unwrap_err()
            .in_file(&rel);
        let _ = writeln!(out, "{e}");
    }
    for name in ["sum.pfc", "lines.pfc", "negative.pfc", "text.pfc"] {
        let rel = format!("fixtures/malformed/{name}");
        let f = std::fs::File::open(fixture(&format!("malformed/{name}"))).unwrap();
        let e = pfc::read(std::io::BufReader::new(f))
            .unwrap_err()
            .in_file(&rel);
        let _ = writeln!(out, "{e}");
    }
    insta::assert_snapshot!(out);
}

#[test]
fn builtin_data_needs_every_split_file() {
    let d = ClinkerData::builtin("cement140").unwrap();
    assert_eq!(d.fractions, pfc::builtin("cement140").unwrap());
    // cement141 and cement152 have their own fractions and borrow cement140's files.
    for name in ["cement141", "cement152"] {
        let d = ClinkerData::builtin(name).unwrap();
        assert_eq!(d.fractions, pfc::builtin(name).unwrap());
        assert_eq!(d.borrowed_from.as_deref(), Some("cement140"));
    }
    let e = ClinkerData::builtin("cement999").unwrap_err().to_string();
    assert!(e.contains("--correlation"), "{e}");
    // cement152 has alkali sulfates: with only cement140's files, the .alu is missing.
    let root = fixture("cement140");
    let e = ClinkerData::from_files(&fixture("cement152.pfc"), &root)
        .unwrap_err()
        .to_string();
    assert!(e.contains("aluminates") && e.contains(".alu"), "{e}");
}

fn check_acceptance(rep: &ClinkerReport, vol_tol: f64, surf_tol: f64) {
    for p in &rep.phases {
        assert!(
            (p.volume - p.target_volume).abs() <= vol_tol,
            "{} volume {} vs {}",
            p.phase,
            p.volume,
            p.target_volume
        );
        assert!(
            (p.surface - p.target_surface).abs() <= surf_tol,
            "{} surface {} vs {}",
            p.phase,
            p.surface,
            p.target_surface
        );
    }
}

#[test]
fn distribute_small_box_meets_targets_and_keeps_the_pore() {
    let (mut img, pimg) = sphere_paste(50, solid_040(), &cement140_classes(20), 11);
    assert!((img.solid_fraction() - solid_040()).abs() < 0.01);
    let before = img.clone();
    let data = ClinkerData::builtin("cement140").unwrap();
    let rep = distribute_with_particles(&mut img, &pimg, &data, 5, &Silent).unwrap();
    assert!(rep.fine_voxels > 0);
    // Volumes to a voxel or two, surfaces within 0.02 as at full size.
    check_acceptance(&rep, 0.001, 0.02);
    for s in &rep.splits {
        assert!(
            s.surface_met,
            "{} surface {} vs {}",
            s.name, s.surface, s.target_surface
        );
    }
    // S(r) of the silicates, looser than the 100^3 acceptance (0.02): a 50^3 box
    // holds few large grains.
    let sil = &rep.splits[0];
    assert_eq!(sil.name, "silicates");
    assert!(
        sil.max_raw_error_10um <= 0.04,
        "raw S(r) error {}",
        sil.max_raw_error_10um
    );
    assert!(sil.rms_error <= 0.06, "normalised rms {}", sil.rms_error);
    // Only cement voxels changed, and only to clinker phases; every clinker voxel is
    // still in a particle.
    for i in 0..img.voxels.len() {
        if before.voxels[i] != 1 {
            assert_eq!(img.voxels[i], before.voxels[i]);
        } else {
            assert!((1..=4).contains(&img.voxels[i]));
            assert_ne!(pimg.ids[i], 0);
        }
    }
    // The report's numbers are what the analysis functions measure.
    let counts = img.counts();
    let clinker: u64 = (1..=6).map(|p| counts[p]).sum();
    assert_eq!(clinker, rep.clinker_voxels);
    let sf = surface::surface_fractions(&img, &[1, 2, 3, 4]);
    for (k, (p, f)) in sf.iter().enumerate() {
        assert_eq!(*p, rep.phases[k].id);
        assert!((f - rep.phases[k].surface).abs() < 1e-12);
    }
}

#[test]
fn fines_get_exact_proportions() {
    let (mut img, pimg) = sphere_paste(40, solid_040(), &cement140_classes(15), 3);
    let mut size = std::collections::HashMap::<u32, u32>::new();
    for &id in &pimg.ids {
        *size.entry(id).or_default() += 1;
    }
    let fines: Vec<usize> = (0..img.voxels.len())
        .filter(|&i| pimg.ids[i] != 0 && size[&pimg.ids[i]] == 1)
        .collect();
    let data = ClinkerData::builtin("cement140").unwrap();
    let rep = distribute_with_particles(&mut img, &pimg, &data, 9, &Silent).unwrap();
    assert_eq!(rep.fine_voxels as usize, fines.len());
    let n = fines.len() as f64;
    for (p, v, _) in &data.fractions.rows {
        let c = fines.iter().filter(|&&i| img.voxels[i] == *p).count() as f64;
        assert!(
            (c - v * n).abs() <= 1.0,
            "{p}: {c} of {n} fines, target {}",
            v * n
        );
    }
}

#[test]
fn distribute_is_deterministic_for_a_seed() {
    let (img0, _) = sphere_paste(32, solid_040(), &cement140_classes(12), 2);
    let data = ClinkerData::builtin("cement140").unwrap();
    let mut a = img0.clone();
    let mut b = img0.clone();
    let mut c = img0.clone();
    let ra = distribute(&mut a, &data, 42, &Silent).unwrap();
    let rb = distribute(&mut b, &data, 42, &Silent).unwrap();
    distribute(&mut c, &data, 43, &Silent).unwrap();
    assert_eq!(a, b);
    assert_eq!(ra, rb);
    assert_ne!(a, c);
}

#[test]
fn distribute_refuses_images_already_distributed_or_without_cement() {
    let data = ClinkerData::builtin("cement140").unwrap();
    let mut img = PhaseImage::pore(Lattice::periodic([8, 8, 8], 1.0));
    let e = distribute(&mut img, &data, 1, &Silent)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no cement"), "{e}");
    img.voxels[0] = 1;
    img.voxels[1] = 2;
    let e = distribute(&mut img, &data, 1, &Silent)
        .unwrap_err()
        .to_string();
    assert!(e.contains("C2S"), "{e}");
}

#[test]
fn two_point_of_a_slab_is_exact() {
    // A slab of 4 voxels normal to x in a periodic box of 8: an offset with a unit x
    // step gives S = 3/8, one without gives 1/2. The r = 1 shell holds the 6 face
    // offsets and the 12 edge offsets (length sqrt 2 rounds to 1): 10 with an x step.
    let mut img = PhaseImage::pore(Lattice::periodic([8, 8, 8], 1.0));
    for i in 0..img.voxels.len() {
        if img.lattice.coords(i)[0] % 8 < 4 {
            img.voxels[i] = 3;
        }
    }
    let t = correlation::two_point(&img, &[3], 4);
    assert!((t.s[0] - 0.5).abs() < 1e-12);
    assert!((t.s[1] - (10.0 * 0.375 + 8.0 * 0.5) / 18.0).abs() < 1e-12);
    let n = t.normalised();
    assert!((n[0] - 1.0).abs() < 1e-12);
    // Surface: each slab has two faces per (y, z) column, 8*8 columns * 2 faces.
    let f = surface::phase_faces(&img);
    assert_eq!(f[3], 2 * 64);
}

#[test]
fn cli_distribute_round_trips_through_the_img_reader() {
    let dir = scratch("cli_distribute");
    let (img, pimg) = sphere_paste(30, solid_040(), &cement140_classes(12), 4);
    let ip = dir.join("paste.img");
    let pp = dir.join("paste.pimg");
    cempack::io::atomic::write_file(&ip, |w| vcctl::write_img(w, &img, Default::default()))
        .unwrap();
    cempack::io::atomic::write_file(&pp, |w| vcctl::write_pimg(w, &pimg, Default::default()))
        .unwrap();
    let out = dir.join("out/paste-c.img");
    let o = cempack(&[
        "distribute",
        ip.to_str().unwrap(),
        "--clinker",
        "cement140",
        "--pimg",
        pp.to_str().unwrap(),
        "--seed",
        "3",
        "--plots",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, back) = vcctl::read_img_file(&out, None).unwrap();
    assert_eq!(back.lattice.dims, img.lattice.dims);
    let counts = back.counts();
    assert!((1..=4).all(|p| counts[p] > 0));
    for i in 0..img.voxels.len() {
        assert_eq!(back.voxels[i] == 0, img.voxels[i] == 0);
        if back.voxels[i] != 0 {
            assert_ne!(pimg.ids[i], 0, "clinker voxel {i} outside every particle");
        }
    }
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("out/paste-c.clinker.json")).unwrap())
            .unwrap();
    assert_eq!(json["clinker"]["phases"].as_array().unwrap().len(), 4);
    assert_eq!(json["clinker"]["splits"][0]["name"], "silicates");
    let svg = std::fs::read_to_string(dir.join("out/paste-c-sr-silicates.svg")).unwrap();
    assert!(svg.contains("silicates split"));
    // The same command again gives the same bytes (--force: the outputs exist).
    let first = std::fs::read(&out).unwrap();
    let o = cempack(&[
        "distribute",
        ip.to_str().unwrap(),
        "--clinker",
        "cement140",
        "--pimg",
        pp.to_str().unwrap(),
        "--seed",
        "3",
        "--quiet",
        "--force",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    assert_eq!(std::fs::read(&out).unwrap(), first);
}

#[test]
fn cli_distribute_bad_pfc_names_file_and_field_and_writes_nothing() {
    let dir = scratch("cli_distribute_bad");
    let mut img = PhaseImage::pore(Lattice::periodic([6, 6, 6], 1.0));
    img.voxels[0] = 1;
    let ip = dir.join("a.img");
    cempack::io::atomic::write_file(&ip, |w| vcctl::write_img(w, &img, Default::default()))
        .unwrap();
    let bad = fixture("malformed/sum.pfc");
    let root = fixture("cement140");
    let out = dir.join("b.img");
    let o = cempack(&[
        "distribute",
        ip.to_str().unwrap(),
        "--pfc",
        bad.to_str().unwrap(),
        "--correlation",
        root.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("sum.pfc") && e.contains("volume"), "{e}");
    assert!(!out.exists());
    let names: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert_eq!(names.len(), 1, "only the input is there");
}

#[test]
#[ignore = "slow: the acceptance box, 100^3 of cement140 spheres, run by .ci/run with --ignored"]
fn distribute_full_size_cement140_at_wc_040() {
    // The acceptance box: 100^3 at w/c 0.40, cement140 PSD spheres (up to 40 um).
    let (mut img, pimg) = sphere_paste(100, solid_040(), &cement140_classes(40), 1);
    let data = ClinkerData::builtin("cement140").unwrap();
    let rep = distribute_with_particles(&mut img, &pimg, &data, 1, &Silent).unwrap();
    check_acceptance(&rep, 0.005, 0.02);
    let sil = &rep.splits[0];
    // Raw S(r) (what the file holds) within 0.02 for r <= 10 um.
    assert!(
        sil.max_raw_error_10um <= 0.02,
        "raw {}",
        sil.max_raw_error_10um
    );
    // Normalised S(r): within 0.02 from 5 um to 10 um; below 5 um the cement's own
    // surface (one-voxel fines, digitised spheres) caps what any field can reach
    // (reports/clinker-bench.md), so only a loose bound there.
    for (k, &r) in sil.r_um.iter().enumerate() {
        let e = (sil.measured_s[k] - sil.target_s[k]).abs();
        if (5.0..=10.0).contains(&r) {
            assert!(
                e <= 0.02,
                "r = {r}: {} vs {}",
                sil.measured_s[k],
                sil.target_s[k]
            );
        } else if r < 5.0 {
            assert!(
                e <= 0.1,
                "r = {r}: {} vs {}",
                sil.measured_s[k],
                sil.target_s[k]
            );
        }
    }
}

#[test]
fn alkali_sulfate_splits_and_c4f_alternative() {
    let data = ClinkerData::from_files(&fixture("cement152.pfc"), &fixture("alkali/c152")).unwrap();
    let (mut img, pimg) = sphere_paste(40, solid_040(), &cement140_classes(16), 8);
    let before = img.clone();
    let rep = distribute_with_particles(&mut img, &pimg, &data, 2, &Silent).unwrap();
    let names: Vec<&str> = rep.splits.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["silicates", "c3s", "aluminates", "k2so4", "c3a"]);
    let files: Vec<&str> = rep.splits.iter().map(|s| s.file.as_str()).collect();
    assert_eq!(files, ["sil", "c3s", "alu", "k2o", "c4f"]);
    // .c4f measures C4AF: the c3a split's measured side is C4AF.
    assert_eq!(rep.splits[4].measured, ["C4AF"]);
    assert_eq!(rep.phases.len(), 6);
    check_acceptance(&rep, 0.001, 0.02);
    let counts = img.counts();
    assert!(
        counts[5] > 0 && counts[6] > 0,
        "both alkali sulfates placed"
    );
    for i in 0..img.voxels.len() {
        if before.voxels[i] != 1 {
            assert_eq!(img.voxels[i], before.voxels[i]);
        }
    }
}
