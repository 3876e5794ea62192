//! One generation job from its options to the written files and the summary.

use super::options::{bad, parse_memory, parse_size, GenerateOptions};
use crate::clinker::ClinkerData;
use crate::error::{Error, Result};
use crate::export::{self, ExportOptions, Format, SolidPhases, VoxelValues};
use crate::generate::{self, Generated, Job, Method, OutputSpec};
use crate::io::output_set::OutputSet;
use crate::io::vcctl::{IdScheme, WriteOptions};
use crate::mix::{parse_phase_arg, PhaseSpec, Target};
use crate::pack_method::{self, CofSource, PackMethod, PackReport, TableOrigin};
use crate::progress::Progress;
use crate::rsa::RsaParams;
use crate::summary::Summary;
use crate::{phase, Lattice};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Where a job runs: what it reports progress to and the folders it resolves against.
pub struct Context<'a> {
    /// Receives progress and notes (the calibration started on the fly).
    pub progress: &'a dyn Progress,
    /// Folder that relative PSD file names are resolved against (a config file's).
    pub base: Option<PathBuf>,
    /// The folder the outputs finally live in, when it differs from the options' `out`
    /// (batch jobs write into a staging folder renamed when complete).
    pub record_dir: Option<PathBuf>,
}

impl<'a> Context<'a> {
    /// A context reporting to `progress`, resolving nothing.
    pub fn new(progress: &'a dyn Progress) -> Self {
        Context {
            progress,
            base: None,
            record_dir: None,
        }
    }
}

/// What a job wrote and its summary.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The summary, as written to `<name>.json`.
    pub summary: Summary,
    /// Every file written, as recorded in the summary.
    pub outputs: Vec<String>,
}

/// The folder of tables calibrated on the fly: `calibration-cache` (or `CEMPACK_CACHE`),
/// else `$XDG_CACHE_HOME/cempack`, else `~/.cache/cempack`, else `OUT/.cempack-cache`.
pub fn cache_dir(o: &GenerateOptions) -> PathBuf {
    if let Some(d) = &o.calibration_cache {
        return d.clone();
    }
    if let Some(x) = std::env::var_os("XDG_CACHE_HOME").filter(|x| !x.is_empty()) {
        return PathBuf::from(x).join("cempack");
    }
    if let Some(h) = std::env::var_os("HOME").filter(|x| !x.is_empty()) {
        return PathBuf::from(h).join(".cache").join("cempack");
    }
    o.out.join(".cempack-cache")
}

/// The resolved job of the options: the mix with its PSDs, the target, the box.
///
/// ```
/// let job = cempack::pipeline::job_of(&Default::default(), None).unwrap();
/// assert_eq!(job.lattice.dims, [100, 100, 100]);
/// ```
pub fn job_of(o: &GenerateOptions, base: Option<&Path>) -> Result<Job> {
    o.validate()?;
    let dims = parse_size(&o.size)?;
    let max_um = dims.iter().copied().min().unwrap_or(1) as f64 * o.resolution_um * 4.0;
    let cement_psd = o.psd_options().resolve(o.resolution_um, max_um, base)?;
    let cement = cement_of(o)?;
    let mut others: Vec<PhaseSpec> = Vec::new();
    for s in &o.phase {
        let (id, f, psd_name) = parse_phase_arg(s)?;
        if id == phase::C3S || others.iter().any(|p| p.phase == id) {
            return Err(Error::invalid(
                format!("--phase `{s}`"),
                format!("{} is given twice", phase::name(id)),
            ));
        }
        let psd = if psd_name == "cement" {
            cement_psd.clone()
        } else {
            super::PsdOptions {
                psd: Some(psd_name.clone()),
                ..Default::default()
            }
            .resolve(o.resolution_um, max_um, base)?
        };
        others.push(PhaseSpec {
            phase: id,
            fraction: f,
            density: phase::info(id).map(|p| p.density).unwrap_or(2.65),
            psd,
            psd_label: psd_name,
        });
    }
    // The cement (clinker and its default sulfates) takes what the other phases leave.
    let share = 1.0 - others.iter().map(|p| p.fraction).sum::<f64>();
    if share <= 0.0 {
        return Err(Error::invalid(
            "--phase",
            format!(
                "the other phases take {:.4} of the solids, leaving no cement",
                1.0 - share
            ),
        ));
    }
    let rho_clinker = match &cement.clinker {
        Some((d, _)) => crate::mix::clinker_density(&d.fractions),
        None => crate::mix::density(phase::C3S),
    };
    let (clinker_vol, sulfate_vols) =
        crate::mix::cement_volume_fractions(rho_clinker, &cement.sulfates)?;
    let mut phases = vec![PhaseSpec {
        phase: phase::C3S,
        fraction: share * clinker_vol,
        density: rho_clinker,
        psd: cement_psd.clone(),
        psd_label: o.psd_options().label(),
    }];
    for (id, v) in sulfate_vols {
        phases.push(PhaseSpec {
            phase: id,
            fraction: share * v,
            density: crate::mix::density(id),
            psd: cement_psd.clone(),
            psd_label: "cement".into(),
        });
    }
    phases.extend(others);
    let target = match (o.wc, o.solid_fraction, o.porosity) {
        (Some(w), _, _) => Target::Wc(w),
        (_, Some(s), _) => Target::SolidFraction(s),
        (_, _, Some(p)) => Target::Porosity(p),
        _ => Target::Wc(0.40),
    };
    Ok(Job {
        phases,
        target,
        lattice: Lattice::periodic(dims, o.resolution_um),
        digitisation: o.digitisation,
        rsa: RsaParams {
            dispersion: o.dispersion,
            max_tries: o.max_tries,
            allow_shortfall: o.allow_shortfall,
            fines_share_id: o.fines_share_id,
        },
        seed: o.seed,
        max_diameter_um: o.max_diameter_um,
        shapes: match &o.shape {
            Some(v) => crate::shape::resolve(v, base)?,
            None => None,
        },
    })
}

