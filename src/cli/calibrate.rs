//! `cempack calibrate`: the packing engine over a grid of friction coefficients and
//! seeds, written as a calibration table (formats/calibration.md).

use super::pack::PackArgs;
use anyhow::{bail, Context};
use cempack::calibrate::{engine_id, CalibrationPoint, CalibrationTable, SCHEMA_VERSION};
use clap::{Args, Parser};
use std::path::PathBuf;

/// Options of `cempack calibrate`: every option of `cempack pack` (its `--out` is the
/// folder that keeps one run per point; `--cof` and `--seed` are replaced by the grid).
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Friction coefficients to run, comma separated.
    #[arg(long, value_name = "C,C,...", default_value = "0,0.3,0.7,1,2")]
    pub cofs: String,
    /// Seeds per coefficient (--seed, --seed + 1, ...).
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// The table to write [default: OUT/calibration.json].
    #[arg(long, value_name = "FILE")]
    pub table: Option<PathBuf>,
    #[command(flatten)]
    pub pack: PackArgs,
}

#[derive(Parser)]
#[command(name = "pack")]
struct ReparsePack {
    #[command(flatten)]
    args: PackArgs,
}

pub fn run(a: CalibrateArgs) -> anyhow::Result<()> {
    let mut cofs: Vec<f64> = a
        .cofs
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|c| c.is_finite() && *c >= 0.0)
        })
        .collect::<Option<_>>()
        .with_context(|| {
            format!(
                "invalid --cofs `{}`: expected non-negative numbers, comma separated",
                a.cofs
            )
        })?;
    cofs.sort_by(|x, y| x.total_cmp(y));
    cofs.dedup();
    if cofs.len() < 2 || a.seeds == 0 {
        bail!("a calibration needs at least two --cofs and one seed");
    }
    let table_path = a
        .table
        .clone()
        .unwrap_or_else(|| a.pack.out.join("calibration.json"));
    cempack::export::check_writable(&table_path, true).or_else(|_| {
        std::fs::create_dir_all(&a.pack.out)?;
        cempack::export::check_writable(&table_path, true)
    })?;
    // The pack options as given, without the grid's own.
    let argv: Vec<String> = std::env::args().collect();
    let start = argv
        .iter()
        .position(|s| s == "calibrate")
        .map(|p| p + 1)
        .unwrap_or(argv.len());
    let mut options = Vec::new();
    let mut it = argv[start..].iter().peekable();
    while let Some(x) = it.next() {
        let takes_value = ["--cofs", "--seeds", "--table", "--cof", "--seed", "--out"];
        if takes_value.contains(&x.as_str()) {
            it.next();
            continue;
        }
        if takes_value.iter().any(|k| x.starts_with(&format!("{k}=")))
            || ["--quiet", "-q", "--no-image"].contains(&x.as_str())
        {
            continue;
        }
        options.push(x.clone());
    }
    let mut points = Vec::new();
    let mut digitisation = String::new();
    let mut grains = String::new();
    let mut last_bed = serde_json::Value::Null;
    let mut resolved = None;
    for &cof in &cofs {
        let mut runs = Vec::new();
        for k in 0..a.seeds {
            let seed = a.pack.seed + k;
            let dir = a.pack.out.join(format!("cof-{cof}-seed-{seed}"));
            let mut args = vec!["pack".to_string()];
            args.extend(options.iter().cloned());
            args.extend([
                format!("--cof={cof}"),
                format!("--seed={seed}"),
                format!("--out={}", dir.display()),
                "--no-image".into(),
                "--quiet".into(),
            ]);
            let p = ReparsePack::try_parse_from(&args)?.args;
            resolved = Some(super::pack::params_of(&p, 1));
            if !a.pack.quiet {
                eprintln!("calibrate: cof {cof}, seed {seed} ...");
            }
            super::pack::run(p)?;
            let bed: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(dir.join("bed.json"))?)?;
            digitisation = bed["grains"]["digitisation"]
                .as_str()
                .unwrap_or("")
                .to_string();
            grains = bed["grains"]["source"].as_str().unwrap_or("").to_string();
            last_bed = bed.clone();
            runs.push((
                seed,
                bed["packing_fraction_bulk"]
                    .as_f64()
                    .context("bed.json without packing_fraction_bulk")?,
                bed["coordination_mean"].as_f64().unwrap_or(0.0),
                bed["iterations"].as_u64().unwrap_or(0),
                bed["stop_reason"].as_str().unwrap_or("").to_string(),
            ));
        }
        points.push(CalibrationPoint::from_runs(cof, &runs));
    }
    // The engine settings the runs used, also those left at their defaults, so that
    // `generate --calibration` can tell whether the table fits its runs.
    if let Some(params) = &resolved {
        for (key, value) in cempack::calibrate::physics_options(params) {
            if cempack::calibrate::option_value(&options, key).is_none() {
                options.push(format!("--{key}={value}"));
            }
        }
    }
    let table = CalibrationTable {
        schema_version: SCHEMA_VERSION,
        engine: engine_id(),
        digitisation,
        resolution_um: a.pack.resolution_um,
        grains,
        pack_options: options,
        points,
        grains_key: bed_grains_key(&last_bed),
        dims: serde_json::from_value(last_bed["box"].clone()).ok(),
        min_diameter: last_bed["grains"]["min_diameter"]
            .as_u64()
            .map(|d| d as u32),
    };
    cempack::io::atomic::write_file(&table_path, |w| {
        serde_json::to_writer_pretty(&mut *w, &table)
            .map_err(|e| cempack::Error::invalid("calibration", e.to_string()))?;
        Ok(())
    })?;
    if !a.pack.quiet {
        for p in &table.points {
            eprintln!(
                "cof {:>5}: phi {:.4} +- {:.4}, Z {:.2}",
                p.cof, p.packing_fraction_mean, p.packing_fraction_std, p.coordination_mean
            );
        }
        eprintln!("wrote {}", table_path.display());
    }
    Ok(())
}

/// The grains key of a `bed.json` (its digitisation, resolution and requested classes).
fn bed_grains_key(bed: &serde_json::Value) -> Option<String> {
    let rule = cempack::grain::Digitisation::parse(bed["grains"]["digitisation"].as_str()?)?;
    let classes: Vec<cempack::pack::GrainClass> = bed["grains"]["classes"]
        .as_array()?
        .iter()
        .map(|c| {
            Some(cempack::pack::GrainClass {
                size: c["size"].as_u64()? as u32,
                count: c["requested"].as_u64()? as usize,
            })
        })
        .collect::<Option<_>>()?;
    Some(cempack::calibrate::grains_key(
        rule,
        bed["resolution_um"].as_f64()?,
        &classes,
    ))
}
