//! `cempack pack`: the paper's packing engine from an RSA cloud to a settled bed.

use crate::cli::progress::Bar;
use crate::cli::psd_args::PsdArgs;
use anyhow::{bail, Context};
use cempack::grain::{Digitisation, GrainLibrary};
use cempack::pack::{BedSpec, GrainClass, Mode, PackParams, StopMeasure};
use clap::Args;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// Options of `cempack pack`.
#[derive(Debug, Args)]
pub struct PackArgs {
    #[command(flatten)]
    pub psd: PsdArgs,
    /// Mono-sized grains of this radius in voxels (paper rule unless --digitisation genmic:
    /// then diameter 2R+1).
    #[arg(long, value_name = "R", conflicts_with_all = ["diameter", "psd", "psd_model"])]
    pub radius: Option<u32>,
    /// Mono-sized grains of this nominal diameter in voxels.
    #[arg(long, value_name = "D", conflicts_with_all = ["psd", "psd_model"])]
    pub diameter: Option<u32>,
    /// Number of grains (mono-sized only).
    #[arg(long, value_name = "N", conflicts_with = "bed_height")]
    pub count: Option<usize>,
    /// Leave the PSD's grains below this nominal diameter (voxels) out of the bed; their
    /// volume is reported as `grains.excluded_voxels` (`generate --method pack` adds
    /// them by RSA into the pores of the cut box). Default 2: only one-voxel fines
    /// are left out.
    #[arg(long, value_name = "D", default_value_t = 2)]
    pub min_diameter: u32,
    /// Grains for a bed about this many voxels tall (at phi ~ 0.6).
    #[arg(long, value_name = "H")]
    pub bed_height: Option<usize>,
    /// Box LXxLYxLZ in voxels, or LXxLY (LZ then holds the RSA cloud at a solid
    /// fraction of 0.05). Default: L = 20 mean diameters.
    #[arg(long = "box", value_name = "LXxLYxLZ")]
    pub box_: Option<String>,
    /// Engine mode.
    #[arg(long, value_enum, default_value = "contact")]
    pub mode: Mode,
    /// Discrete coefficient of friction (Eq. 7).
    #[arg(long, default_value_t = 0.0)]
    pub cof: f64,
    /// Lattice elastic constant C_E (Eq. 5).
    #[arg(long, default_value_t = 500.0)]
    pub ce: f64,
    /// Standard deviation s_v of the relative velocity components (Eq. 6).
    #[arg(long, default_value_t = 3.0)]
    pub sv: f64,
    /// Dimensionless gravity g* = g / (C_E s_v) on a grain of 18 voxels diameter
    /// (scaled by sqrt(d / 18) for other sizes).
    #[arg(long, default_value_t = 16.0 / 3.0)]
    pub gravity: f64,
    /// Vibration as a fraction of gravity.
    #[arg(long, default_value_t = 0.1)]
    pub vibration: f64,
    /// Gravity on a grain of diameter d scales as (d / 18)^EXPONENT (0: the same force on
    /// every grain).
    #[arg(long, value_name = "EXPONENT", default_value_t = 0.5)]
    pub gravity_exponent: f64,
    /// Digitisation rule (default: paper for --radius/--diameter, genmic for a PSD).
    #[arg(long, value_enum)]
    pub digitisation: Option<Digitisation>,
    /// Micrometres per voxel (for a PSD).
    #[arg(long, default_value_t = 1.0)]
    pub resolution_um: f64,
    /// Master seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads of the engine (its slab schedule, formats/engine.md); the bed is
    /// identical for any value. On the 2-core session machine 2 threads were 1.23x as
    /// fast as 1 on the paper's benchmark (14.6 s against 18.0 s) when nothing else
    /// ran. Beside another busy job, where a worker is often off its core, the bed
    /// moves to its one-worker loop by itself (33.6 s against 93.9 s before, 28.5 s on
    /// 1 thread); batch studies run one bed per core.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Iteration cap of the stop rule.
    #[arg(long, default_value_t = 20_000)]
    pub max_iterations: u64,
    /// Iterations per window of the stop rule.
    #[arg(long, default_value_t = 500)]
    pub window: u64,
    /// The packing fraction the stop rule watches: the bulk window (2 d above the
    /// floor), or the deep window (from 4 d), which waits for the upper layers to stop
    /// compacting (use it with --window 1000: windows of 500 are too short to see the
    /// creep of a cof-0 bed through the noise).
    #[arg(long, value_enum, default_value = "bulk", value_name = "WINDOW")]
    pub stop_on: StopMeasure,
    /// Compute every particle every iteration (no free-fall skip; same result, slower).
    #[arg(long)]
    pub no_skip: bool,
    /// Output folder (created).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Do not write bed.img and bed.pimg.
    #[arg(long)]
    pub no_image: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// Print the bed (grains per class, box) and estimated memory and time; run nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Keep the run's state in FILE (formats/checkpoint.md), written every
    /// --checkpoint-every seconds and removed once the outputs are written; when FILE
    /// exists, go on from it (it must be of this run: same options and engine). An
    /// interrupted run started again with the same command gives the same bed.
    #[arg(long, value_name = "FILE")]
    pub checkpoint: Option<PathBuf>,
    /// Wall seconds between two checkpoints.
    #[arg(long, value_name = "SECONDS", default_value_t = 300.0)]
    pub checkpoint_every: f64,
}

