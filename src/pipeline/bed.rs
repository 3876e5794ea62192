//! `cempack pack` as a library call: the paper's walled bed from typed options to
//! `bed.img`, `bed.pimg`, `bed.particles.csv` and the record `bed.json`
//! (`formats/bed-json.md`).

use super::options::{bad, PsdOptions};
use crate::engine::{
    BedSpec, ClassCount, GrainClass, Measures, Mode, PackParams, StopMeasure, StopReason,
};
use crate::error::{Error, Result};
use crate::grain::{Digitisation, GrainLibrary};
use crate::progress::Progress;
use crate::psd::PsdModelName;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Instant;

/// Every option of a packing run (`cempack pack`, a batch plan's `[pack]` table).
///
/// ```
/// let o: cempack::pipeline::PackOptions = toml::from_str("radius = 3\ncount = 50\nbox = \"20x20x40\"\nout = \"bed\"").unwrap();
/// assert_eq!(o.radius, Some(3));
/// assert_eq!(o.params().ce, 500.0);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct PackOptions {
    /// PSD table file (VCCTL two-column or a CSV/TSV lab export, see formats/psd-table.md),
    /// or the name of a built-in one: cement140, cement141, cement152.
    #[cfg_attr(
        feature = "cli",
        arg(long, value_name = "FILE|NAME", conflicts_with = "psd_model")
    )]
    pub psd: Option<String>,
    /// A parametric PSD model instead of a table.
    #[cfg_attr(feature = "cli", arg(long, value_enum))]
    pub psd_model: Option<PsdModelName>,
    /// Diameter in um for --psd-model mono.
    #[cfg_attr(feature = "cli", arg(long, value_name = "UM"))]
    pub diameter_um: Option<f64>,
    /// Median diameter (by volume) in um for --psd-model lognormal.
    #[cfg_attr(feature = "cli", arg(long, value_name = "UM"))]
    pub median_um: Option<f64>,
    /// Standard deviation of ln(diameter) for --psd-model lognormal.
    #[cfg_attr(feature = "cli", arg(long))]
    pub sigma: Option<f64>,
    /// Characteristic diameter in um (63.2 % passing) for --psd-model rosin-rammler.
    #[cfg_attr(feature = "cli", arg(long, value_name = "UM"))]
    pub x0_um: Option<f64>,
    /// Spread exponent for --psd-model rosin-rammler.
    #[cfg_attr(feature = "cli", arg(long))]
    pub n: Option<f64>,
    /// Mono-sized grains of this radius in voxels (paper rule unless --digitisation genmic:
    /// then diameter 2R+1).
    #[cfg_attr(feature = "cli", arg(long, value_name = "R", conflicts_with_all = ["diameter", "psd", "psd_model"]))]
    pub radius: Option<u32>,
    /// Mono-sized grains of this nominal diameter in voxels.
    #[cfg_attr(feature = "cli", arg(long, value_name = "D", conflicts_with_all = ["psd", "psd_model"]))]
    pub diameter: Option<u32>,
    /// Number of grains (mono-sized only).
    #[cfg_attr(
        feature = "cli",
        arg(long, value_name = "N", conflicts_with = "bed_height")
    )]
    pub count: Option<usize>,
    /// Leave the PSD's grains below this nominal diameter (voxels) out of the bed; their
    /// volume is reported as `grains.excluded_voxels` (`generate --method pack` adds
    /// them by RSA into the pores of the cut box). Default 2: only one-voxel fines
    /// are left out.
    #[cfg_attr(feature = "cli", arg(long, value_name = "D", default_value_t = 2))]
    pub min_diameter: u32,
    /// Grains for a bed about this many voxels tall (at phi ~ 0.6).
    #[cfg_attr(feature = "cli", arg(long, value_name = "H"))]
    pub bed_height: Option<usize>,
    /// Box LXxLYxLZ in voxels, or LXxLY (LZ then holds the RSA cloud at a solid
    /// fraction of 0.05). Default: L = 20 mean diameters.
    /// (`--box` is the former name of this flag.)
    #[cfg_attr(feature = "cli", arg(long, alias = "box", value_name = "LXxLYxLZ"))]
    #[serde(alias = "box")]
    pub size: Option<String>,
    /// Engine mode.
    #[cfg_attr(feature = "cli", arg(long, value_enum, default_value = "contact"))]
    pub mode: Mode,
    /// Discrete coefficient of friction (Eq. 7).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0.0))]
    pub cof: f64,
    /// Lattice elastic constant C_E (Eq. 5).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 500.0))]
    pub ce: f64,
    /// Standard deviation s_v of the relative velocity components (Eq. 6).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 3.0))]
    pub sv: f64,
    /// Dimensionless gravity g* = g / (C_E s_v) on a grain of 18 voxels diameter
    /// (scaled by sqrt(d / 18) for other sizes).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 16.0 / 3.0))]
    pub gravity: f64,
    /// Vibration as a fraction of gravity.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0.1))]
    pub vibration: f64,
    /// Gravity on a grain of diameter d scales as (d / 18)^EXPONENT (0: the same force on
    /// every grain).
    #[cfg_attr(
        feature = "cli",
        arg(long, value_name = "EXPONENT", default_value_t = 0.5)
    )]
    pub gravity_exponent: f64,
    /// Digitisation rule (default: paper for --radius/--diameter, genmic for a PSD).
    #[cfg_attr(feature = "cli", arg(long, value_enum))]
    pub digitisation: Option<Digitisation>,
    /// Micrometres per voxel (for a PSD).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1.0))]
    pub resolution_um: f64,
    /// Master seed.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1))]
    pub seed: u64,
    /// Worker threads of the engine (its slab schedule, formats/engine.md); the bed is
    /// identical for any value.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1))]
    pub threads: usize,
    /// Iteration cap of the stop rule.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 20_000))]
    pub max_iterations: u64,
    /// Iterations per window of the stop rule.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 500))]
    pub window: u64,
    /// The packing fraction the stop rule watches: the bulk window (2 d above the
    /// floor), or the deep window (from 4 d), which waits for the upper layers to stop
    /// compacting (use it with --window 1000: windows of 500 are too short to see the
    /// creep of a cof-0 bed through the noise).
    #[cfg_attr(
        feature = "cli",
        arg(long, value_enum, default_value = "bulk", value_name = "WINDOW")
    )]
    pub stop_on: StopMeasure,
    /// Compute every particle every iteration (no free-fall skip; same result, slower).
    #[cfg_attr(feature = "cli", arg(long))]
    pub no_skip: bool,
    /// Output folder (created).
    #[cfg_attr(
        feature = "cli",
        arg(long, value_name = "DIR", default_value = "cempack-bed")
    )]
    pub out: PathBuf,
    /// Do not write bed.img and bed.pimg.
    #[cfg_attr(feature = "cli", arg(long))]
    pub no_image: bool,
    /// Keep the run's state in FILE (formats/checkpoint.md), written every
    /// --checkpoint-every seconds and removed once the outputs are written; when FILE
    /// exists, go on from it (it must be of this run: same options and engine). An
    /// interrupted run started again with the same command gives the same bed.
    #[cfg_attr(feature = "cli", arg(long, value_name = "FILE"))]
    pub checkpoint: Option<PathBuf>,
    /// Wall seconds between two checkpoints.
    #[cfg_attr(
        feature = "cli",
        arg(long, value_name = "SECONDS", default_value_t = 300.0)
    )]
    pub checkpoint_every: f64,
    /// Replace the outputs of an earlier run in the folder.
    #[cfg_attr(feature = "cli", arg(long))]
    pub force: bool,
}

