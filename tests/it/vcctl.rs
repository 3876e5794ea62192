//! VCCTL `.img` / `.pimg`: snapshots of written files, every header variant read back,
//! round trips as property tests.

use crate::common::{fixture, sha256};
use cempack::io::vcctl::{self, HeaderKind, IdScheme, VoxelOrder, WriteOptions};
use cempack::{Lattice, ParticleImage, PhaseImage};
use proptest::prelude::*;

fn tiny_img() -> PhaseImage {
    // 4^3: a C3S slab at x = 0, gypsum at (3,3,3), C2S column at x=2,y=1.
    let l = Lattice::periodic([4, 4, 4], 1.0);
    let mut img = PhaseImage::pore(l);
    for y in 0..4 {
        for z in 0..4 {
            img.voxels[l.index(0, y, z)] = 1;
        }
    }
    for z in 0..4 {
        img.voxels[l.index(2, 1, z)] = 2;
    }
    img.voxels[l.index(3, 3, 3)] = 7;
    img
}

fn to_string(f: impl FnOnce(&mut Vec<u8>)) -> String {
    let mut out = Vec::new();
    f(&mut out);
    String::from_utf8(out).unwrap()
}

#[test]
fn tiny_img_snapshot() {
    let img = tiny_img();
    let z = to_string(|o| vcctl::write_img(o, &img, WriteOptions::default()).unwrap());
    insta::assert_snapshot!("tiny_img_z_fastest", z);
    let x = to_string(|o| {
        vcctl::write_img(
            o,
            &img,
            WriteOptions {
                order: VoxelOrder::XFastest,
                ids: IdScheme::Vcctl,
            },
        )
        .unwrap()
    });
    insta::assert_snapshot!("tiny_img_x_fastest", x);
}

#[test]
fn reference_worked_example() {
    // vcctl-formats.md section 1: C3S at x=0, gypsum at (1,1,1).
    let (_, img) = vcctl::read_img_file(&fixture("tiny_v7.img"), None).unwrap();
    let x = to_string(|o| {
        vcctl::write_img(
            o,
            &img,
            WriteOptions {
                order: VoxelOrder::XFastest,
                ids: IdScheme::Vcctl,
            },
        )
        .unwrap()
    });
    let values: Vec<&str> = x.lines().skip(5).collect();
    assert_eq!(values, ["1", "0", "1", "0", "1", "0", "1", "7"]);
}

#[test]
fn tiny_pimg_snapshot() {
    let l = Lattice::periodic([10, 10, 10], 0.5);
    let mut p = ParticleImage::empty(l);
    for (i, id) in p.ids.iter_mut().enumerate() {
        if i % 7 == 0 {
            *id = 2 + (i / 97) as u32;
        }
    }
    let text = to_string(|o| vcctl::write_pimg(o, &p, WriteOptions::default()).unwrap());
    let header: String = text.lines().take(5).collect::<Vec<_>>().join("\n");
    insta::assert_snapshot!("tiny_pimg_header", header);
    insta::assert_snapshot!(
        "tiny_pimg_payload",
        format!(
            "lines {}\nbytes {}\nsha256 {}",
            text.lines().count(),
            text.len(),
            sha256(text.as_bytes())
        )
    );
}

#[test]
fn every_header_variant_reads_back() {
    let mut rows = Vec::new();
    for name in ["tiny_v7.img", "tiny_image_size.img", "tiny_thames.img"] {
        let (h, img) = vcctl::read_img_file(&fixture(name), None).unwrap();
        rows.push(format!(
            "{name}: {:?} version {} dims {:?} res {} voxels {:?}",
            h.kind, h.version, h.dims, h.resolution_um, img.voxels
        ));
    }
    // Headerless: exactly 100^3 values, read x fastest.
    let mut text = String::new();
    for z in 0..100 {
        for _y in 0..100 {
            for x in 0..100 {
                text.push_str(if x == 0 && z == 99 { "7\n" } else { "0\n" });
            }
        }
    }
    let (h, img) = vcctl::read_img(text.as_bytes(), None).unwrap();
    assert_eq!(h.kind, HeaderKind::Headerless);
    assert_eq!(
        img.voxels.iter().filter(|&&v| v == 7).count(),
        100 * 100 / 100
    );
    assert_eq!(img.voxels[img.lattice.index(0, 5, 99)], 7);
    rows.push(format!(
        "headerless: {:?} version {} dims {:?} res {}",
        h.kind, h.version, h.dims, h.resolution_um
    ));
    insta::assert_snapshot!("header_variants", rows.join("\n"));
    // The three small files hold the same image.
    let a = vcctl::read_img_file(&fixture("tiny_v7.img"), None)
        .unwrap()
        .1
        .voxels;
    let b = vcctl::read_img_file(&fixture("tiny_image_size.img"), None)
        .unwrap()
        .1
        .voxels;
    let c = vcctl::read_img_file(&fixture("tiny_thames.img"), None)
        .unwrap()
        .1
        .voxels;
    assert_eq!(a, b);
    assert_eq!(a, c);
}

