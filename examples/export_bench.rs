//! Release benchmark of the exports (figures in `reports/export-bench.md`).
//!
//! ```text
//! cargo build --release --example export_bench
//! /usr/bin/time -v target/release/examples/export_bench N FORMAT OUT [--ids] [--no-compress]
//! /usr/bin/time -v target/release/examples/export_bench N img OUT.img   # an input for `cempack convert`
//! target/release/examples/export_bench N vti OUT.vti --level L          # zlib level L (0..=9)
//! ```
//!
//! Builds a deterministic N^3 paste-like image in memory (random overlapping spheres of
//! five phases up to a solid fraction of 0.45, seed 1) and writes it once through
//! `cempack::export::write`, printing the time of each step. Peak RSS comes from
//! `/usr/bin/time -v`; the image itself is N^3 bytes (N^3 * 5 with `--ids`).

use cempack::export::{self, ExportOptions, Format};
use cempack::{Lattice, ParticleImage, PhaseImage};
use rand::Rng;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(
        args.len() >= 4,
        "usage: export_bench N FORMAT OUT [--ids] [--no-compress]"
    );
    let n: usize = args[1].parse()?;
    let out = std::path::PathBuf::from(&args[3]);
    let ids = args.iter().any(|a| a == "--ids");
    let compress = !args.iter().any(|a| a == "--no-compress");

    let t = Instant::now();
    let lattice = Lattice::periodic([n, n, n], 1.0);
    let mut img = PhaseImage::pore(lattice);
    let mut pimg = ids.then(|| ParticleImage::empty(lattice));
    let mut rng = cempack::rng::stream(1, "export-bench");
    let phases = [1u8, 2, 3, 4, 7];
    let target = (0.45 * lattice.len() as f64) as usize;
    let mut solid = 0usize;
    let mut id = 2u32;
    while solid < target {
        let r: i64 = rng.random_range(1..=10);
        let c = [0, 1, 2].map(|_| rng.random_range(0..n as i64));
        let ph = phases[rng.random_range(0..phases.len())];
        for dx in -r..=r {
            for dy in -r..=r {
                for dz in -r..=r {
                    if dx * dx + dy * dy + dz * dz > r * r {
                        continue;
                    }
                    let i = lattice
                        .index_wrapped([c[0] + dx, c[1] + dy, c[2] + dz])
                        .unwrap();
                    if img.voxels[i] == 0 {
                        solid += 1;
                    }
                    img.voxels[i] = ph;
                    if let Some(p) = pimg.as_mut() {
                        p.ids[i] = id;
                    }
                }
            }
        }
        id += 1;
    }
    eprintln!(
        "built {n}^3 image: {:.2} s, solid fraction {:.4}, {} particles",
        t.elapsed().as_secs_f64(),
        img.solid_fraction(),
        id - 2
    );

    let t = Instant::now();
    if args[2] == "img" {
        cempack::io::atomic::write_file(&out, |w| {
            cempack::io::vcctl::write_img(w, &img, Default::default())
        })?;
    } else if let Some(level) = args.iter().position(|a| a == "--level") {
        // .vti at an explicit zlib level, through the module writer
        let level: u32 = args[level + 1].parse()?;
        let o = cempack::io::vtk_xml::XmlOptions {
            level,
            compress,
            ..Default::default()
        };
        let values = cempack::export::VoxelValues::Phase;
        cempack::io::atomic::write_file(&out, |w| {
            cempack::io::vti::write(w, &img, &values, pimg.as_ref(), &o)
        })?;
    } else {
        let format = Format::parse(&args[2])?;
        export::check_output(format, &out, true)?;
        let opts = ExportOptions {
            compress,
            ..Default::default()
        };
        export::write(format, &out, &img, pimg.as_ref(), &opts)?;
    }
    let size = std::fs::metadata(&out)?.len();
    eprintln!(
        "wrote {} ({} bytes, {:.1}% of the image): {:.2} s",
        out.display(),
        size,
        100.0 * size as f64 / lattice.len() as f64,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
