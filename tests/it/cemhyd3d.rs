//! CEMHYD3D 3.0 mode (`--ids cemhyd3d`, `convert --to cemhyd3d|vcctl`): the 16-bit id
//! warning on the ids written, phases without a native id refused by name, the warning
//! for cement written as C3S, the converter's round trip and its errors.

use crate::common::{cempack, scratch, stderr};
use cempack::io::vcctl::{self, IdScheme, VoxelOrder, WriteOptions};
use cempack::{phase, Lattice, ParticleImage, PhaseImage};
use std::collections::HashMap;
use std::path::Path;

const C3D: WriteOptions = WriteOptions {
    order: VoxelOrder::ZFastest,
    ids: IdScheme::Cemhyd3d,
};

fn run_ok(args: &[&str]) -> String {
    let o = cempack(args);
    assert!(
        o.status.success(),
        "cempack {args:?} failed: {}",
        stderr(&o)
    );
    stderr(&o)
}

fn run_err(args: &[&str]) -> String {
    let o = cempack(args);
    assert!(!o.status.success(), "cempack {args:?} succeeded");
    stderr(&o)
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("microstructure.json")).unwrap()).unwrap()
}

fn warnings(json: &serde_json::Value) -> Vec<String> {
    json["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect()
}

const ID_WARNING: &str = "CEMHYD3D's `disrealnew` and VCCTL's own `disrealnew` read particle \
    ids into a 16-bit `short`; ids above 32,767 wrap to negative values, which keeps \
    dissolution and the set point intact but drops those particles from the per-particle \
    hydration report";

#[test]
fn id_warning_text_and_limit() {
    assert!(vcctl::particle_id_warning(32_767).is_none());
    let w = vcctl::particle_id_warning(32_768).unwrap();
    assert_eq!(
        w,
        format!("the largest particle id written is 32768, above 32,767: {ID_WARNING}")
    );
}

#[test]
fn id_warning_checks_the_ids_written() {
    // The default job: its internal numbering passes 32,767 (each one-voxel fine has
    // an id), the CEMHYD3D form (fines 0, particles from 100) does not.
    let job = cempack::pipeline::job_of(&Default::default(), None).unwrap();
    let g = cempack::generate::run(&job, &cempack::progress::Silent).unwrap();
    let internal = g.placement.particles_image.max_id();
    assert!(internal > 32_767, "internal max id {internal}");
    let vcctl_form = cempack::generate::summarize(&g, serde_json::json!({}), vec![], 0.0);
    assert_eq!(vcctl_form.max_particle_id, internal);
    assert!(
        vcctl_form.warnings.iter().any(|w| w.contains(ID_WARNING)),
        "{:?}",
        vcctl_form.warnings
    );
    let c3d = cempack::generate::summarize_as(&g, C3D, serde_json::json!({}), vec![], 0.0);
    let written = cempack::generate::written_particle_image(&g, C3D).max_id();
    assert!(
        (100..=32_767).contains(&written),
        "written max id {written}"
    );
    assert_eq!(c3d.max_particle_id, written);
    assert!(
        !c3d.warnings.iter().any(|w| w.contains("32,767")),
        "{:?}",
        c3d.warnings
    );

    // The other way round: 32,700 two-voxel particles numbered 2..=32,701 fit as
    // stored, but from 100 the CEMHYD3D form needs ids up to 32,799.
    let l = Lattice::periodic([100, 100, 100], 1.0);
    let mut p = ParticleImage::empty(l);
    for k in 0..32_700u32 {
        p.ids[2 * k as usize] = k + 2;
        p.ids[2 * k as usize + 1] = k + 2;
    }
    assert!(vcctl::particle_id_warning(p.max_id()).is_none());
    let fine = vcctl::one_voxel_ids(&p);
    let q = vcctl::cemhyd3d_particle_ids(&p, |id| fine[id as usize]);
    assert_eq!(q.max_id(), 32_799);
    assert!(vcctl::particle_id_warning(q.max_id())
        .unwrap()
        .contains(ID_WARNING));
}

#[test]
fn native_ids_only() {
    // The phase table agrees with the native list, and the mapping is one to one.
    for p in phase::TABLE {
        assert_eq!(p.cemhyd3d, phase::to_cemhyd3d(p.id), "{}", p.key);
    }
    for &(v, c, _) in phase::CEMHYD3D_IDS {
        assert_eq!(phase::from_cemhyd3d(c), Some(v));
        assert!(c < 30, "CEMHYD3D ids 30 and up are diffusing species");
    }
    for id in [phase::FLYASH, phase::K2SO4, phase::NA2SO4, phase::FREELIME] {
        assert_eq!(phase::to_cemhyd3d(id), None, "{}", phase::name(id));
    }
    // The writer refuses fly ash by name.
    let mut img = PhaseImage::pore(Lattice::periodic([100, 100, 100], 1.0));
    img.voxels[5] = phase::FLYASH;
    let e = vcctl::write_img(&mut Vec::new(), &img, C3D)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("fly-ash (FLYASH, VCCTL id 18; 1 voxels in the image) has no CEMHYD3D 3.0 id"),
        "{e}"
    );
    assert!(e.contains("CEMHYD3D 3.0 accepts pore, cement (C3S)"), "{e}");
}

