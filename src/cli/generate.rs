//! `cempack generate`: PSD and w/c in, `.img`, `.pimg`, particle list and summary out.

use super::config_file;
use super::progress::Bar;
use super::psd_args::PsdArgs;
use anyhow::{bail, Context};
use cempack::generate::{self, Job, Method, OutputSpec};
use cempack::grain::Digitisation;
use cempack::io::vcctl::{IdScheme, VoxelOrder, WriteOptions};
use cempack::mix::{parse_phase_arg, PhaseSpec, Target};
use cempack::place::RsaParams;
use cempack::{phase, Lattice};
use clap::{Args, CommandFactory, Parser};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of `cempack generate`.
#[derive(Debug, Clone, Args, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
#[command(args_override_self = true)]
pub struct GenerateArgs {
    #[command(flatten)]
    #[serde(flatten)]
    pub psd: PsdArgs,
    /// Water/solids mass ratio [default: 0.40 when no target is given].
    #[arg(long, value_name = "W", group = "target")]
    pub wc: Option<f64>,
    /// Solid volume fraction of the box instead of --wc.
    #[arg(long, value_name = "S", group = "target")]
    pub solid_fraction: Option<f64>,
    /// Porosity (pore volume fraction) instead of --wc.
    #[arg(long, value_name = "P", group = "target")]
    pub porosity: Option<f64>,
    /// Another solid phase, NAME:FRACTION[:PSD]: volume fraction of the solids, PSD a
    /// file or built-in name (default: the cement's). Repeatable. Names: gypsum,
    /// hemihydrate, anhydrite, silica-fume, inert, slag, fly-ash, caco3, free-lime.
    #[arg(long, value_name = "NAME:FRACTION[:PSD]")]
    pub phase: Vec<String>,
    /// Fold the PSD volume above this diameter into particles of this diameter (for boxes
    /// smaller than the coarsest grains; reported in the summary's warnings).
    #[arg(long, value_name = "UM")]
    pub max_diameter_um: Option<f64>,
    /// Box size: N (a cube) or NXxNYxNZ, in voxels.
    #[arg(long, value_name = "N|NXxNYxNZ", default_value = "100")]
    pub size: String,
    /// Micrometres per voxel.
    #[arg(long, value_name = "UM", default_value_t = 1.0)]
    pub resolution: f64,
    /// Sphere digitisation: genmic (integer diameters, as VCCTL) or paper (Eq. 1, radii).
    #[arg(long, value_enum, default_value_t = Digitisation::Genmic)]
    pub digitisation: Digitisation,
    /// Placement method: `auto` packs with the engine when a calibration table reaches the
    /// target and places by RSA when the target is looser than the table's loosest bed.
    #[arg(long, value_enum, default_value_t = Method::Auto)]
    pub method: Method,
    /// With --method pack: this friction coefficient, no table and no refinement.
    #[arg(long, value_name = "C")]
    pub cof: Option<f64>,
    /// Calibration table for --method pack/auto (from `cempack calibrate` or a cache)
    /// [default: the built-in table for the grains, else the cache, else calibrate now].
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<PathBuf>,
    /// Folder of the tables calibrated on the fly [default: $XDG_CACHE_HOME/cempack or
    /// ~/.cache/cempack].
    #[arg(
        long,
        value_name = "DIR",
        env = "CEMPACK_CACHE",
        hide_env_values = true
    )]
    #[serde(skip)]
    pub calibration_cache: Option<PathBuf>,
    /// Smallest nominal diameter (voxels) the engine packs; smaller grains and the
    /// one-voxel fines are added by RSA into the pores of the cut box.
    #[arg(long, value_name = "D", default_value_t = 5)]
    pub pack_min_diameter: u32,
    /// Largest accepted distance of the achieved solid fraction from the target
    /// (--method pack); further, cof is refined on fresh runs.
    #[arg(long, value_name = "T", default_value_t = 0.005)]
    pub tolerance: f64,
    /// Most packing runs of one --method pack generation (the first included).
    #[arg(long, value_name = "N", default_value_t = 6)]
    pub pack_rounds: u32,
    /// Minimum gap between particles in voxels (0-2).
    #[arg(long, value_name = "VOXELS", default_value_t = 0)]
    pub dispersion: u32,
    /// Positions tried per particle before RSA gives up.
    #[arg(long, value_name = "N", default_value_t = 1_000_000)]
    pub max_tries: u64,
    /// Report particles RSA cannot place in the summary instead of failing.
    #[arg(long)]
    pub allow_shortfall: bool,
    /// Give all one-voxel fines of a phase one particle id (keeps ids <= 32,767 for disrealnew).
    #[arg(long)]
    pub fines_share_id: bool,
    /// Voxel order of the written images.
    #[arg(long, value_enum, default_value_t = VoxelOrder::ZFastest)]
    pub order: VoxelOrder,
    /// Phase and particle numbering of the written images.
    #[arg(long, value_enum, default_value_t = IdScheme::Vcctl)]
    pub ids: IdScheme,
    /// Also write these exports beside the .img: vti, vtk, raw (with .mhd and .json), npy,
    /// tiff, vtp (the particle list as points), comma separated.
    #[arg(long, value_name = "FORMATS")]
    pub export: Option<String>,
    /// Export a solid/pore mask (1/0) instead of phase ids, with these solid phases
    /// (names or ids, comma separated; `all` = every non-pore phase).
    #[arg(long, value_name = "PHASES")]
    pub export_solid: Option<String>,
    /// Distribute the clinker phases (C3S, C2S, C3A, C4AF, alkali sulfates) over the
    /// cement with the built-in data of this cement (cement140).
    #[arg(long, value_name = "NAME", conflicts_with_all = ["pfc", "correlation"])]
    pub clinker: Option<String>,
    /// Clinker phase fractions (.pfc) for the distribution, with --correlation.
    #[arg(long, value_name = "FILE", requires = "correlation")]
    pub pfc: Option<PathBuf>,
    /// Root of the correlation files (ROOT.sil, ROOT.c3s, ROOT.c3a|.c4f ...), with --pfc.
    #[arg(long, value_name = "ROOT", requires = "pfc")]
    pub correlation: Option<PathBuf>,
    /// Also write PNG slices (xy, xz, yz through the centre) and the solid-fraction
    /// profile (SVG) beside the image.
    #[arg(long)]
    pub render: bool,
    /// Master seed (recorded in the summary).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "cempack-out")]
    pub out: PathBuf,
    /// Stem of the output files.
    #[arg(long, default_value = "microstructure")]
    pub name: String,
    /// TOML file setting any of these options (keys are the flags without dashes);
    /// flags on the command line override it.
    #[arg(long, value_name = "FILE.toml")]
    #[serde(skip)]
    pub config: Option<PathBuf>,
    /// Refuse the job if its estimated peak memory exceeds this (e.g. 8G) [default: the
    /// memory available now].
    #[arg(long, value_name = "SIZE")]
    pub max_memory: Option<String>,
    /// Worker threads (RSA itself is sequential; the outputs are the same for any count).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Overwrite existing outputs.
    #[arg(long)]
    #[serde(skip)]
    pub force: bool,
    /// Print the plan (voxel targets, particle counts, memory) and write nothing.
    #[arg(long)]
    #[serde(skip)]
    pub dry_run: bool,
    /// Print the summary JSON on stdout.
    #[arg(long)]
    #[serde(skip)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short)]
    #[serde(skip)]
    pub quiet: bool,
}

