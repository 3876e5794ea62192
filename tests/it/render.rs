//! Pictures: colour table, PNG slices, SVG plots, `cempack render`.

use crate::common::{cempack, scratch, sha256, stderr};
use cempack::render::{colours, slice, svg};
use cempack::{Lattice, PhaseImage};

fn tiny() -> PhaseImage {
    // 6^3: pore, a C3S block, a C2S column, C3A/C4AF voxels and one gypsum voxel.
    let mut img = PhaseImage::pore(Lattice::periodic([6, 6, 6], 1.0));
    let l = img.lattice;
    for x in 0..3 {
        for y in 0..3 {
            for z in 0..6 {
                img.voxels[l.index(x, y, z)] = 1;
            }
        }
    }
    for z in 0..6 {
        img.voxels[l.index(4, 4, z)] = 2;
    }
    img.voxels[l.index(5, 0, 3)] = 3;
    img.voxels[l.index(0, 5, 3)] = 4;
    img.voxels[l.index(5, 5, 3)] = 7;
    img
}

#[test]
fn colour_table_is_fixed_and_documented() {
    let t = colours::markdown();
    insta::assert_snapshot!(t);
    let doc = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("formats/colours.md"),
    )
    .unwrap();
    assert!(
        doc.contains(&t),
        "formats/colours.md must hold the table as the code has it"
    );
    // Every colour distinct.
    let mut c: Vec<_> = colours::TABLE.iter().map(|e| e.1).collect();
    c.sort();
    c.dedup();
    assert_eq!(c.len(), colours::TABLE.len());
}

#[test]
fn tiny_png_slice_hash() {
    let img = tiny();
    let r = slice::render(
        &img,
        slice::Slice::parse("xy:3", img.lattice.dims).unwrap(),
        2,
    );
    // The slice is 12x12 px; voxel (0, 0) is drawn at the bottom left.
    let px = |x: usize, y: usize| &r.rgb[3 * (y * r.width + x)..3 * (y * r.width + x) + 3];
    assert_eq!(px(0, 11), colours::colour(1));
    assert_eq!(px(11, 0), colours::colour(7)); // (5, 5) top right
    assert_eq!(px(11, 11), colours::colour(3)); // (5, 0) bottom right
    assert_eq!(px(0, 0), colours::colour(4)); // (0, 5) top left
    let mut png = Vec::new();
    slice::write_png(&mut png, &r).unwrap();
    // Decodes to the same raster.
    let dec = png::Decoder::new(std::io::Cursor::new(png.clone()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(
        (info.width as usize, info.height as usize),
        (r.width, r.height)
    );
    assert_eq!(&buf[..info.buffer_size()], &r.rgb[..]);
    insta::assert_snapshot!(format!("{}x{} sha256 {}", r.width, r.height, sha256(&png)));
}

#[test]
fn slice_orientation_puts_z_up() {
    let mut img = PhaseImage::pore(Lattice::periodic([3, 4, 5], 1.0));
    let i = img.lattice.index(2, 1, 0);
    img.voxels[i] = 7;
    let r = slice::render(
        &img,
        slice::Slice::parse("xz:1", img.lattice.dims).unwrap(),
        1,
    );
    // z = 0 is the bottom row (row 4), x = 2 the third column.
    assert_eq!(
        &r.rgb[3 * (4 * r.width + 2)..3 * (4 * r.width + 2) + 3],
        &colours::colour(7)
    );
    let r = slice::render(
        &img,
        slice::Slice::parse("yz:2", img.lattice.dims).unwrap(),
        1,
    );
    assert_eq!(
        &r.rgb[3 * (4 * r.width + 1)..3 * (4 * r.width + 1) + 3],
        &colours::colour(7)
    );
}

#[test]
fn svg_correlation_plot_snapshot() {
    let s = svg::correlation_plot(
        "silicates",
        &[0.0, 1.0, 2.0, 3.0],
        &[1.0, 0.7, 0.5, 0.4],
        &[1.0, 0.65, 0.48, 0.41],
    );
    insta::assert_snapshot!(s);
}

#[test]
fn svg_psd_and_profile_plots() {
    let s = svg::psd_plot(
        &[(1.0, 0.2), (10.0, 0.5), (40.0, 0.3)],
        &[(1.0, 0.25), (11.0, 0.75)],
    );
    assert_eq!(s.matches("<polyline").count(), 2);
    assert!(s.contains(">10<") && s.contains(">100<"), "decade ticks");
    let s = svg::profile_plot(&[0.4, 0.5, 0.45, 0.44], 1.0, "z");
    assert!(s.contains("mean 0.4475"));
}

#[test]
fn cli_render_writes_slices_and_plots() {
    let dir = scratch("cli_render");
    let img = tiny();
    let ip = dir.join("tiny.img");
    cempack::io::atomic::write_file(&ip, |w| {
        cempack::io::vcctl::write_img(w, &img, Default::default())
    })
    .unwrap();
    let out = dir.join("pics");
    let o = cempack(&[
        "render",
        ip.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "tiny-xy-3.png",
        "tiny-xz-3.png",
        "tiny-yz-3.png",
        "tiny-profile-z.svg",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let o = cempack(&[
        "render",
        ip.to_str().unwrap(),
        "--slice",
        "xy:0",
        "--slice",
        "yz:5",
        "--scale",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("tiny-xy-0.png").exists() && out.join("tiny-yz-5.png").exists());
    let o = cempack(&[
        "render",
        ip.to_str().unwrap(),
        "--slice",
        "xy:6",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("outside 0..6"), "{}", stderr(&o));
}

#[test]
fn cli_render_psd_plot_from_particle_image() {
    let dir = scratch("cli_render_psd");
    let (img, pimg) =
        crate::spheres::sphere_paste(30, 0.44, &crate::spheres::cement140_classes(12), 1);
    let ip = dir.join("p.img");
    let pp = dir.join("p.pimg");
    cempack::io::atomic::write_file(&ip, |w| {
        cempack::io::vcctl::write_img(w, &img, Default::default())
    })
    .unwrap();
    cempack::io::atomic::write_file(&pp, |w| {
        cempack::io::vcctl::write_pimg(w, &pimg, Default::default())
    })
    .unwrap();
    let out = dir.join("pics");
    let args = [
        "render",
        ip.to_str().unwrap(),
        "--psd",
        "cement140",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = cempack(&args);
    assert!(!o.status.success(), "a PSD plot without --pimg is an error");
    assert!(stderr(&o).contains("--pimg"));
    let o = cempack(&[
        "render",
        ip.to_str().unwrap(),
        "--psd",
        "cement140",
        "--pimg",
        pp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = std::fs::read_to_string(out.join("p-psd.svg")).unwrap();
    assert_eq!(s.matches("<polyline").count(), 2);
    assert!(s.contains("requested") && s.contains("achieved"));
}