#[derive(Serialize)]
struct Grains {
    source: String,
    digitisation: &'static str,
    classes: Vec<cempack::pack::ClassCount>,
    /// Voxels of the PSD's grains below `--min-diameter` (one-voxel fines at least).
    excluded_voxels: u64,
    min_diameter: u32,
}

#[derive(Serialize)]
struct Summary<'a> {
    cempack_version: &'static str,
    command: &'static str,
    seed: u64,
    mode: &'static str,
    #[serde(rename = "box")]
    box_: [usize; 3],
    resolution_um: f64,
    particles: usize,
    grains: Grains,
    iterations: u64,
    stop_reason: cempack::pack::StopReason,
    moves: u64,
    moving_fraction: f64,
    #[serde(flatten)]
    measures: &'a cempack::pack::Measures,
    pair_entries: u64,
    image_dims: Option<[usize; 3]>,
    params: &'a PackParams,
    threads: usize,
    /// With `--checkpoint`: the iteration the run went on from.
    #[serde(skip_serializing_if = "Option::is_none")]
    resumed_from_iteration: Option<u64>,
    wall_seconds: f64,
}

fn parse_box(s: &str) -> anyhow::Result<(usize, usize, Option<usize>)> {
    let v: Vec<&str> = s.split(['x', 'X']).collect();
    let num = |t: &str| -> anyhow::Result<usize> {
        t.trim()
            .parse::<usize>()
            .ok()
            .filter(|&n| n > 0)
            .with_context(|| format!("--box {s}: `{t}` is not a positive integer"))
    };
    match v.len() {
        2 => Ok((num(v[0])?, num(v[1])?, None)),
        3 => Ok((num(v[0])?, num(v[1])?, Some(num(v[2])?))),
        _ => bail!("--box {s}: expected LXxLYxLZ or LXxLY"),
    }
}

/// The engine parameters of `a` (not validated), with `threads` workers.
pub fn params_of(a: &PackArgs, threads: usize) -> PackParams {
    let mut params = PackParams {
        mode: a.mode,
        cof: a.cof,
        ce: a.ce,
        sv: a.sv,
        gravity: a.gravity,
        vibration: a.vibration,
        gravity_exponent: a.gravity_exponent,
        seed: a.seed,
        free_fall_skip: !a.no_skip,
        threads,
        ..PackParams::default()
    };
    params.stop.max_iterations = a.max_iterations;
    params.stop.window = a.window;
    params.stop.measure = a.stop_on;
    if params.mode == Mode::Rsa {
        params.rsa_tries = 20_000;
    }
    params
}