#[derive(Parser)]
#[command(name = "generate")]
struct Reparse {
    #[command(flatten)]
    args: GenerateArgs,
}

/// Parse `N` or `NXxNYxNZ`.
pub fn parse_size(s: &str) -> anyhow::Result<[usize; 3]> {
    let parts: Vec<&str> = s.split(['x', 'X']).collect();
    let nums: Vec<usize> = parts
        .iter()
        .map(|p| p.trim().parse::<usize>().ok().filter(|&n| n > 0))
        .collect::<Option<Vec<_>>>()
        .with_context(|| {
            format!("invalid --size `{s}`: expected N or NXxNYxNZ with positive integers")
        })?;
    match nums.as_slice() {
        [n] => Ok([*n; 3]),
        [a, b, c] => Ok([*a, *b, *c]),
        _ => bail!("invalid --size `{s}`: expected N or NXxNYxNZ"),
    }
}

/// Apply `--config`: re-parse with the file's arguments before the command line's.
fn with_config(a: GenerateArgs) -> anyhow::Result<(GenerateArgs, Option<PathBuf>)> {
    let Some(cfg) = a.config.clone() else {
        return Ok((a, None));
    };
    let known = config_file::long_flags(&Reparse::command());
    let mut argv = vec!["generate".to_string()];
    argv.extend(config_file::to_args(&cfg, &known)?);
    let cli: Vec<String> = std::env::args().collect();
    let pos = cli
        .iter()
        .position(|s| s == "generate")
        .map(|p| p + 1)
        .unwrap_or(cli.len());
    argv.extend(cli[pos..].iter().cloned());
    let merged =
        Reparse::try_parse_from(argv).map_err(|e| anyhow::anyhow!("{}: {e}", cfg.display()))?;
    let base = cfg.parent().map(Path::to_path_buf);
    Ok((merged.args, base))
}

