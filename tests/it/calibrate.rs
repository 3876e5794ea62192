//! `cempack calibrate` and the cof lookup of its table.

use crate::common::{cempack, scratch, stderr};
use cempack::calibrate::CalibrationTable;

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
        "--box",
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
    // The options as typed, then the engine settings left at their defaults.
    assert_eq!(&t.pack_options[..2], ["--radius", "4"]);
    for o in ["--sv=3", "--ce=500", "--stop-on=bulk", "--mode=contact"] {
        assert!(
            t.pack_options.iter().any(|x| x == o),
            "{o}: {:?}",
            t.pack_options
        );
    }
    let mut p = cempack::pack::PackParams::default();
    t.check_settings(&p).unwrap();
    p.stop.measure = cempack::pack::StopMeasure::Deep;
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
