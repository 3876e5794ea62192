//! `cempack calibrate` as a library call: the engine over a grid of friction
//! coefficients and seeds on one bed, each run kept in its own folder, and the table
//! (`formats/calibration.md`).

use super::bed::{pack, PackOptions};
use crate::calibrate::{engine_id, grains_key, CalibrationPoint, CalibrationTable, SCHEMA_VERSION};
use crate::engine::GrainClass;
use crate::error::{Error, Result};
use crate::progress::Progress;

/// Parse a comma-separated list of friction coefficients (`0,0.3,0.7`): sorted, without
/// repeats, at least two.
///
/// ```
/// assert_eq!(cempack::pipeline::parse_cofs("1, 0,1").unwrap(), vec![0.0, 1.0]);
/// assert!(cempack::pipeline::parse_cofs("0,-1").is_err());
/// ```
pub fn parse_cofs(s: &str) -> Result<Vec<f64>> {
    let mut cofs: Vec<f64> = s
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|c| c.is_finite() && *c >= 0.0)
        })
        .collect::<Option<_>>()
        .ok_or_else(|| {
            Error::invalid(
                format!("--cofs `{s}`"),
                "expected non-negative numbers, comma separated",
            )
        })?;
    cofs.sort_by(|x, y| x.total_cmp(y));
    cofs.dedup();
    if cofs.len() < 2 {
        return Err(Error::invalid(
            format!("--cofs `{s}`"),
            "a calibration needs at least two",
        ));
    }
    Ok(cofs)
}

/// Run the bed of `bed` (its `cof` and `seed` replaced) at every `cof` and at seeds
/// `bed.seed`, `bed.seed + 1`, ... (`seeds` of them), each run written (without images)
/// into `bed.out/cof-C-seed-S/`, and build the table. `progress` gets one note per run.
pub fn calibrate(
    bed: &PackOptions,
    cofs: &[f64],
    seeds: u64,
    progress: &dyn Progress,
) -> Result<CalibrationTable> {
    if seeds == 0 {
        return Err(Error::invalid(
            "--seeds 0",
            "a calibration needs at least one seed",
        ));
    }
    let mut points = Vec::new();
    let mut last = None;
    for &cof in cofs {
        let mut runs = Vec::new();
        for k in 0..seeds {
            let seed = bed.seed + k;
            let o = PackOptions {
                cof,
                seed,
                out: bed.out.join(format!("cof-{cof}-seed-{seed}")),
                // The calibration's own sub-runs: a new calibration replaces them.
                force: true,
                no_image: true,
                checkpoint: None,
                ..bed.clone()
            };
            progress.note(&format!("calibrate: cof {cof}, seed {seed} ..."));
            let r = pack(&o, &crate::progress::Silent)?;
            runs.push((
                seed,
                r.measures.packing_fraction_bulk,
                r.measures.coordination_mean,
                r.iterations,
                r.stop_reason.name().to_string(),
            ));
            last = Some(r);
        }
        points.push(CalibrationPoint::from_runs(cof, &runs));
    }
    let last = last.ok_or_else(|| Error::invalid("--cofs", "no runs"))?;
    let classes: Vec<GrainClass> = last
        .grains
        .classes
        .iter()
        .map(|c| GrainClass {
            size: c.size,
            count: c.requested,
        })
        .collect();
    let rule = bed.rule();
    Ok(CalibrationTable {
        schema_version: SCHEMA_VERSION,
        engine: engine_id(),
        digitisation: rule.name().into(),
        resolution_um: bed.resolution_um,
        grains: last.grains.source.clone(),
        engine_settings: crate::calibrate::EngineSettings::of(&bed.params()),
        points,
        grains_key: Some(grains_key(rule, bed.resolution_um, &classes)),
        dims: Some(last.box_),
        min_diameter: Some(last.grains.min_diameter),
        protocol: None,
    })
}