/// Build the library job from the options.
pub fn job_from(a: &GenerateArgs, base: Option<&Path>) -> anyhow::Result<Job> {
    let dims = parse_size(&a.size)?;
    if !(a.resolution.is_finite() && a.resolution > 0.0) {
        bail!(
            "invalid --resolution {}: must be a positive number of um per voxel",
            a.resolution
        );
    }
    let max_um = dims.iter().copied().min().unwrap_or(1) as f64 * a.resolution * 4.0;
    let rule = a.digitisation;
    let cement_psd = a.psd.resolve(a.resolution, max_um, "cement140", base)?;
    let mut phases = vec![PhaseSpec {
        phase: phase::C3S,
        fraction: 1.0,
        density: phase::info(phase::C3S).map(|p| p.density).unwrap_or(3.15),
        psd: cement_psd.clone(),
        psd_label: a.psd.label(),
    }];
    for s in &a.phase {
        let (id, f, psd_name) = parse_phase_arg(s)?;
        if phases.iter().any(|p| p.phase == id) {
            bail!("invalid --phase `{s}`: {} is given twice", phase::name(id));
        }
        let psd = if psd_name == "cement" {
            cement_psd.clone()
        } else {
            PsdArgs {
                psd: Some(psd_name.clone()),
                ..Default::default()
            }
            .resolve(a.resolution, max_um, "cement140", base)?
        };
        phases[0].fraction -= f;
        phases.push(PhaseSpec {
            phase: id,
            fraction: f,
            density: phase::info(id).map(|p| p.density).unwrap_or(2.65),
            psd,
            psd_label: psd_name,
        });
    }
    if phases[0].fraction <= 0.0 {
        bail!(
            "invalid --phase: the other phases take {:.4} of the solids, leaving no cement",
            1.0 - phases[0].fraction
        );
    }
    let target = match (a.wc, a.solid_fraction, a.porosity) {
        (Some(w), _, _) => Target::Wc(w),
        (_, Some(s), _) => Target::SolidFraction(s),
        (_, _, Some(p)) => Target::Porosity(p),
        _ => Target::Wc(0.40),
    };
    if a.threads == 0 {
        bail!("invalid --threads 0: must be at least 1");
    }
    Ok(Job {
        phases,
        target,
        lattice: Lattice::periodic(dims, a.resolution),
        digitisation: rule,
        rsa: RsaParams {
            dispersion: a.dispersion,
            max_tries: a.max_tries,
            allow_shortfall: a.allow_shortfall,
            fines_share_id: a.fines_share_id,
        },
        seed: a.seed,
        max_diameter_um: a.max_diameter_um,
    })
}

/// The resolved options as recorded in the summary.
fn resolved_config(a: &GenerateArgs, job: &Job) -> serde_json::Value {
    let mut v = serde_json::to_value(a).unwrap_or_default();
    if let Some(m) = v.as_object_mut() {
        if a.psd.is_empty() {
            m.insert("psd".into(), "cement140".into());
        }
        if a.wc.is_none() && a.solid_fraction.is_none() && a.porosity.is_none() {
            m.insert("wc".into(), 0.40.into());
        }
        m.insert("dims".into(), serde_json::json!(job.lattice.dims));
        m.retain(|_, v| !v.is_null());
    }
    v
}

/// The output spec of the options.
fn output_spec(a: &GenerateArgs) -> OutputSpec {
    OutputSpec {
        dir: a.out.clone(),
        name: a.name.clone(),
        write: WriteOptions {
            order: a.order,
            ids: a.ids,
        },
        force: a.force,
    }
}