impl Default for PackOptions {
    fn default() -> Self {
        let p = PackParams::default();
        PackOptions {
            psd: None,
            psd_model: None,
            diameter_um: None,
            median_um: None,
            sigma: None,
            x0_um: None,
            n: None,
            radius: None,
            diameter: None,
            count: None,
            min_diameter: 2,
            bed_height: None,
            size: None,
            mode: Mode::Contact,
            cof: 0.0,
            ce: p.ce,
            sv: p.sv,
            gravity: p.gravity,
            vibration: p.vibration,
            gravity_exponent: p.gravity_exponent,
            digitisation: None,
            resolution_um: 1.0,
            seed: 1,
            threads: 1,
            max_iterations: 20_000,
            window: 500,
            stop_on: StopMeasure::Bulk,
            no_skip: false,
            out: PathBuf::from("cempack-bed"),
            no_image: false,
            checkpoint: None,
            checkpoint_every: 300.0,
            force: false,
        }
    }
}

/// The grains of a bed as `bed.json` records them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BedGrains {
    /// What the grains are (`radius 9`, a PSD name or file).
    pub source: String,
    /// Digitisation rule.
    pub digitisation: String,
    /// Every class with its requested and placed counts.
    pub classes: Vec<ClassCount>,
    /// Voxels of the PSD's grains below `min_diameter` (one-voxel fines at least).
    pub excluded_voxels: u64,
    /// Smallest packed nominal diameter.
    pub min_diameter: u32,
}