/// The options as recorded in the summary's `config`: every set key, the PSD and the
/// target with their defaults filled in, and the box as `dims`.
fn recorded_config(o: &GenerateOptions, job: &Job) -> serde_json::Value {
    let mut v = serde_json::to_value(o).unwrap_or_default();
    if let Some(m) = v.as_object_mut() {
        if o.psd_options().is_empty() {
            m.insert("psd".into(), super::options::DEFAULT_PSD.into());
        }
        if o.wc.is_none() && o.solid_fraction.is_none() && o.porosity.is_none() {
            m.insert("wc".into(), 0.40.into());
        }
        m.insert("dims".into(), serde_json::json!(job.lattice.dims));
        m.retain(|_, v| !v.is_null());
    }
    v
}

/// Where and how the options write.
fn output_spec(o: &GenerateOptions) -> OutputSpec {
    OutputSpec {
        dir: o.out.clone(),
        name: o.name.clone(),
        write: WriteOptions {
            order: o.order,
            ids: o.ids,
        },
        force: o.force,
    }
}

/// Memory the machine has available now (MemAvailable of /proc/meminfo), if known.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Refuse a job whose estimated peak memory exceeds `max-memory` (default: what the
/// machine has available), before anything large is allocated.
fn check_memory(
    o: &GenerateOptions,
    job: &Job,
    plan: &[generate::PhasePlan],
    clinker: bool,
) -> Result<()> {
    let est = estimate_with_clinker(job, plan, clinker);
    let limit = match &o.max_memory {
        Some(s) => Some(parse_memory(s)?),
        None => available_memory(),
    };
    if let Some(limit) = limit {
        if est.peak_bytes > limit {
            return Err(Error::invalid(
                "--max-memory",
                format!(
                    "the job needs about {:.2} GB of memory (estimated) but --max-memory allows {:.2} GB{}; use a smaller --size",
                    est.peak_bytes as f64 / 1e9,
                    limit as f64 / 1e9,
                    if o.max_memory.is_none() { " (the memory available now)" } else { "" }
                ),
            ));
        }
    }
    Ok(())
}

/// What the cement of a job is made of beside its PSD: the clinker data (with where it
/// came from) and the calcium sulfates added to it (mass fractions of the cement).
struct CementChoice {
    /// The built-in cement the PSD names.
    name: Option<&'static str>,
    /// The clinker data and its source as the summary says it.
    clinker: Option<(ClinkerData, String)>,
    /// The default sulfates: `(phase, mass fraction of the cement)`.
    sulfates: Vec<(phase::PhaseId, f64)>,
    /// Their source as the summary says it.
    sulfates_source: String,
}