/// Parse a memory size: `800M`, `8G`, `1.5GiB`, or bytes.
pub fn parse_memory(s: &str) -> anyhow::Result<u64> {
    let t = s.trim().to_ascii_uppercase();
    let t = t.trim_end_matches("IB").trim_end_matches('B');
    let (num, mult) = match t.chars().last() {
        Some('K') => (&t[..t.len() - 1], 1u64 << 10),
        Some('M') => (&t[..t.len() - 1], 1 << 20),
        Some('G') => (&t[..t.len() - 1], 1 << 30),
        Some('T') => (&t[..t.len() - 1], 1 << 40),
        _ => (t, 1),
    };
    let v: f64 = num
        .trim()
        .parse()
        .with_context(|| format!("invalid memory size `{s}`: expected e.g. 800M, 8G"))?;
    if !(v.is_finite() && v > 0.0) {
        bail!("invalid memory size `{s}`: must be positive");
    }
    Ok((v * mult as f64) as u64)
}

/// Memory the machine has available now (MemAvailable of /proc/meminfo), if known.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Refuse a job whose estimated peak memory exceeds `--max-memory` (default: what the
/// machine has available), before anything large is allocated.
fn check_memory(a: &GenerateArgs, job: &Job) -> anyhow::Result<()> {
    let est = generate::estimate(job)?;
    let limit = match &a.max_memory {
        Some(s) => Some(parse_memory(s)?),
        None => available_memory(),
    };
    if let Some(limit) = limit {
        if est.peak_bytes > limit {
            bail!(
                "the job needs about {:.2} GB of memory (estimated) but --max-memory allows {:.2} GB{}; use a smaller --size",
                est.peak_bytes as f64 / 1e9,
                limit as f64 / 1e9,
                if a.max_memory.is_none() { " (the memory available now)" } else { "" }
            );
        }
    }
    Ok(())
}

/// Run one generation from resolved options and return its summary. `record_dir` is
/// the folder the outputs will finally live in, when it differs from `--out` (batch
/// jobs write into a temporary folder that is renamed when complete).
pub fn execute(
    a: &GenerateArgs,
    base: Option<&Path>,
    progress: &dyn cempack::progress::Progress,
    record_dir: Option<&Path>,
) -> anyhow::Result<cempack::summary::Summary> {
    let start = Instant::now();
    let job = job_from(a, base)?;
    let out = output_spec(a);
    if out.write.ids == IdScheme::Cemhyd3d && job.lattice.dims != [100, 100, 100] {
        bail!("--ids cemhyd3d needs --size 100: CEMHYD3D 3.0 reads only 100x100x100 images");
    }
    check_memory(a, &job)?;
    // Exports are checked before the run, so a bad path fails at once.
    let formats = match &a.export {
        Some(list) => cempack::export::Format::parse_list(list)?,
        None => vec![],
    };
    let export_opts = cempack::export::ExportOptions {
        seed: Some(job.seed),
        values: match a.export_solid.as_deref() {
            None => cempack::export::VoxelValues::Phase,
            Some("all") => cempack::export::VoxelValues::Solid(Default::default()),
            Some(list) => {
                cempack::export::VoxelValues::Solid(cempack::export::SolidPhases::parse(list)?)
            }
        },
        ..Default::default()
    };
    let export_path =
        |f: cempack::export::Format| out.dir.join(format!("{}.{}", out.name, f.extension()));
    for &f in &formats {
        cempack::export::check_output_with(f, &export_path(f), a.force, &export_opts)?;
    }
    let clinker = if a.clinker.is_some() || a.pfc.is_some() {
        Some(super::distribute::clinker_data(
            a.clinker.as_deref(),
            a.pfc.as_deref(),
            a.correlation.as_deref(),
        )?)
    } else {
        None
    };
    out.check()?;
    let (mut g, method_reason, packing) = match a.method {
        Method::Rsa => (generate::run(&job, progress)?, None, None),
        Method::Pack | Method::Auto => pack_or_auto(a, &job, progress)?,
    };
    let clinker_report = match &clinker {
        Some(data) => Some(cempack::clinker::distribute_with_particles(
            &mut g.placement.phases,
            &g.placement.particles_image,
            data,
            cempack::rng::derive_seed(job.seed, "clinker"),
            progress,
        )?),
        None => None,
    };
    generate::write_images(&g, &out, a.threads)?;
    let mut exported = Vec::new();
    for &f in &formats {
        let files = if f == cempack::export::Format::Vtp {
            cempack::export::write_particles(
                &export_path(f),
                &g.placement.particles,
                job.lattice.resolution_um,
                &export_opts,
            )?
        } else {
            cempack::export::write(
                f,
                &export_path(f),
                &g.placement.phases,
                Some(&g.placement.particles_image),
                &export_opts,
            )?
        };
        exported.extend(files);
    }
    if a.render {
        exported.extend(cempack::render::write_pictures(
            &g.placement.phases,
            &out.dir,
            &out.name,
            &[],
            4,
        )?);
    }
    let shown = OutputSpec {
        dir: record_dir
            .map(Path::to_path_buf)
            .unwrap_or_else(|| out.dir.clone()),
        ..out.clone()
    };
    let mut paths: Vec<String> = shown
        .paths()
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    for f in &exported {
        if let Some(name) = f.file_name() {
            paths.push(shown.dir.join(name).display().to_string());
        }
    }
    let mut config = resolved_config(a, &job);
    if let (Some(m), Some(d)) = (config.as_object_mut(), record_dir) {
        m.insert("out".into(), d.display().to_string().into());
    }
    let mut summary = generate::summarize(&g, config, paths, start.elapsed().as_secs_f64());
    summary.clinker = clinker_report.map(|r| serde_json::to_value(r).unwrap_or_default());
    if let Some(p) = &packing {
        summary.method = "pack".into();
        summary.warnings.push(format!(
            "z is not periodic: the box was cut from z = {} to {} of a bed walled at the bottom and top (x and y are periodic)",
            p.cut_z[0], p.cut_z[1]
        ));
        let miss = (summary.solid_fraction - p.solid_fraction_target).abs();
        if miss > p.tolerance && p.table.is_none() {
            summary.warnings.push(format!(
                "the achieved solid fraction {:.4} is {miss:.4} from the target {:.4} at the given --cof {}",
                summary.solid_fraction, p.solid_fraction_target, p.cof_used
            ));
        } else if miss > p.tolerance {
            summary.warnings.push(format!(
                "the achieved solid fraction {:.4} is {miss:.4} from the target {:.4} after {} packing runs (tolerance {}); allow more with --pack-rounds",
                summary.solid_fraction, p.solid_fraction_target, p.rounds.len(), p.tolerance
            ));
        }
    }
    summary.method_reason = method_reason;
    summary.packing = packing;
    generate::write_summary(&out.paths()[3], &summary)?;
    Ok(summary)
}