/// The record of one packing run (`bed.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BedRecord {
    /// cempack version.
    pub cempack_version: String,
    /// Always `pack`.
    pub command: String,
    /// Master seed.
    pub seed: u64,
    /// Engine mode.
    pub mode: String,
    /// The box.
    #[serde(rename = "box")]
    pub box_: [usize; 3],
    /// Micrometres per voxel.
    pub resolution_um: f64,
    /// Grains in the bed.
    pub particles: usize,
    /// The grains.
    pub grains: BedGrains,
    /// Iterations run.
    pub iterations: u64,
    /// Why the engine stopped.
    pub stop_reason: StopReason,
    /// Unit moves made.
    pub moves: u64,
    /// Fraction of grain-iterations that moved.
    pub moving_fraction: f64,
    /// Packing fractions and coordination.
    #[serde(flatten)]
    pub measures: Measures,
    /// Pair-cache entries.
    pub pair_entries: u64,
    /// Dimensions of bed.img, when written.
    pub image_dims: Option<[usize; 3]>,
    /// The engine parameters.
    pub params: PackParams,
    /// Worker threads of the engine.
    pub threads: usize,
    /// With a checkpoint: the iteration the run went on from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resumed_from_iteration: Option<u64>,
    /// Wall seconds (with the earlier part of a resumed run).
    pub wall_seconds: f64,
}

/// A bed ready to run: the engine's spec and what `bed.json` says of its grains.
#[derive(Debug, Clone)]
pub struct PlannedBed {
    /// The engine's bed.
    pub spec: BedSpec,
    /// Label of the grains.
    pub source: String,
    /// Voxels left out below `min_diameter`.
    pub excluded_voxels: u64,
    /// Solid voxels of the grains.
    pub solid_voxels: u64,
}

fn parse_box(s: &str) -> Result<(usize, usize, Option<usize>)> {
    let v: Vec<&str> = s.split(['x', 'X']).collect();
    let num = |t: &str| -> Result<usize> {
        t.trim()
            .parse::<usize>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| bad("size", s, &format!("`{t}` is not a positive integer")))
    };
    match v.len() {
        2 => Ok((num(v[0])?, num(v[1])?, None)),
        3 => Ok((num(v[0])?, num(v[1])?, Some(num(v[2])?))),
        _ => Err(bad("size", s, "expected LXxLYxLZ or LXxLY")),
    }
}

impl PackOptions {
    /// The PSD options.
    pub fn psd_options(&self) -> PsdOptions {
        PsdOptions {
            psd: self.psd.clone(),
            psd_model: self.psd_model,
            diameter_um: self.diameter_um,
            median_um: self.median_um,
            sigma: self.sigma,
            x0_um: self.x0_um,
            n: self.n,
        }
    }

    /// The digitisation rule: as given, else paper for mono grains, genmic for a PSD.
    pub fn rule(&self) -> Digitisation {
        match self.digitisation {
            Some(rule) => rule,
            None if self.radius.is_some() || self.diameter.is_some() => Digitisation::Paper,
            None => Digitisation::Genmic,
        }
    }