#[test]
fn cemhyd3d_form_is_headerless_and_renumbered() {
    let l = Lattice::periodic([100, 100, 100], 1.0);
    let mut img = PhaseImage::pore(l);
    img.voxels[0] = 7; // gypsum -> CEMHYD3D 5
    img.voxels[1] = 1;
    let text = to_string(|o| {
        vcctl::write_img(
            o,
            &img,
            WriteOptions {
                order: VoxelOrder::ZFastest,
                ids: IdScheme::Cemhyd3d,
            },
        )
        .unwrap()
    });
    assert!(text.starts_with("5\n1\n0\n"));
    assert_eq!(text.lines().count(), 1_000_000);
    // Read back as a headerless file in the same order and map ids back.
    let (h, back) = vcctl::read_img(text.as_bytes(), Some(VoxelOrder::ZFastest)).unwrap();
    assert_eq!(h.kind, HeaderKind::Headerless);
    let mapped: Vec<u8> = back
        .voxels
        .iter()
        .map(|&v| cempack::phase::from_cemhyd3d(v).unwrap())
        .collect();
    assert_eq!(mapped, img.voxels);
    // K2SO4 has no CEMHYD3D id.
    img.voxels[2] = 5;
    let mut out = Vec::new();
    let e = vcctl::write_img(
        &mut out,
        &img,
        WriteOptions {
            order: VoxelOrder::ZFastest,
            ids: IdScheme::Cemhyd3d,
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("K2SO4"), "{e}");
    // Not 100^3: refused.
    let small = PhaseImage::pore(Lattice::periodic([4, 4, 4], 1.0));
    let e = vcctl::write_img(
        &mut out,
        &small,
        WriteOptions {
            order: VoxelOrder::ZFastest,
            ids: IdScheme::Cemhyd3d,
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("100x100x100"), "{e}");
}

#[test]
fn malformed_headers_name_the_line() {
    let e = vcctl::read_img("Version: 7.0\nX_Size: 2\nY_Size: two\n".as_bytes(), None).unwrap_err();
    assert_eq!(
        e.to_string(),
        "<input>:3: Y_Size: `two` is not a positive integer"
    );
    let e = vcctl::read_img(
        "Version: 7.0\nX_Size: 1\nY_Size: 1\nZ_Size: 1\nImage_Resolution: 1.0\n300\n".as_bytes(),
        None,
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "<input>:6: phase id: value 300 is out of range 0..=255"
    );
    let e = vcctl::read_img(
        "Version: 7.0\nX_Size: 1\nY_Size: 1\nZ_Size: 1\nImage_Resolution: 1.0\n1\n2\n".as_bytes(),
        None,
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("unexpected `2` after the 1 voxel values"),
        "{e}"
    );
}

fn arb_img() -> impl Strategy<Value = PhaseImage> {
    (1usize..6, 1usize..6, 1usize..6, 1u32..4).prop_flat_map(|(nx, ny, nz, r)| {
        proptest::collection::vec(
            prop_oneof![Just(0u8), Just(1), Just(2), Just(7), Just(33), 0u8..=255],
            nx * ny * nz,
        )
        .prop_map(move |voxels| PhaseImage {
            lattice: Lattice::periodic([nx, ny, nz], r as f64 * 0.25),
            voxels,
        })
    })
}

fn arb_pimg() -> impl Strategy<Value = ParticleImage> {
    (1usize..6, 1usize..6, 1usize..6).prop_flat_map(|(nx, ny, nz)| {
        proptest::collection::vec(
            prop_oneof![
                Just(0u32),
                2u32..100,
                2u32..=vcctl::max_particle_id(nx * ny * nz)
            ],
            nx * ny * nz,
        )
        .prop_map(move |ids| ParticleImage {
            lattice: Lattice::periodic([nx, ny, nz], 1.0),
            ids,
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn img_round_trips(img in arb_img(), xfast in any::<bool>()) {
        let order = if xfast { VoxelOrder::XFastest } else { VoxelOrder::ZFastest };
        let mut out = Vec::new();
        vcctl::write_img(&mut out, &img, WriteOptions { order, ids: IdScheme::Vcctl }).unwrap();
        let (h, back) = vcctl::read_img(out.as_slice(), Some(order)).unwrap();
        prop_assert_eq!(h.dims, img.lattice.dims);
        prop_assert_eq!(&back.voxels, &img.voxels);
        prop_assert!((back.lattice.resolution_um - img.lattice.resolution_um).abs() < 1e-9);
    }

    #[test]
    fn pimg_round_trips(p in arb_pimg(), xfast in any::<bool>()) {
        let order = if xfast { VoxelOrder::XFastest } else { VoxelOrder::ZFastest };
        let mut out = Vec::new();
        vcctl::write_pimg(&mut out, &p, WriteOptions { order, ids: IdScheme::Vcctl }).unwrap();
        let (_, back) = vcctl::read_pimg(out.as_slice(), Some(order)).unwrap();
        prop_assert_eq!(back.ids, p.ids);
    }

    #[test]
    fn particle_csv_round_trips(rows in proptest::collection::vec((2u32..100000, 0u8..40, 0u32..400, 0u32..400, 0u32..400, 1u32..80), 0..30)) {
        let ps: Vec<cempack::Particle> = rows.iter().map(|&(id, ph, x, y, z, d)| cempack::Particle {
            id, phase: ph, centre: [x as f64, y as f64 - 0.5, z as f64], diameter: d, voxels: d * d,
        }).collect();
        let mut out = Vec::new();
        cempack::io::particles::write(&mut out, &ps).unwrap();
        let back = cempack::io::particles::read(out.as_slice()).unwrap();
        prop_assert_eq!(back, ps);
    }
}