/// The folder of tables calibrated on the fly: `--calibration-cache` (or
/// `CEMPACK_CACHE`), else `$XDG_CACHE_HOME/cempack`, else `~/.cache/cempack`, else
/// `OUT/.cempack-cache`.
fn cache_dir(a: &GenerateArgs) -> PathBuf {
    if let Some(d) = &a.calibration_cache {
        return d.clone();
    }
    if let Some(x) = std::env::var_os("XDG_CACHE_HOME").filter(|x| !x.is_empty()) {
        return PathBuf::from(x).join("cempack");
    }
    if let Some(h) = std::env::var_os("HOME").filter(|x| !x.is_empty()) {
        return PathBuf::from(h).join(".cache").join("cempack");
    }
    a.out.join(".cempack-cache")
}

/// `--method pack` or `auto`: find (or make) the table, choose, pack.
fn pack_or_auto(
    a: &GenerateArgs,
    job: &Job,
    progress: &dyn cempack::progress::Progress,
) -> anyhow::Result<(
    generate::Generated,
    Option<String>,
    Option<cempack::packed::PackReport>,
)> {
    use cempack::packed::{self, CofSource, PackMethod, TableOrigin};
    if !(a.tolerance.is_finite() && a.tolerance > 0.0) {
        bail!(
            "invalid --tolerance {}: must be a positive number",
            a.tolerance
        );
    }
    if a.pack_rounds == 0 {
        bail!("--pack-rounds must be at least 1");
    }
    let mut m = PackMethod::new(CofSource::Fixed(0.0));
    m.min_diameter = a.pack_min_diameter;
    m.tolerance = a.tolerance;
    m.max_rounds = a.pack_rounds;
    if let Some(c) = a.cof {
        if a.method == Method::Auto {
            bail!("--cof fixes the packing: use it with --method pack");
        }
        if !(c.is_finite() && c >= 0.0) {
            bail!("invalid --cof {c}: must be a non-negative number");
        }
        m.cof = CofSource::Fixed(c);
        let (g, r) = packed::run(job, &m, format!("pack at the given cof {c}"), progress)?;
        return Ok((g, Some(r.method_reason.clone()), Some(r)));
    }
    let cache = cache_dir(a);
    let (table, origin) = match packed::find_table(job, &m, a.calibration.as_deref(), Some(&cache))?
    {
        Some(found) => found,
        None => {
            if !a.quiet {
                eprintln!(
                    "no calibration table for these grains: calibrating the engine now ({} runs on a {}x{} bed; cached in {})",
                    packed::CALIBRATION_COFS.len(),
                    job.lattice.dims[0],
                    job.lattice.dims[1],
                    cache.display()
                );
            }
            let t = packed::calibrate_for(job, &m, &a.psd.label(), &packed::CALIBRATION_SEEDS)?;
            let p = packed::store_table(job, &m, &t, &cache)?;
            (t, TableOrigin::Calibrated(p))
        }
    };
    let reason = if a.method == Method::Auto {
        let (pack, why) = packed::choose(job, &table, m.min_diameter)?;
        if !pack {
            return Ok((
                generate::run(job, progress)?,
                Some(format!("{why} (table: {origin})")),
                None,
            ));
        }
        format!("{why} (table: {origin})")
    } else {
        format!("pack (table: {origin})")
    };
    m.cof = CofSource::Table(Box::new(table), origin.to_string());
    let (g, r) = packed::run(job, &m, reason.clone(), progress)?;
    Ok((g, Some(reason), Some(r)))
}