    /// The engine parameters of the options (not validated).
    pub fn params(&self) -> PackParams {
        let mut params = PackParams {
            mode: self.mode,
            cof: self.cof,
            ce: self.ce,
            sv: self.sv,
            gravity: self.gravity,
            vibration: self.vibration,
            gravity_exponent: self.gravity_exponent,
            seed: self.seed,
            free_fall_skip: !self.no_skip,
            threads: self.threads,
            ..PackParams::default()
        };
        params.stop.max_iterations = self.max_iterations;
        params.stop.window = self.window;
        params.stop.measure = self.stop_on;
        if params.mode == Mode::Rsa {
            params.rsa_tries = 20_000;
        }
        params
    }

    /// Check the ranges the engine does not check itself.
    pub fn validate(&self) -> Result<()> {
        if self.threads == 0 {
            return Err(bad("threads", 0, "must be at least 1"));
        }
        crate::lattice::check_resolution(self.resolution_um, "--resolution-um")?;
        self.params().validate()
    }

    /// The bed of the options: its box, classes and counts.
    pub fn bed(&self) -> Result<PlannedBed> {
        self.validate()?;
        let rule = self.rule();
        let mono = self.radius.is_some() || self.diameter.is_some();
        let lib = GrainLibrary::new();
        let (shares, source): (Vec<(u32, f64)>, String) = if let Some(r) = self.radius {
            let size = match rule {
                Digitisation::Paper => r,
                Digitisation::Genmic => 2 * r + 1,
            };
            (vec![(size, 1.0)], format!("radius {r}"))
        } else if let Some(d) = self.diameter {
            let size = rule.size_for_diameter(d).ok_or_else(|| {
                bad(
                    "diameter",
                    d,
                    &format!("is too small for the {} rule", rule.name()),
                )
            })?;
            (vec![(size, 1.0)], format!("diameter {d}"))
        } else {
            let psd = self
                .psd_options()
                .resolve(self.resolution_um, 200.0, None)?;
            let classes = psd.classes(rule, self.resolution_um);
            (
                classes
                    .iter()
                    .map(|&(d, f)| (rule.size_for_diameter(d).unwrap_or(0), f))
                    .collect(),
                self.psd_options().label(),
            )
        };
        if shares.is_empty() || shares.iter().all(|c| c.0 == 0) {
            return Err(Error::invalid(
                "psd",
                format!(
                    "the size distribution has no grain of 2 voxels or more at {} um/voxel",
                    self.resolution_um
                ),
            ));
        }
        let vol_mean: f64 = {
            let (mut vd, mut v) = (0.0, 0.0);
            for &(s, f) in shares.iter().filter(|c| c.0 > 0) {
                vd += f * rule.diameter_of(s) as f64;
                v += f;
            }
            vd / v
        };
        let (lx, ly, lz) = match &self.size {
            Some(s) => parse_box(s)?,
            None => {
                let l = (20.0 * vol_mean).ceil() as usize;
                (l, l, None)
            }
        };
        // Sizes before any grain is built: a grain wider than the base would never fit,
        // and building it could take minutes.
        crate::lattice::checked_voxels([lx, ly, lz.unwrap_or(1)], "--size")?;
        let base = lx.min(ly);
        let too_wide = |d: usize| {
            Error::invalid(
                "size",
                format!(
                    "a grain of diameter {d} voxels ({} um) is wider than the bed's base of \
                     {lx}x{ly} voxels; use a larger --size or smaller grains",
                    d as f64 * self.resolution_um
                ),
            )
        };
        // Classes of a PSD's tail may get no grain; only one far wider than the base is
        // refused here (the rest once the counts are known).
        for &(s, _) in shares.iter().filter(|c| c.0 > 0) {
            let d = rule.diameter_of(s) as usize;
            if d > base && (mono || d > 4 * base + 64) {
                return Err(too_wide(d));
            }
            if mono {
                crate::lattice::check_grain_diameter(d as u32, self.resolution_um)?;
            }
        }
        if self.count == Some(0) {
            return Err(bad("count", 0, "must be at least 1"));
        }
        let mut excluded = 0u64;
        let classes: Vec<GrainClass> = if mono {
            let size = shares[0].0;
            let v = lib.get(rule, size).volume();
            let count = match (self.count, self.bed_height) {
                (Some(n), _) => n,
                (None, Some(h)) => ((h * lx * ly) as f64 * 0.6 / v as f64).round() as usize,
                (None, None) => {
                    return Err(Error::invalid("count", "give --count N or --bed-height H"))
                }
            };
            vec![GrainClass { size, count }]
        } else {
            if self.count.is_some() {
                return Err(Error::invalid(
                    "count",
                    "--count is for mono-sized grains; give --bed-height H with a PSD",
                ));
            }
            let h = self
                .bed_height
                .ok_or_else(|| Error::invalid("bed-height", "give --bed-height H with a PSD"))?;
            let target = ((h * lx * ly) as f64 * 0.6).round() as u64;
            let with_d: Vec<(u32, f64)> = shares
                .iter()
                .map(|&(s, f)| (if s == 0 { 1 } else { rule.diameter_of(s) }, f))
                .collect();
            let plan = crate::psd::plan_counts(&with_d, rule, target, &lib);
            let mut out = Vec::new();
            for c in plan {
                if c.size == 0 || c.diameter < self.min_diameter {
                    excluded += c.count as u64 * c.voxels_each as u64;
                } else if c.count > 0 {
                    out.push(GrainClass {
                        size: c.size,
                        count: c.count,
                    });
                }
            }
            out
        };
        if let Some(c) = classes
            .iter()
            .find(|c| c.count > 0 && rule.diameter_of(c.size) as usize > base)
        {
            return Err(too_wide(rule.diameter_of(c.size) as usize));
        }
        let solid: u64 = classes
            .iter()
            .map(|c| (c.count as u64).saturating_mul(lib.get(rule, c.size).volume() as u64))
            .fold(0, u64::saturating_add);
        let lz = match lz {
            Some(z) => z,
            None => {
                let z = (solid as f64 / (lx * ly) as f64 / 0.05).ceil().max(8.0);
                if z * (lx * ly) as f64 > crate::lattice::MAX_VOXELS as f64 {
                    return Err(Error::invalid(
                        "count",
                        format!(
                            "{} grains of {solid} solid voxels need a bed {lx}x{ly}x{z:.0} voxels high; a box may hold at most {} (about 1290^3): fewer grains (--count, --bed-height)",
                            classes.iter().map(|c| c.count).sum::<usize>(),
                            crate::lattice::MAX_VOXELS
                        ),
                    ));
                }
                z as usize
            }
        };
        crate::lattice::checked_voxels([lx, ly, lz], "--size")?;
        Ok(PlannedBed {
            spec: BedSpec {
                dims: [lx, ly, lz],
                resolution_um: self.resolution_um,
                digitisation: rule,
                classes,
            },
            source,
            excluded_voxels: excluded,
            solid_voxels: solid,
        })
    }