pub fn run(a: PackArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    if let Some(n) = a.threads {
        if n == 0 {
            bail!("--threads must be at least 1");
        }
    }
    let threads = a.threads.unwrap_or(1);
    let mono = a.radius.is_some() || a.diameter.is_some();
    let rule = match a.digitisation {
        Some(rule) => rule,
        None if mono => Digitisation::Paper,
        None => Digitisation::Genmic,
    };
    let lib = GrainLibrary::new();
    // Size classes (shape size, share of the solid volume) and a label.
    let (shares, source): (Vec<(u32, f64)>, String) = if let Some(r) = a.radius {
        let size = match rule {
            Digitisation::Paper => r,
            Digitisation::Genmic => 2 * r + 1,
        };
        (vec![(size, 1.0)], format!("radius {r}"))
    } else if let Some(d) = a.diameter {
        let size = rule
            .size_for_diameter(d)
            .with_context(|| format!("--diameter {d} is too small for the {} rule", rule.name()))?;
        (vec![(size, 1.0)], format!("diameter {d}"))
    } else {
        let psd = a.psd.resolve(a.resolution_um, 200.0, "cement140", None)?;
        let classes = psd.classes(rule, a.resolution_um);
        (
            classes
                .iter()
                .map(|&(d, f)| (rule.size_for_diameter(d).unwrap_or(0), f))
                .collect(),
            a.psd.label(),
        )
    };
    if shares.is_empty() || shares.iter().all(|c| c.0 == 0) {
        bail!(
            "the size distribution has no grain of 2 voxels or more at {} um/voxel",
            a.resolution_um
        );
    }
    let vol_mean: f64 = {
        let (mut vd, mut v) = (0.0, 0.0);
        for &(s, f) in shares.iter().filter(|c| c.0 > 0) {
            vd += f * rule.diameter_of(s) as f64;
            v += f;
        }
        vd / v
    };
    let (lx, ly, lz) = match &a.box_ {
        Some(s) => parse_box(s)?,
        None => {
            let l = (20.0 * vol_mean).ceil() as usize;
            (l, l, None)
        }
    };
    // Grain counts.
    let mut fines_dropped = 0u64;
    let classes: Vec<GrainClass> = if mono {
        let size = shares[0].0;
        let v = lib.get(rule, size).volume();
        let count = match (a.count, a.bed_height) {
            (Some(n), _) => n,
            (None, Some(h)) => ((h * lx * ly) as f64 * 0.6 / v as f64).round() as usize,
            (None, None) => bail!("give --count N or --bed-height H"),
        };
        vec![GrainClass { size, count }]
    } else {
        if a.count.is_some() {
            bail!("--count is for mono-sized grains; give --bed-height H with a PSD");
        }
        let h = a.bed_height.context("give --bed-height H with a PSD")?;
        let target = ((h * lx * ly) as f64 * 0.6).round() as u64;
        let with_d: Vec<(u32, f64)> = shares
            .iter()
            .map(|&(s, f)| (if s == 0 { 1 } else { rule.diameter_of(s) }, f))
            .collect();
        let plan = cempack::psd::plan_counts(&with_d, rule, target, &lib);
        let mut out = Vec::new();
        for c in plan {
            if c.size == 0 || c.diameter < a.min_diameter {
                fines_dropped += c.count as u64 * c.voxels_each as u64;
            } else if c.count > 0 {
                out.push(GrainClass {
                    size: c.size,
                    count: c.count,
                });
            }
        }
        out
    };
    let solid: u64 = classes
        .iter()
        .map(|c| c.count as u64 * lib.get(rule, c.size).volume() as u64)
        .sum();
    let lz =
        lz.unwrap_or_else(|| ((solid as f64 / (lx * ly) as f64 / 0.05).ceil() as usize).max(8));
    let spec = BedSpec {
        dims: [lx, ly, lz],
        resolution_um: a.resolution_um,
        digitisation: rule,
        classes,
    };
    if a.dry_run {
        let grains: usize = spec.classes.iter().map(|c| c.count).sum();
        println!(
            "box {}x{}x{} at {} um/voxel, {} grains ({} solid voxels)",
            spec.dims[0], spec.dims[1], spec.dims[2], spec.resolution_um, grains, solid
        );
        for c in &spec.classes {
            println!(
                "  size {:>3} (d = {:>3} voxels): {:>7} grains x {:>7} voxels",
                c.size,
                rule.diameter_of(c.size),
                c.count,
                lib.volume(rule, c.size)
            );
        }
        // Engine state is a few hundred bytes per grain plus the pair cache; the images
        // of the bed are written from the particle list (5 bytes per voxel up to the top).
        let bed_voxels = (spec.dims[0] * spec.dims[1]) as f64
            * (solid as f64 / (spec.dims[0] * spec.dims[1]) as f64 / 0.5);
        let mem = 12e6 + grains as f64 * 2e3 + if a.no_image { 0.0 } else { bed_voxels * 5.0 };
        // Measured: 2-5 us per grain-iteration (reports/engine-fig7.md); the cap bounds it.
        let secs = grains as f64 * a.max_iterations as f64 * 3e-6;
        println!(
            "estimated peak memory {:.0} MB; time at most ~{:.0} s (the {}-iteration cap at ~3 us per grain-iteration; settled beds stop earlier)",
            mem / 1e6,
            secs,
            a.max_iterations
        );
        return Ok(());
    }
    let params = params_of(&a, threads);
    params.validate()?;
    let every = cempack::pack::checkpoint::interval(a.checkpoint_every)?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create the output folder {}", a.out.display()))?;
    if let Some(file) = &a.checkpoint {
        cempack::export::check_writable(file, true)?;
    }
    let bar = Bar::new(a.quiet);
    let (result, resumed_from, earlier_seconds) = match &a.checkpoint {
        None => (cempack::pack::run(&params, &spec, &bar), None, 0.0),
        Some(file) => {
            let t0 = Instant::now();
            match cempack::pack::checkpoint::run(&params, &spec, &bar, file, every, true) {
                Ok(d) => {
                    let earlier = (d.seconds - t0.elapsed().as_secs_f64()).max(0.0);
                    (Ok(d.result), d.resumed_from, earlier)
                }
                Err(e) => (Err(e), None, 0.0),
            }
        }
    };
    bar.finish();
    let result = result?;
    let image_dims = if a.no_image {
        None
    } else {
        let (img, pimg) = result.bed_images();
        let opts = cempack::io::vcctl::WriteOptions::default();
        cempack::io::atomic::write_file(&a.out.join("bed.img"), |w| {
            cempack::io::vcctl::write_img(w, &img, opts)
        })?;
        cempack::io::atomic::write_file(&a.out.join("bed.pimg"), |w| {
            cempack::io::vcctl::write_pimg(w, &pimg, opts)
        })?;
        Some(img.lattice.dims)
    };
    cempack::io::atomic::write_file(&a.out.join("bed.particles.csv"), |w| {
        cempack::io::particles::write(w, &result.particles)
    })?;
    let summary = Summary {
        cempack_version: cempack::VERSION,
        command: "pack",
        seed: a.seed,
        mode: params.mode.name(),
        box_: spec.dims,
        resolution_um: a.resolution_um,
        particles: result.particles.len(),
        grains: Grains {
            source,
            digitisation: rule.name(),
            classes: result.classes.clone(),
            excluded_voxels: fines_dropped,
            min_diameter: a.min_diameter.max(2),
        },
        iterations: result.iterations,
        stop_reason: result.stop_reason,
        moves: result.moves,
        moving_fraction: result.moving_fraction,
        measures: &result.measures,
        pair_entries: result.pair_entries,
        image_dims,
        params: &params,
        threads,
        resumed_from_iteration: resumed_from,
        wall_seconds: earlier_seconds + started.elapsed().as_secs_f64(),
    };
    cempack::io::atomic::write_file(&a.out.join("bed.json"), |w| {
        serde_json::to_writer_pretty(&mut *w, &summary)
            .map_err(|e| cempack::Error::invalid("bed.json", e.to_string()))?;
        use std::io::Write;
        writeln!(w)?;
        Ok(())
    })?;
    // Every output is written: the run's checkpoint is no longer needed.
    if let Some(file) = &a.checkpoint {
        cempack::pack::checkpoint::remove(file)?;
    }
    if !a.quiet {
        let m = &result.measures;
        eprintln!(
            "pack: {} grains, {} iterations ({:?}), bulk phi {:.4} (deep {:.4}), Z {:.2}, {:.1} s",
            result.particles.len(),
            result.iterations,
            result.stop_reason,
            m.packing_fraction_bulk,
            m.packing_fraction_deep,
            m.coordination_mean,
            started.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