/// The built-in cement the options name: `--psd NAME` of one, or the default PSD when
/// no PSD is given; none for a PSD file or a model.
///
/// ```
/// use cempack::pipeline::{builtin_cement, GenerateOptions};
/// assert_eq!(builtin_cement(&GenerateOptions::default()).unwrap().name, "cement140");
/// let o = GenerateOptions { psd: Some("lab.csv".into()), ..Default::default() };
/// assert!(builtin_cement(&o).is_none());
/// ```
pub fn builtin_cement(o: &GenerateOptions) -> Option<&'static crate::cement::Cement> {
    if o.psd_model.is_some() {
        return None;
    }
    crate::cement::builtin(o.psd.as_deref().unwrap_or(super::options::DEFAULT_PSD))
}

/// What the job of the options will cost: [`generate::estimate`] plus the clinker
/// split's memory and time when the clinker phases are distributed (by default for a
/// built-in cement).
///
/// ```
/// use cempack::pipeline::{estimate, GenerateOptions};
/// let with = estimate(&GenerateOptions::default(), None).unwrap();
/// let o = GenerateOptions { no_clinker: true, ..Default::default() };
/// assert!(with.peak_bytes > estimate(&o, None).unwrap().peak_bytes + 70_000_000);
/// ```
pub fn estimate(o: &GenerateOptions, base: Option<&Path>) -> Result<generate::Estimate> {
    let job = job_of(o, base)?;
    let plan = generate::plan(&job, &crate::GrainLibrary::new())?;
    Ok(estimate_with_clinker(
        &job,
        &plan,
        cement_of(o)?.clinker.is_some(),
    ))
}

/// [`generate::estimate_of`] plus, when the clinker phases are distributed, the split's
/// buffers and time ([`crate::clinker::BYTES_PER_VOXEL`], [`crate::clinker::NS_PER_VOXEL`]).
fn estimate_with_clinker(
    job: &Job,
    plan: &[generate::PhasePlan],
    clinker: bool,
) -> generate::Estimate {
    let mut e = generate::estimate_of(job, plan);
    if clinker {
        let n = job.lattice.len() as f64;
        e.peak_bytes += (n * crate::clinker::BYTES_PER_VOXEL) as u64;
        e.seconds += n * crate::clinker::NS_PER_VOXEL * 1e-9;
    }
    e
}

/// The clinker data and sulfates the options ask for: `--clinker`/`--pfc` when given,
/// else a built-in cement's own clinker phases unless `no-clinker`; a built-in cement's
/// sulfates unless `no-sulfates` or a `--phase` of a calcium sulfate.
fn cement_of(o: &GenerateOptions) -> Result<CementChoice> {
    let name = builtin_cement(o).map(|c| c.name);
    let clinker = match (&o.clinker, &o.pfc, &o.correlation) {
        (Some(n), _, _) => Some((ClinkerData::builtin(n)?, format!("--clinker {n}"))),
        (None, Some(p), Some(r)) => Some((
            ClinkerData::from_files(p, r)?,
            format!("--pfc {} --correlation {}", p.display(), r.display()),
        )),
        (None, None, None) => match name {
            Some(n) if !o.no_clinker => Some((ClinkerData::builtin(n)?, format!("default ({n})"))),
            _ => None,
        },
        _ => {
            return Err(Error::invalid(
                "--pfc",
                "give --clinker NAME, or --pfc FILE --correlation ROOT",
            ))
        }
    };
    let calcium_sulfate = |s: &String| {
        parse_phase_arg(s)
            .is_ok_and(|(id, _, _)| matches!(id, phase::GYPSUM | phase::HEMIHYD | phase::ANHYDRITE))
    };
    let (sulfates, sulfates_source) = if o.phase.iter().any(calcium_sulfate) {
        (vec![], "--phase".to_string())
    } else {
        match builtin_cement(o) {
            Some(c) if !o.no_sulfates => (
                c.present_sulfates().collect(),
                format!("default ({})", c.name),
            ),
            _ => (vec![], "none".to_string()),
        }
    };
    Ok(CementChoice {
        name,
        clinker,
        sulfates,
        sulfates_source,
    })
}