#[test]
fn fly_ash_in_cemhyd3d_mode_is_an_error_naming_it() {
    let dir = scratch("c3d-flyash");
    let e = run_err(&[
        "generate",
        "--method",
        "rsa",
        "--ids",
        "cemhyd3d",
        "--phase",
        "fly-ash:0.1",
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(
        e.contains("invalid --ids cemhyd3d: fly-ash (FLYASH, VCCTL id 18) has no CEMHYD3D 3.0 id"),
        "{e}"
    );
    assert!(
        e.contains("CEMHYD3D 3.0 accepts pore, cement (C3S), c2s, c3a, c4af, gypsum"),
        "{e}"
    );
    assert!(!e.contains("fly-ash, caco3"), "{e}");
    // Refused before anything was placed or written.
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    // Free lime too.
    let e = run_err(&[
        "generate",
        "--ids",
        "cemhyd3d",
        "--phase",
        "free-lime:0.02",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(e.contains("free-lime (FREELIME, VCCTL id 37)"), "{e}");
}

#[test]
fn cement_without_clinker_phases_warns_all_c3s() {
    let dir = scratch("c3d-c3s");
    let err = run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--ids",
        "cemhyd3d",
        "--no-clinker",
        "--phase",
        "gypsum:0.05",
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    let json = summary(&dir);
    let w = warnings(&json);
    let c3s: Vec<&String> = w.iter().filter(|w| w.contains("as C3S")).collect();
    assert_eq!(c3s.len(), 1, "{w:?}");
    assert!(c3s[0].starts_with("all cement is written as C3S: the image holds "));
    assert!(c3s[0].contains("--clinker NAME"), "{}", c3s[0]);
    assert!(
        err.contains("warning: all cement is written as C3S"),
        "{err}"
    );
    // The default job's ids pass 32,767 internally, not as written.
    assert!(!err.contains("32,767"), "{err}");
    let (_, pimg) =
        vcctl::read_pimg_file(&dir.join("microstructure.pimg"), Some(VoxelOrder::ZFastest))
            .unwrap();
    assert_eq!(
        json["max_particle_id"].as_u64().unwrap(),
        pimg.max_id() as u64
    );
    // The same cement with clinker phases in the image does not warn.
    let mut counts = vec![0u64; 256];
    counts[phase::C3S as usize] = 100;
    counts[phase::GYPSUM as usize] = 5;
    assert!(vcctl::all_c3s_warning(&counts).is_some());
    for clinker in [phase::C2S, phase::C3A, phase::C4AF] {
        let mut c = counts.clone();
        c[clinker as usize] = 1;
        assert!(vcctl::all_c3s_warning(&c).is_none());
    }
    // Nor does an image without cement.
    counts[phase::C3S as usize] = 0;
    assert!(vcctl::all_c3s_warning(&counts).is_none());
}

/// Particle partitions equal up to renumbering: a bijection between the ids.
fn same_particles(a: &[u32], b: &[u32]) {
    let mut ab = HashMap::new();
    let mut ba = HashMap::new();
    for (&x, &y) in a.iter().zip(b) {
        assert_eq!(*ab.entry(x).or_insert(y), y, "id {x} split");
        assert_eq!(*ba.entry(y).or_insert(x), x, "id {y} merged");
    }
    assert_eq!(ab.get(&0), Some(&0));
}

#[test]
fn convert_round_trip() {
    let dir = scratch("c3d-convert");
    let d = |n: &str| dir.join(n).to_str().unwrap().to_string();
    run_ok(&[
        "generate",
        "--method",
        "rsa",
        "--phase",
        "gypsum:0.05",
        "--phase",
        "silica-fume:0.05",
        "--no-clinker",
        "--out",
        &d("v"),
        "--quiet",
    ]);
    let img_path = dir.join("v/microstructure.img");
    let (_, orig) = vcctl::read_img_file(&img_path, None).unwrap();
    let (_, orig_p) = vcctl::read_pimg_file(&dir.join("v/microstructure.pimg"), None).unwrap();

    let err = run_ok(&[
        "convert",
        img_path.to_str().unwrap(),
        &d("c3d.img"),
        "--to",
        "cemhyd3d",
    ]);
    assert!(
        err.contains("warning: all cement is written as C3S"),
        "{err}"
    );
    assert!(!err.contains("32,767"), "{err}");
    // Headerless, CEMHYD3D ids, fines 0, particles from 100 up without a gap.
    let text = std::fs::read_to_string(dir.join("c3d.img")).unwrap();
    assert!(!text.starts_with("Version"));
    assert_eq!(text.lines().count(), 1_000_000);
    let (_, c_img) =
        vcctl::read_img_file(&dir.join("c3d.img"), Some(VoxelOrder::ZFastest)).unwrap();
    let (_, c_p) =
        vcctl::read_pimg_file(&dir.join("c3d.pimg"), Some(VoxelOrder::ZFastest)).unwrap();
    for (&v, &c) in orig.voxels.iter().zip(&c_img.voxels) {
        assert_eq!(phase::to_cemhyd3d(v), Some(c));
    }
    let mut ids: Vec<u32> = c_p.ids.iter().copied().filter(|&i| i != 0).collect();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids[0], 100);
    assert_eq!(*ids.last().unwrap() as usize, 99 + ids.len());
    let fine = vcctl::one_voxel_ids(&orig_p);
    for (&o, &c) in orig_p.ids.iter().zip(&c_p.ids) {
        assert_eq!(c == 0, o == 0 || fine[o as usize]);
    }

    // And back: the same voxels, the same particles up to renumbering.
    run_ok(&["convert", &d("c3d.img"), &d("back.img"), "--to", "vcctl"]);
    let (h, back) = vcctl::read_img_file(&dir.join("back.img"), None).unwrap();
    let (_, back_p) = vcctl::read_pimg_file(&dir.join("back.pimg"), None).unwrap();
    assert_eq!(h.kind, vcctl::HeaderKind::V7);
    assert_eq!(back.voxels, orig.voxels);
    same_particles(&orig_p.ids, &back_p.ids);
    assert_eq!(back_p.ids.iter().filter(|&&i| i == 1).count(), 0);
    assert_eq!(back_p.max_id(), orig_p.max_id());
}

#[test]
fn convert_errors_name_the_file() {
    let dir = scratch("c3d-convert-errors");
    let l = Lattice::periodic([100, 100, 100], 1.0);
    let mut img = PhaseImage::pore(l);
    let mut pimg = ParticleImage::empty(l);
    for i in 0..27 {
        img.voxels[i] = phase::C3S;
        pimg.ids[i] = 2;
    }
    img.voxels[500] = phase::FLYASH;
    pimg.ids[500] = 3;
    let write = |name: &str, img: &PhaseImage, pimg: &ParticleImage| {
        let w = WriteOptions::default();
        let p = dir.join(name);
        cempack::io::atomic::write_file(&p, |f| vcctl::write_img(f, img, w)).unwrap();
        cempack::io::atomic::write_file(&p.with_extension("pimg"), |f| {
            vcctl::write_pimg(f, pimg, w)
        })
        .unwrap();
        p.to_str().unwrap().to_string()
    };
    let fly = write("fly.img", &img, &pimg);
    let out = dir.join("out.img");
    let out = out.to_str().unwrap();
    let e = run_err(&["convert", &fly, out, "--to", "cemhyd3d"]);
    assert!(e.contains(&format!("{fly}:0: phase id:")), "{e}");
    assert!(
        e.contains("fly-ash (FLYASH, VCCTL id 18; 1 voxels in the image) has no CEMHYD3D 3.0 id"),
        "{e}"
    );
    assert!(!dir.join("out.img").exists() && !dir.join("out.pimg").exists());

    img.voxels[500] = phase::C3S;
    let ok = write("ok.img", &img, &pimg);
    // An input is never an output, even with --force.
    let e = run_err(&["convert", &ok, &ok, "--to", "cemhyd3d", "--force"]);
    assert!(e.contains("is an input of the conversion"), "{e}");
    // A missing particle image names the file.
    std::fs::remove_file(dir.join("ok.pimg")).unwrap();
    let e = run_err(&["convert", &ok, out, "--to", "cemhyd3d"]);
    assert!(
        e.contains(&dir.join("ok.pimg").display().to_string()),
        "{e}"
    );
    assert!(e.contains("--pimg"), "{e}");
    // A VCCTL image is not read as CEMHYD3D form.
    let ok = write("ok.img", &img, &pimg);
    let e = run_err(&["convert", &ok, out, "--to", "vcctl"]);
    assert!(e.contains(&format!("{ok}:0: header:")), "{e}");
    // An existing output needs --force.
    run_ok(&["convert", &ok, out, "--to", "cemhyd3d"]);
    let e = run_err(&["convert", &ok, out, "--to", "cemhyd3d"]);
    assert!(e.contains("already exists; pass --force"), "{e}");
    // A CEMHYD3D id with no VCCTL phase names the file.
    let mut values = vec!["0\n"; 1_000_000];
    values[7] = "31\n";
    std::fs::write(dir.join("bad.img"), values.concat()).unwrap();
    std::fs::write(dir.join("bad.pimg"), "0\n".repeat(1_000_000)).unwrap();
    let bad = dir.join("bad.img").to_str().unwrap().to_string();
    let b2 = dir.join("b2.img");
    let e = run_err(&["convert", &bad, b2.to_str().unwrap(), "--to", "vcctl"]);
    assert!(
        e.contains(&format!("{bad}:0: phase id: 31 is not a CEMHYD3D 3.0 id")),
        "{e}"
    );
}
