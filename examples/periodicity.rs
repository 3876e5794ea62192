//! Periodicity statistics of a written microstructure:
//! `cargo run --release --example periodicity -- DIR [NAME] [WIDTH]`.
//!
//! Reads `DIR/NAME.img`, `.pimg`, `.particles.csv` and `.json` (NAME defaults to
//! `microstructure`, WIDTH, the seam band, to 10) and prints one JSON line: the wrap ratio
//! and the seam statistic per axis ([`cempack::analysis::periodicity`]), whether every
//! particle is whole (its voxels in the `.pimg` are exactly the digitised sphere of its
//! diameter at its centre, wrapped periodically, and nothing else carries its id), and the
//! per-phase voxel counts against the plan of the summary (`target_voxels`).
use cempack::analysis::periodicity::{seam, wrap_ratio};
use cempack::grain::{Digitisation, Grain};
use std::collections::HashMap;
use std::path::PathBuf;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let dir = PathBuf::from(&a[1]);
    let name = a.get(2).map_or("microstructure", |s| s.as_str());
    let width: usize = a.get(3).map_or(10, |s| s.parse().unwrap());
    let f = |ext: &str| dir.join(format!("{name}.{ext}"));
    let (_, img) = cempack::io::vcctl::read_img_file(&f("img"), None).unwrap();
    let (_, pimg) = cempack::io::vcctl::read_pimg_file(&f("pimg"), None).unwrap();
    let particles = cempack::io::particles::read(std::io::BufReader::new(
        std::fs::File::open(f("particles.csv")).unwrap(),
    ))
    .unwrap();
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(f("json")).unwrap()).unwrap();
    let rule = Digitisation::parse(summary["config"]["digitisation"].as_str().unwrap()).unwrap();
    let l = img.lattice;

    // Whole grains: every multi-voxel particle's body, wrapped, carries its id, and its id
    // count in the image equals the body's volume.
    let mut id_count: HashMap<u32, u64> = HashMap::new();
    for &id in &pimg.ids {
        if id >= 2 {
            *id_count.entry(id).or_default() += 1;
        }
    }
    let mut grains: HashMap<u32, Grain> = HashMap::new();
    let (mut checked, mut broken, mut fines) = (0u64, 0u64, 0u64);
    for p in &particles {
        if p.diameter <= 1 {
            fines += 1;
            continue;
        }
        let g = grains
            .entry(p.diameter)
            .or_insert_with(|| Grain::new(rule, rule.size_for_diameter(p.diameter).unwrap()));
        let r: [i64; 3] = std::array::from_fn(|k| (p.centre[k] - g.centre[k]).round() as i64);
        let whole = g.body.iter().all(|o| {
            let w: [usize; 3] =
                std::array::from_fn(|k| (r[k] + o[k] as i64).rem_euclid(l.dims[k] as i64) as usize);
            pimg.ids[l.index(w[0], w[1], w[2])] == p.id
        }) && id_count.get(&p.id).copied() == Some(g.volume() as u64)
            && p.voxels as usize == g.volume();
        checked += 1;
        if !whole {
            broken += 1;
        }
    }

    // Phase counts against the plan.
    let counts = img.counts();
    let mut off = Vec::new();
    // With clinker phases the plan's cement (phase 1) is split after packing: its
    // target is the sum of the clinker phases' voxels.
    let clinker_ids: Vec<usize> = summary["clinker"]["phases"]
        .as_array()
        .map(|v| {
            v.iter()
                .filter_map(|p| p["id"].as_u64())
                .map(|i| i as usize)
                .collect()
        })
        .unwrap_or_default();
    for ph in summary["phases"].as_array().unwrap() {
        if let Some(t) = ph["target_voxels"].as_u64() {
            let id = ph["id"].as_u64().unwrap() as usize;
            let have = if id == 1 && !clinker_ids.is_empty() {
                clinker_ids.iter().map(|&k| counts[k]).sum()
            } else {
                counts[id]
            };
            if have != t {
                off.push(format!("{}: {} vs {}", ph["name"], have, t));
            }
        }
    }

    // The same band statistic across every plane of the axis (the wrap is plane 0): the
    // scatter of a band of this width in this image, against which the wrap's value is
    // read (a seam stands out of it; density fluctuations of the paste do not).
    let mut band_sd = Vec::new();
    let mut band_rank = Vec::new();
    for axis in 0..3 {
        let n = l.dims[axis];
        let mut solid = vec![0u64; n];
        for i in 0..l.len() {
            if img.voxels[i] != 0 {
                solid[l.coords(i)[axis]] += 1;
            }
        }
        let total: u64 = solid.iter().sum();
        let per = (l.len() / n) as f64;
        let stats: Vec<f64> = (0..n)
            .map(|o| {
                let b: u64 = (0..width).map(|j| solid[(o + n + j - width / 2) % n]).sum();
                b as f64 / (width as f64 * per) - (total - b) as f64 / ((n - width) as f64 * per)
            })
            .collect();
        let m = stats.iter().sum::<f64>() / n as f64;
        let sd = (stats.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n as f64).sqrt();
        band_sd.push(sd);
        // the fraction of planes whose band is looser than the wrap's
        band_rank.push(stats.iter().filter(|&&v| v < stats[0]).count() as f64 / n as f64);
    }
    let wrap: Vec<f64> = (0..3).map(|k| wrap_ratio(&pimg, k)).collect();
    let seams: Vec<f64> = (0..3).map(|k| seam(&img, k, width)).collect();
    println!(
        "{}",
        serde_json::json!({
            "dir": dir,
            "method": summary["method"],
            "protocol": summary["packing"]["protocol"],
            "solid_fraction": img.solid_fraction(),
            "wrap_ratio": wrap,
            "seam": seams,
            "seam_width": width,
            "band_sd_over_planes": band_sd,
            "wrap_band_rank": band_rank,
            "grains_checked": checked,
            "grains_not_whole": broken,
            "fines": fines,
            "phase_counts_off_plan": off,
            "wall_seconds": summary["wall_seconds"],
        })
    );
}