/// The pack method of the options (its `cof` is chosen later, from the table): the
/// engine on the options' thread budget.
///
/// ```
/// let o = cempack::pipeline::GenerateOptions { threads: 2, ..Default::default() };
/// assert_eq!(cempack::pipeline::pack_method(&o).params.threads, 2);
/// ```
pub fn pack_method(o: &GenerateOptions) -> PackMethod {
    let mut m = PackMethod::new(CofSource::Fixed(0.0));
    m.min_diameter = o.pack_min_diameter;
    m.tolerance = o.tolerance;
    m.max_rounds = o.pack_rounds;
    m.params.threads = o.threads;
    m.protocol = o.protocol;
    m
}

/// The checks of `--ids cemhyd3d`: a 100^3 box and phases CEMHYD3D 3.0 has ids for.
fn check_cemhyd3d_job(o: &GenerateOptions, job: &Job) -> Result<()> {
    if o.ids != IdScheme::Cemhyd3d {
        return Ok(());
    }
    if job.lattice.dims != [100, 100, 100] {
        return Err(Error::invalid(
            "--ids cemhyd3d",
            "needs --size 100: CEMHYD3D 3.0 reads only 100x100x100 images",
        ));
    }
    let cement = cement_of(o)?;
    check_cemhyd3d_mix(job, cement.clinker.as_ref().map(|c| &c.0))
}

/// Run one generation: check the outputs, place (RSA or the engine), distribute the
/// clinker phases, write the images, exports and summary. Nothing is printed.
pub fn generate(o: &GenerateOptions, ctx: &Context<'_>) -> Result<Outcome> {
    generate_keeping(o, ctx, true).map(|(outcome, _)| outcome)
}

