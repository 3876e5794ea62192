//! `cempack calibrate` and the cof lookup of its table.

use crate::common::{cempack, fixture, scratch, stderr};
use cempack::calibrate::CalibrationTable;

#[test]
fn a_schema_1_table_is_still_read() {
    let dir = fixture("calibration-cache");
    let f = std::fs::read_dir(&dir)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let t: CalibrationTable = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
    assert_eq!(t.schema_version, 2);
    assert_eq!(t.engine_settings.max_iterations, 5000);
    assert_eq!(t.engine_settings.gravity, 16.0 / 3.0);
    t.check_settings(
        &cempack::pack_method::PackMethod::new(cempack::pack_method::CofSource::Fixed(0.0)).params,
    )
    .unwrap();
    let future = r#"{"schema_version": 3, "engine": "e", "digitisation": "genmic", "resolution_um": 1.0, "grains": "g", "points": []}"#;
    let e = serde_json::from_str::<CalibrationTable>(future)
        .unwrap_err()
        .to_string();
    assert!(e.contains("table schema 3"), "{e}");
}

#[test]
#[ignore = "slow: cempack calibrate, three 40x40x600 beds of 350 grains, run by .ci/run with --ignored"]
fn calibration_table_is_monotone_and_looks_up_cof() {
    let out = scratch("calibrate");
    let o = cempack(&[
        "calibrate",
        "--radius",
        "4",
        "--count",
        "350",
        "--size",
        "40x40x600",
        "--window",
        "200",
        "--max-iterations",
        "3000",
        "--cofs",
        "0,0.7,2",
        "--seeds",
        "1",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let t: CalibrationTable =
        serde_json::from_slice(&std::fs::read(out.join("calibration.json")).unwrap()).unwrap();
    t.check_current("paper").unwrap();
    assert!(t.check_current("genmic").is_err());
    // The engine settings of the runs, typed (schema 2).
    assert_eq!(t.schema_version, 2);
    assert_eq!(t.engine_settings.sv, 3.0);
    assert_eq!(t.engine_settings.ce, 500.0);
    assert_eq!(t.engine_settings.mode, cempack::engine::Mode::Contact);
    assert_eq!(
        t.engine_settings.stop_on,
        cempack::engine::StopMeasure::Bulk
    );
    let mut p = cempack::engine::PackParams::default();
    t.check_settings(&p).unwrap();
    p.stop.measure = cempack::engine::StopMeasure::Deep;
    assert!(t.check_settings(&p).is_err());
    assert_eq!(t.points.len(), 3);
    // Each point is the run kept beside the table.
    for p in &t.points {
        let bed: serde_json::Value = serde_json::from_slice(
            &std::fs::read(out.join(format!("cof-{}-seed-1", p.cof)).join("bed.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(
            bed["packing_fraction_bulk"].as_f64().unwrap(),
            p.packing_fraction_mean
        );
    }
    let (lo, hi) = t.range();
    assert!(hi > lo + 0.05, "{lo} {hi}");
    let mid = (t.points[0].packing_fraction_mean + t.points[1].packing_fraction_mean) / 2.0;
    let cof = t.cof_for(mid).unwrap();
    assert!(cof > 0.0 && cof < 0.7, "{cof}");
    assert_eq!(t.cof_for(t.points[1].packing_fraction_mean).unwrap(), 0.7);
    let e = t.cof_for(hi + 0.01).unwrap_err().to_string();
    assert!(
        e.contains("denser than the densest calibrated packing"),
        "{e}"
    );
    let mut stale = t.clone();
    stale.engine = "cempack-engine r0".into();
    assert!(stale
        .check_current("paper")
        .unwrap_err()
        .to_string()
        .contains("stale"));
}
