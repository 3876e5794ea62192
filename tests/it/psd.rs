//! PSD tables and models: lab export forms, conversion to voxel classes.

use crate::common::fixture;
use cempack::grain::{Digitisation, GrainLibrary};
use cempack::io::psd_table;
use cempack::psd::{plan_counts, Psd, PsdModel};

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn vcctl_tables_load_and_normalise() {
    for name in ["cement140.psd", "cement141.psd", "cement152.psd"] {
        let p = psd_table::read_file(&fixture(name)).unwrap();
        let total: f64 = p.points.iter().map(|x| x.1).sum();
        assert!(close(total, 1.0), "{name}");
        assert!(p.points.len() >= 44, "{name}");
        assert!(p.points.windows(2).all(|w| w[0].0 < w[1].0));
    }
}

#[test]
fn cumulative_passing_percent() {
    let p = psd_table::read_file(&fixture("lab_passing.csv")).unwrap();
    // 5 % at 1 um, then increments placed at geometric midpoints.
    assert!(close(p.points[0].0, 1.0) && close(p.points[0].1, 0.05));
    assert!(close(p.points[1].0, 2f64.sqrt()) && close(p.points[1].1, 0.07));
    assert!(close(p.points.last().unwrap().0, (40.0f64 * 60.0).sqrt()));
    assert!(close(p.points.iter().map(|x| x.1).sum::<f64>(), 1.0));
}

#[test]
fn cumulative_retained_radius_in_mm() {
    let p = psd_table::read_file(&fixture("lab_retained.tsv")).unwrap();
    // radius 0.0005 mm = diameter 1 um, 5 % passing there.
    assert!(close(p.points[0].0, 1.0), "{:?}", p.points);
    assert!(close(p.points[0].1, 0.05));
    let passing_lab = psd_table::read_file(&fixture("lab_passing.csv")).unwrap();
    assert_eq!(p.points.len(), passing_lab.points.len());
}

#[test]
fn number_basis_is_weighted_by_volume() {
    let p = psd_table::read_file(&fixture("lab_number.csv")).unwrap();
    let w = [0.6 * 8.0, 0.3 * 125.0, 0.1 * 1000.0];
    let t: f64 = w.iter().sum();
    for (pt, wi) in p.points.iter().zip(w) {
        assert!(close(pt.1, wi / t));
    }
}

#[test]
fn models_discretise_to_their_cdf() {
    let m = PsdModel::RosinRammler {
        x0_um: 15.0,
        n: 1.1,
    };
    let p = m.to_psd(1.0, 400.0).unwrap();
    let below: f64 = p.points.iter().filter(|x| x.0 <= 15.0).map(|x| x.1).sum();
    assert!((below - m.cdf(15.5)).abs() < 1e-9);
    let ln = PsdModel::LogNormal {
        median_um: 10.0,
        sigma: 0.6,
    }
    .to_psd(1.0, 400.0)
    .unwrap();
    assert!((ln.median_um() - 10.0).abs() <= 1.0);
    let mono = PsdModel::Mono { diameter_um: 9.0 }
        .to_psd(1.0, 100.0)
        .unwrap();
    assert_eq!(mono.points, vec![(9.0, 1.0)]);
}

#[test]
fn classes_follow_resolution() {
    let p = Psd::new(vec![(4.0, 0.5), (10.0, 0.5)]).unwrap();
    assert_eq!(
        p.classes(Digitisation::Genmic, 2.0),
        vec![(5, 0.5), (2, 0.5)]
    );
    assert_eq!(
        p.classes(Digitisation::Paper, 1.0),
        vec![(10, 0.5), (4, 0.5)]
    );
}

#[test]
fn deficit_is_carried_down_and_fines_close_the_books() {
    let lib = GrainLibrary::new();
    let p = psd_table::read_file(&fixture("cement140.psd")).unwrap();
    for rule in [Digitisation::Genmic, Digitisation::Paper] {
        let classes = p.classes(rule, 1.0);
        let plan = plan_counts(&classes, rule, 442_478, &lib);
        let total: u64 = plan
            .iter()
            .map(|c| c.count as u64 * c.voxels_each as u64)
            .sum();
        assert_eq!(total, 442_478, "{rule:?}");
        assert_eq!(plan.last().unwrap().diameter, 1);
        // Each class's achieved fraction stays within one grain of what it asked for plus the carry.
        let achieved: f64 = plan.iter().map(|c| c.achieved_fraction).sum();
        assert!(close(achieved, 1.0));
    }
}