    /// What `pack --dry-run` prints: the bed and its memory and time estimate.
    pub fn dry_run(&self) -> Result<String> {
        use std::fmt::Write as _;
        let bed = self.bed()?;
        let (spec, rule, lib) = (&bed.spec, self.rule(), GrainLibrary::new());
        let grains: usize = spec.classes.iter().map(|c| c.count).sum();
        let mut s = String::new();
        let _ = writeln!(
            s,
            "box {}x{}x{} at {} um/voxel, {} grains ({} solid voxels)",
            spec.dims[0], spec.dims[1], spec.dims[2], spec.resolution_um, grains, bed.solid_voxels
        );
        for c in &spec.classes {
            let _ = writeln!(
                s,
                "  size {:>3} (d = {:>3} voxels): {:>7} grains x {:>7} voxels",
                c.size,
                rule.diameter_of(c.size),
                c.count,
                lib.volume(rule, c.size)
            );
        }
        // Engine state is a few hundred bytes per grain plus the pair cache; the images
        // of the bed are written from the particle list (5 bytes per voxel up to the top).
        let area = (spec.dims[0] * spec.dims[1]) as f64;
        let bed_voxels = area * (bed.solid_voxels as f64 / area / 0.5);
        let mem = 12e6 + grains as f64 * 2e3 + if self.no_image { 0.0 } else { bed_voxels * 5.0 };
        let secs = grains as f64 * self.max_iterations as f64 * 3e-6;
        let _ = writeln!(
            s,
            "estimated peak memory {:.0} MB; time at most ~{:.0} s (the {}-iteration cap at ~3 us per grain-iteration; settled beds stop earlier)",
            mem / 1e6,
            secs,
            self.max_iterations
        );
        Ok(s)
    }
}