/// [`generate()`] that also hands back the images and the particle list (as placed, in
/// VCCTL numbering); with `write` false nothing is written or locked (no `out` folder,
/// no exports or pictures) and the summary lists no outputs. The Python bindings call
/// it.
///
/// ```
/// use cempack::pipeline::{generate_keeping, Context, GenerateOptions};
/// let o = GenerateOptions { size: "20".into(), max_diameter_um: Some(6.0), method: cempack::generate::Method::Rsa, no_clinker: true, ..Default::default() };
/// let (outcome, g) = generate_keeping(&o, &Context::new(&cempack::progress::Silent), false).unwrap();
/// assert!(outcome.outputs.is_empty() && g.placement.phases.voxels.len() == 8000);
/// ```
pub fn generate_keeping(
    o: &GenerateOptions,
    ctx: &Context<'_>,
    write: bool,
) -> Result<(Outcome, Generated)> {
    let start = Instant::now();
    let progress = ctx.progress;
    let job = job_of(o, ctx.base.as_deref())?;
    let out = output_spec(o);
    check_cemhyd3d_job(o, &job)?;
    // The mix plan, computed once: every step below reads it.
    let plan = generate::plan(&job, &crate::GrainLibrary::new())?;
    check_memory(o, &job, &plan, cement_of(o)?.clinker.is_some())?;
    // Exports are checked before the run, so a bad path fails at once.
    let formats = match &o.export {
        Some(list) => Format::parse_list(list)?,
        None => vec![],
    };
    let export_opts = ExportOptions {
        seed: Some(job.seed),
        values: match o.export_solid.as_deref() {
            None => VoxelValues::Phase,
            Some("all") => VoxelValues::Solid(Default::default()),
            Some(list) => VoxelValues::Solid(SolidPhases::parse(list)?),
        },
        ..Default::default()
    };
    // The folder's lock first: a second run into it is refused here, before any check
    // that the first run's files could change; what a killed run left is tidied.
    out.check_name()?;
    let set = if write {
        let set = OutputSet::begin(&out.dir)?;
        let final_path = |f: Format| out.dir.join(format!("{}.{}", out.name, f.extension()));
        for &f in &formats {
            export::check_output_with(f, &final_path(f), o.force, &export_opts)?;
        }
        out.check()?;
        Some(set)
    } else {
        None
    };
    let cement = cement_of(o)?;
    // Every file is written into the stage folder and moved into place at the end.
    let final_out = out;
    let out = OutputSpec {
        dir: set
            .as_ref()
            .map(|s| s.stage_dir().to_path_buf())
            .unwrap_or_else(|| final_out.dir.clone()),
        ..final_out.clone()
    };
    let export_path = |f: Format| out.dir.join(format!("{}.{}", out.name, f.extension()));
    let (mut g, method_reason, packing) = match o.method {
        Method::Rsa => (generate::place(&job, plan, progress)?, None, None),
        Method::Auto if job.shapes.is_some() => (
            generate::place(&job, plan, progress)?,
            Some("real shapes (--shape) are placed by RSA: the packing engine takes spheres only in this version".to_string()),
            None,
        ),
        Method::Pack | Method::Auto => pack_or_auto(o, &job, plan, progress)?,
    };
    // The clinker split's transforms and sorts and the exporters' parallel compression
    // run on a pool of the job's thread budget (their results do not depend on it).
    // (Not `use_current_thread`: rayon leaks that registration, and the next job on the
    // same thread, as in `batch`, could not build its pool.)
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(o.threads)
        .build()
        .map_err(|e| Error::invalid("--threads", e.to_string()))?;
    let clinker_report = match &cement.clinker {
        Some((data, _)) => {
            let mut split = || {
                crate::clinker::distribute_with_particles(
                    &mut g.placement.phases,
                    &g.placement.particles_image,
                    data,
                    crate::rng::derive_seed(job.seed, "clinker"),
                    progress,
                )
            };
            // One thread: on this one (a pool's thread would allocate from a second heap
            // arena, +40 MB of peak memory at 100^3); else on the job's pool.
            Some(if o.threads == 1 {
                split()?
            } else {
                pool.install(split)?
            })
        }
        None => None,
    };
    if write {
        generate::write_images(&g, &out, o.threads)?;
    }
    let mut exported = Vec::new();
    for &f in formats.iter().filter(|_| write) {
        let files = pool.install(|| {
            if f == Format::Vtp {
                export::write_particles(
                    &export_path(f),
                    &g.placement.particles,
                    job.lattice.resolution_um,
                    &export_opts,
                )
            } else {
                export::write(
                    f,
                    &export_path(f),
                    &g.placement.phases,
                    Some(&g.placement.particles_image),
                    &export_opts,
                )
            }
        })?;
        exported.extend(files);
    }
    if o.render && write {
        exported.extend(crate::render::write_pictures(
            &g.placement.phases,
            &out.dir,
            &out.name,
            &[],
            4,
        )?);
    }
    let shown_dir = ctx
        .record_dir
        .clone()
        .unwrap_or_else(|| final_out.dir.clone());
    let shown = OutputSpec {
        dir: shown_dir.clone(),
        ..out.clone()
    };
    let mut paths: Vec<String> = shown
        .paths()
        .iter()
        .filter(|_| write)
        .map(|p| p.display().to_string())
        .collect();
    for f in &exported {
        if let Some(name) = f.file_name() {
            paths.push(shown_dir.join(name).display().to_string());
        }
    }
    let mut config = recorded_config(o, &job);
    if let (Some(m), Some(d)) = (config.as_object_mut(), &ctx.record_dir) {
        m.insert("out".into(), d.display().to_string().into());
    }
    if let (Some(m), false) = (config.as_object_mut(), write) {
        m.remove("out");
    }
    let mut summary = generate::summarize_as(
        &g,
        out.write,
        config,
        paths.clone(),
        start.elapsed().as_secs_f64(),
    );
    if out.write.ids == IdScheme::Cemhyd3d {
        summary
            .warnings
            .extend(cemhyd3d_warnings(&g, clinker_report.is_some()));
    }
    if let Some(from) = clinker_report
        .as_ref()
        .and_then(|r| r.correlations_borrowed_from.as_ref())
    {
        summary.warnings.push(format!(
            "the clinker phases of {} were laid out with {from}'s correlation functions (none of its own are built in): the phase volume and surface fractions are its own, the size of the phase domains is {from}'s; pass --pfc FILE --correlation ROOT for measured ones",
            clinker_report.as_ref().map(|r| r.cement.as_str()).unwrap_or("the cement")
        ));
    }
    summary.clinker = clinker_report.map(|r| serde_json::to_value(r).unwrap_or_default());
    summary.cement = crate::summary::CementReport {
        name: cement.name.map(str::to_string),
        clinker: cement
            .clinker
            .as_ref()
            .map(|c| c.1.clone())
            .unwrap_or_else(|| "none".into()),
        sulfates: cement.sulfates_source.clone(),
        phases: generate::cement_phases(
            &g.placement.phases.counts(),
            &generate::cement_targets(&job, cement.clinker.as_ref().map(|c| &c.0.fractions)),
        ),
    };
    if let Some(p) = &packing {
        summary.method = "pack".into();
        if !p.z_periodic {
            summary.warnings.push(format!(
                "z is not periodic: the box was cut from z = {} to {} of a bed walled at the bottom and top (x and y are periodic)",
                p.cut_z[0], p.cut_z[1]
            ));
        }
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
    if let Some(set) = set {
        generate::write_summary(&out.paths()[3], &summary)?;
        let record = format!("{}.json", out.name);
        set.commit(&[record.as_str()])?;
    }
    Ok((
        Outcome {
            summary,
            outputs: paths,
        },
        g,
    ))
}

/// What an on-the-fly calibration runs, in words.
fn calibration_runs(m: &PackMethod, job: &Job) -> String {
    let [x, y, z] = job.lattice.dims;
    match m.protocol {
        pack_method::Protocol::Cell => format!(
            "{} cells of the job's {x}x{y}x{z} grains compressed until they jam",
            pack_method::cell::CALIBRATION_COFS.len()
        ),
        pack_method::Protocol::Bed => format!(
            "{} runs on a {x}x{y} bed",
            pack_method::CALIBRATION_COFS.len()
        ),
    }
}

/// Refuse, before anything is placed, a mix with a phase CEMHYD3D 3.0 has no id for
/// (the error names it): a solid phase of the mix, or an alkali sulfate of the clinker
/// data.
fn check_cemhyd3d_mix(job: &Job, clinker: Option<&ClinkerData>) -> Result<()> {
    let mut ids: Vec<phase::PhaseId> = job
        .phases
        .iter()
        .filter(|p| p.fraction > 0.0)
        .map(|p| p.phase)
        .collect();
    if let Some(c) = clinker {
        ids.extend(c.fractions.rows.iter().filter(|r| r.1 > 0.0).map(|r| r.0));
    }
    for id in ids {
        if let Some(why) = phase::cemhyd3d_refusal(id, None) {
            return Err(Error::invalid("--ids cemhyd3d", why));
        }
    }
    Ok(())
}

/// The warnings of an image written in CEMHYD3D 3.0 form: all cement written as C3S
/// when no clinker phases were distributed and the image holds none; a resolution the
/// headerless form cannot record.
fn cemhyd3d_warnings(g: &Generated, clinker_distributed: bool) -> Vec<String> {
    let mut w = Vec::new();
    if !clinker_distributed {
        if let Some(m) = crate::io::vcctl::all_c3s_warning(&g.placement.phases.counts()) {
            w.push(format!(
                "{m}; give the clinker phases with --clinker NAME, or --pfc FILE --correlation ROOT"
            ));
        }
    }
    if let Some(m) = crate::io::vcctl::cemhyd3d_resolution_warning(g.job.lattice.resolution_um) {
        w.push(m);
    }
    w
}

/// `method = pack` or `auto`: find (or make) the table, choose, pack.
fn pack_or_auto(
    o: &GenerateOptions,
    job: &Job,
    plan: Vec<crate::generate::PhasePlan>,
    progress: &dyn Progress,
) -> Result<(Generated, Option<String>, Option<PackReport>)> {
    let mut m = pack_method(o);
    if let Some(c) = o.cof {
        if o.method == Method::Auto {
            return Err(bad(
                "cof",
                c,
                "fixes the packing: use it with --method pack",
            ));
        }
        m.cof = CofSource::Fixed(c);
        let (g, r) = pack_method::run(
            job,
            &plan,
            &m,
            format!("pack at the given cof {c}"),
            progress,
        )?;
        return Ok((g, Some(r.method_reason.clone()), Some(r)));
    }
    let cache = cache_dir(o);
    let (table, origin) = match pack_method::find_table(
        job,
        &plan,
        &m,
        o.calibration.as_deref(),
        Some(&cache),
    )? {
        Some(found) => found,
        None => {
            progress.note(&format!(
                "no calibration table for these grains: calibrating the engine now ({}; cached in {})",
                calibration_runs(&m, job),
                cache.display()
            ));
            let t = pack_method::calibrate_for(
                job,
                &plan,
                &m,
                &o.psd_options().label(),
                &pack_method::CALIBRATION_SEEDS,
            )?;
            let p = pack_method::store_table(job, &plan, &m, &t, &cache)?;
            (t, TableOrigin::Calibrated(p))
        }
    };
    let reason = if o.method == Method::Auto {
        let (pack, why) = pack_method::choose(job, &plan, &table, m.min_diameter)?;
        if !pack {
            return Ok((
                generate::place(job, plan, progress)?,
                Some(format!("{why} (table: {origin})")),
                None,
            ));
        }
        format!("{why} (table: {origin})")
    } else {
        format!("pack (table: {origin})")
    };
    m.cof = CofSource::Table(Box::new(table), origin.to_string());
    let (g, r) = pack_method::run(job, &plan, &m, reason.clone(), progress)?;
    Ok((g, Some(reason), Some(r)))
}

/// What `generate --dry-run` prints: the plan per phase and class, the memory and time
/// estimate, and for the engine methods the table that would be used. Nothing is
/// written.
pub fn dry_run(o: &GenerateOptions, base: Option<&Path>) -> Result<String> {
    use std::fmt::Write as _;
    let job = job_of(o, base)?;
    let lib = crate::GrainLibrary::new();
    let plan = generate::plan(&job, &lib)?;
    let solid = generate::solid_fraction_of(&job)?;
    // What the run would refuse before it starts, refused here too.
    output_spec(o).check_name()?;
    check_cemhyd3d_job(o, &job)?;
    if let Some(list) = &o.export {
        Format::parse_list(list)?;
    }
    let memory = check_memory(o, &job, &plan, cement_of(o)?.clinker.is_some());
    let mut s = String::new();
    let d = job.lattice.dims;
    let _ = writeln!(
        s,
        "box {}x{}x{} at {} um/voxel ({} voxels), solid fraction target {:.4}",
        d[0],
        d[1],
        d[2],
        job.lattice.resolution_um,
        job.lattice.len(),
        solid
    );
    let mut particles = 0usize;
    for p in &plan {
        let _ = writeln!(
            s,
            "phase {} ({}): {} voxels",
            p.phase,
            phase::name(p.phase),
            p.target_voxels
        );
        for c in &p.classes {
            particles += c.count;
            let _ = writeln!(
                s,
                "  d={:>3} voxels  {:>8} particles x {:>7} voxels  requested {:.4}  achieved {:.4}",
                c.diameter, c.count, c.voxels_each, c.requested_fraction, c.achieved_fraction
            );
        }
    }
    let est = estimate_with_clinker(&job, &plan, cement_of(o)?.clinker.is_some());
    let _ = writeln!(
        s,
        "{particles} particles; estimated peak memory {:.0} MB, time {:.1} s (2-core reference machine)",
        est.peak_bytes as f64 / 1e6,
        est.seconds
    );
    if o.method == Method::Auto && job.shapes.is_some() {
        let _ = writeln!(
            s,
            "method auto: rsa, real shapes (--shape) are placed by RSA: the packing engine takes spheres only in this version"
        );
    } else if o.method != Method::Rsa && o.cof.is_none() {
        let m = pack_method(o);
        let method = format!("{:?}", o.method).to_lowercase();
        match pack_method::find_table(
            &job,
            &plan,
            &m,
            o.calibration.as_deref(),
            Some(&cache_dir(o)),
        )? {
            Some((t, origin)) => {
                let (lo, hi) = t.range();
                let _ = writeln!(s, "method {method}: calibration table {origin}, packed fraction {lo:.4} to {hi:.4}");
                if o.method == Method::Auto {
                    let (pack, why) = pack_method::choose(&job, &plan, &t, m.min_diameter)?;
                    let _ = writeln!(s, "{} {why}", if pack { "packs:" } else { "no packing:" });
                }
            }
            None => {
                let _ = writeln!(
                    s,
                    "method {method}: no calibration table for these grains; the run calibrates first ({})",
                    calibration_runs(&m, &job)
                );
            }
        }
    }
    // The estimate is what a dry run is for: a job too large for the memory is said,
    // not refused.
    if let Err(e) = memory {
        let _ = writeln!(s, "the run would be refused: {e}");
    }
    Ok(s)
}