pub fn run(a: GenerateArgs) -> anyhow::Result<()> {
    let (a, base) = with_config(a)?;
    if a.dry_run {
        let job = job_from(&a, base.as_deref())?;
        dry_run(&job)?;
        if a.method != Method::Rsa && a.cof.is_none() {
            let mut m = cempack::packed::PackMethod::new(cempack::packed::CofSource::Fixed(0.0));
            m.min_diameter = a.pack_min_diameter;
            match cempack::packed::find_table(&job, &m, a.calibration.as_deref(), Some(&cache_dir(&a)))? {
                Some((t, origin)) => {
                    let (lo, hi) = t.range();
                    println!(
                        "method {}: calibration table {origin}, packed fraction {lo:.4} to {hi:.4}",
                        format!("{:?}", a.method).to_lowercase()
                    );
                    if a.method == Method::Auto {
                        let (pack, why) = cempack::packed::choose(&job, &t, m.min_diameter)?;
                        println!("{} {why}", if pack { "packs:" } else { "no packing:" });
                    }
                }
                None => println!(
                    "method {}: no calibration table for these grains; the run calibrates first ({} engine runs)",
                    format!("{:?}", a.method).to_lowercase(),
                    cempack::packed::CALIBRATION_COFS.len()
                ),
            }
        }
        return Ok(());
    }
    let bar = Bar::new(a.quiet || a.json);
    let summary = execute(&a, base.as_deref(), &bar, None);
    bar.finish();
    let summary = summary?;
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else if !a.quiet {
        eprintln!(
            "wrote {} ({}x{}x{}, solid fraction {:.4}, w/c {:.3}, {} particles, seed {}) in {:.2} s",
            a.out.join(&a.name).display(),
            summary.dims[0],
            summary.dims[1],
            summary.dims[2],
            summary.solid_fraction,
            summary.wc_ratio,
            summary.particles,
            summary.seed,
            summary.wall_seconds
        );
    }
    Ok(())
}

fn dry_run(job: &Job) -> anyhow::Result<()> {
    let lib = cempack::GrainLibrary::new();
    let plan = generate::plan(job, &lib)?;
    let solid = generate::solid_fraction_of(job)?;
    let n = job.lattice.len();
    println!(
        "box {}x{}x{} at {} um/voxel ({} voxels), solid fraction target {:.4}",
        job.lattice.dims[0],
        job.lattice.dims[1],
        job.lattice.dims[2],
        job.lattice.resolution_um,
        n,
        solid
    );
    let mut particles = 0usize;
    for p in &plan {
        println!(
            "phase {} ({}): {} voxels",
            p.phase,
            phase::name(p.phase),
            p.target_voxels
        );
        for c in &p.classes {
            particles += c.count;
            println!(
                "  d={:>3} voxels  {:>8} particles x {:>7} voxels  requested {:.4}  achieved {:.4}",
                c.diameter, c.count, c.voxels_each, c.requested_fraction, c.achieved_fraction
            );
        }
    }
    let est = generate::estimate(job)?;
    println!(
        "{particles} particles; estimated peak memory {:.0} MB, time {:.1} s (2-core reference machine)",
        est.peak_bytes as f64 / 1e6,
        est.seconds
    );
    Ok(())
}