/// Run the engine on the options' bed and write `bed.img`, `bed.pimg` (unless
/// `no_image`), `bed.particles.csv` and `bed.json` into `out`; returns the record.
pub fn pack(o: &PackOptions, progress: &dyn Progress) -> Result<BedRecord> {
    let started = Instant::now();
    let bed = o.bed()?;
    let spec = &bed.spec;
    let params = o.params();
    let every = crate::engine::checkpoint::interval(o.checkpoint_every)?;
    // The folder's lock and the outputs' check before the run (as `generate`); the
    // files are written into the stage folder and moved into place at the end.
    let set = crate::io::output_set::OutputSet::begin(&o.out)?;
    let names = ["bed.img", "bed.pimg", "bed.particles.csv", "bed.json"];
    for n in names {
        crate::io::output_set::check_target(&o.out.join(n), &[], o.force, "--out")?;
    }
    if let Some(file) = &o.checkpoint {
        crate::export::check_writable(file, true)?;
    }
    let stage = set.stage_dir().to_path_buf();
    let (result, resumed_from, earlier_seconds) = match &o.checkpoint {
        None => (crate::engine::run(&params, spec, progress)?, None, 0.0),
        Some(file) => {
            let t0 = Instant::now();
            let d = crate::engine::checkpoint::run(&params, spec, progress, file, every, true)?;
            let earlier = (d.seconds - t0.elapsed().as_secs_f64()).max(0.0);
            (d.result, d.resumed_from, earlier)
        }
    };
    let image_dims = if o.no_image {
        None
    } else {
        let (img, pimg) = result.bed_images();
        let w = crate::io::vcctl::WriteOptions::default();
        crate::io::atomic::write_file(&stage.join("bed.img"), |f| {
            crate::io::vcctl::write_img(f, &img, w)
        })?;
        crate::io::atomic::write_file(&stage.join("bed.pimg"), |f| {
            crate::io::vcctl::write_pimg(f, &pimg, w)
        })?;
        Some(img.lattice.dims)
    };
    crate::io::atomic::write_file(&stage.join("bed.particles.csv"), |w| {
        crate::io::particles::write(w, &result.particles)
    })?;
    let record = BedRecord {
        cempack_version: crate::VERSION.into(),
        command: "pack".into(),
        seed: o.seed,
        mode: params.mode.name().into(),
        box_: spec.dims,
        resolution_um: o.resolution_um,
        particles: result.particles.len(),
        grains: BedGrains {
            source: bed.source.clone(),
            digitisation: spec.digitisation.name().into(),
            classes: result.classes.clone(),
            excluded_voxels: bed.excluded_voxels,
            min_diameter: o.min_diameter.max(2),
        },
        iterations: result.iterations,
        stop_reason: result.stop_reason,
        moves: result.moves,
        moving_fraction: result.moving_fraction,
        measures: result.measures.clone(),
        pair_entries: result.pair_entries,
        image_dims,
        params: params.clone(),
        threads: o.threads,
        resumed_from_iteration: resumed_from,
        wall_seconds: earlier_seconds + started.elapsed().as_secs_f64(),
    };
    crate::io::atomic::write_file(&stage.join("bed.json"), |w| {
        serde_json::to_writer_pretty(&mut *w, &record)
            .map_err(|e| Error::invalid("bed.json", e.to_string()))?;
        use std::io::Write;
        writeln!(w)?;
        Ok(())
    })?;
    set.commit(&["bed.json"])?;
    // Every output is written: the run's checkpoint is no longer needed.
    if let Some(file) = &o.checkpoint {
        crate::engine::checkpoint::remove(file)?;
    }
    Ok(record)
}
