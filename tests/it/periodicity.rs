//! The packed paste is periodic on every axis without a seam (issue 23): grains cross the
//! wrap planes as any other plane, every grain is whole, every phase has its planned
//! voxels. Statistics of `cempack::analysis::periodicity` on images written by `generate`.

use crate::common::{cempack, scratch, stderr};
use cempack::analysis::periodicity::{seam, wrap_ratio};
use cempack::grain::{Digitisation, Grain};
use serde_json::Value;
use std::path::Path;

fn read(out: &Path) -> (cempack::PhaseImage, cempack::ParticleImage, Value) {
    let (_, img) =
        cempack::io::vcctl::read_img_file(&out.join("microstructure.img"), None).unwrap();
    let (_, pimg) =
        cempack::io::vcctl::read_pimg_file(&out.join("microstructure.pimg"), None).unwrap();
    let s =
        serde_json::from_slice(&std::fs::read(out.join("microstructure.json")).unwrap()).unwrap();
    (img, pimg, s)
}

#[test]
fn a_packed_cell_paste_wraps_on_every_axis_with_whole_grains_and_exact_phases() {
    let out = scratch("periodicity-cell");
    let o = cempack(&[
        "generate",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--size",
        "60",
        "--max-diameter-um",
        "20",
        "--phase",
        "gypsum:0.05",
        "--method",
        "pack",
        "--cof",
        "0.3",
        "--seed",
        "4",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (img, pimg, s) = read(&out);
    assert_eq!(s["packing"]["protocol"], "cell", "{}", s["packing"]);
    assert_eq!(s["packing"]["z_periodic"], true);

    // Grains cross the wrap planes: about 1 on every axis (0 for a box cut from a bed).
    for axis in 0..3 {
        let w = wrap_ratio(&pimg, axis);
        assert!(w > 0.5, "axis {axis}: wrap ratio {w}");
        // 60^3 scatters; only a gross band would pass 0.1 here.
        let sm = seam(&img, axis, 10);
        assert!(sm.abs() < 0.1, "axis {axis}: seam {sm}");
    }

    // Every phase has its planned voxels; the cement (phase 1) is split into the
    // built-in cement's clinker phases after packing, so they hold its planned total.
    let counts = img.counts();
    let clinker: Vec<usize> = s["clinker"]["phases"]
        .as_array()
        .expect("the default job carries clinker phases")
        .iter()
        .map(|p| p["id"].as_u64().unwrap() as usize)
        .collect();
    assert!(clinker.len() >= 4, "{}", s["clinker"]);
    let mut planned = 0;
    for ph in s["phases"].as_array().unwrap() {
        if let Some(t) = ph["target_voxels"].as_u64() {
            let id = ph["id"].as_u64().unwrap() as usize;
            let have: u64 = if id == 1 {
                clinker.iter().map(|&k| counts[k]).sum()
            } else {
                counts[id]
            };
            assert_eq!(have, t, "phase {}", ph["name"]);
            planned += 1;
        }
    }
    assert!(
        planned >= 2,
        "cement and gypsum are planned: {}",
        s["phases"]
    );

    // Every grain is whole: its id on exactly the voxels of its digitised sphere, wrapped.
    let rule = Digitisation::parse(s["config"]["digitisation"].as_str().unwrap()).unwrap();
    let particles = cempack::io::particles::read(std::io::BufReader::new(
        std::fs::File::open(out.join("microstructure.particles.csv")).unwrap(),
    ))
    .unwrap();
    let mut count = vec![0u32; pimg.max_id() as usize + 1];
    for &id in &pimg.ids {
        count[id as usize] += 1;
    }
    let l = pimg.lattice;
    let mut wrapped = 0;
    for p in particles.iter().filter(|p| p.diameter > 1) {
        let g = Grain::new(rule, rule.size_for_diameter(p.diameter).unwrap());
        assert_eq!(
            count[p.id as usize] as usize,
            g.volume(),
            "particle {}",
            p.id
        );
        let r: [i64; 3] = std::array::from_fn(|k| (p.centre[k] - g.centre[k]).round() as i64);
        let mut crosses = false;
        for o in &g.body {
            let q: [i64; 3] = std::array::from_fn(|k| r[k] + o[k] as i64);
            crosses |= (0..3).any(|k| q[k] < 0 || q[k] >= l.dims[k] as i64);
            let w: [usize; 3] = std::array::from_fn(|k| q[k].rem_euclid(l.dims[k] as i64) as usize);
            assert_eq!(
                pimg.ids[l.index(w[0], w[1], w[2])],
                p.id,
                "particle {}",
                p.id
            );
        }
        wrapped += crosses as usize;
    }
    assert!(wrapped > 0, "some grains wrap");
}

#[test]
fn a_box_cut_from_a_walled_bed_has_no_grain_across_the_z_wrap() {
    let out = scratch("periodicity-bed");
    let o = cempack(&[
        "generate",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--size",
        "40",
        "--max-diameter-um",
        "12",
        "--method",
        "pack",
        "--protocol",
        "bed",
        "--cof",
        "2",
        "--seed",
        "4",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, pimg, s) = read(&out);
    assert_eq!(s["packing"]["z_periodic"], false);
    assert_eq!(wrap_ratio(&pimg, 2), 0.0, "z");
    assert!(wrap_ratio(&pimg, 0) > 0.5, "x");
}
