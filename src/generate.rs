//! The whole generation job: a mix and a target in, a placed microstructure and its
//! summary out.
//!
//! [`plan`] turns the mix into voxel targets and particle counts per class (exact
//! bookkeeping, see [`crate::psd::plan_counts`]); [`run`] places them by RSA;
//! [`write_images`] writes `<name>.img`, `<name>.pimg` and `<name>.particles.csv`, and
//! [`write_summary`] `<name>.json`, each atomically.

use crate::error::{Error, Result};
use crate::grain::{Digitisation, GrainLibrary};
use crate::image::{ParticleImage, PhaseImage};
use crate::io::vcctl::{self, IdScheme, WriteOptions};
use crate::lattice::Lattice;
use crate::mix::{PhaseSpec, Target};
use crate::phase;
use crate::progress::Progress;
use crate::psd::{plan_counts, ClassPlan};
use crate::rsa::{self, ClassRequest, Placement, RsaParams};
use crate::summary::{
    CementPhase, CementReport, PhaseCount, PhasePsd, PsdClassRow, Summary, SCHEMA_VERSION,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How the grains are placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Random sequential addition in a periodic box (genmic's method).
    Rsa,
    /// The packing engine: cof from a calibration table, every planned grain compressed
    /// in a cell periodic in x, y and z to the box (`--protocol cell`, the default; or
    /// the box cut from a walled bed with `--protocol bed`), fines by RSA.
    Pack,
    /// Pack when the target lies inside the calibrated range, RSA below it, an error
    /// above it (the choice and the reason go into the summary).
    #[default]
    Auto,
}

/// A fully resolved generation job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Solid phases (cement first), fractions of the solids summing to 1.
    pub phases: Vec<PhaseSpec>,
    /// What the user asked for.
    pub target: Target,
    /// The box (periodic in x, y, z).
    pub lattice: Lattice,
    /// How spheres become voxels.
    pub digitisation: Digitisation,
    /// RSA settings.
    pub rsa: RsaParams,
    /// Master seed.
    pub seed: u64,
    /// Fold every PSD's volume above this diameter (um) into that diameter.
    #[serde(default)]
    pub max_diameter_um: Option<f64>,
    /// Real grain shapes (None: spheres). Not serialised: the config records `shape`.
    #[serde(skip)]
    pub shapes: Option<crate::shape::GrainShapes>,
}

/// The plan of one phase.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhasePlan {
    /// VCCTL id.
    pub phase: phase::PhaseId,
    /// Voxels to fill.
    pub target_voxels: u64,
    /// Particle counts per class, largest first, fines last.
    pub classes: Vec<ClassPlan>,
    /// Volume fraction of the phase moved down to `max_diameter_um`.
    pub folded_fraction: f64,
}

/// The solid fraction the job's target means.
///
/// ```
/// use cempack::generate::{solid_fraction_of, Job};
/// # let job = cempack::generate::example_job([20, 20, 20], 0.4);
/// assert!((solid_fraction_of(&job).unwrap() - 0.4425).abs() < 1e-4);
/// ```
pub fn solid_fraction_of(job: &Job) -> Result<f64> {
    let mix: Vec<(f64, f64)> = job.phases.iter().map(|p| (p.fraction, p.density)).collect();
    job.target.solid_fraction(&mix)
}

/// A pure-cement job on the built-in cement140 PSD at 1 um/voxel, its coarse tail folded
/// to 3/4 of the smallest box edge so that it fits (for examples and tests).
///
/// ```
/// let job = cempack::generate::example_job([30, 30, 30], 0.5);
/// assert_eq!(job.phases.len(), 1);
/// ```
pub fn example_job(dims: [usize; 3], wc: f64) -> Job {
    Job {
        phases: vec![PhaseSpec {
            phase: phase::C3S,
            fraction: 1.0,
            density: 3.15,
            psd: crate::io::psd_table::builtin("cement140").expect("built-in PSD"),
            psd_label: "cement140".into(),
        }],
        target: Target::Wc(wc),
        lattice: Lattice::periodic(dims, 1.0),
        digitisation: Digitisation::Genmic,
        rsa: RsaParams::default(),
        seed: 1,
        max_diameter_um: Some(
            (*dims.iter().min().unwrap_or(&1) as f64 * 0.75)
                .floor()
                .max(1.0),
        ),
        shapes: None,
    }
}

/// Voxel targets and particle counts of every phase.
///
/// Target voxels of a phase = round(fraction x solid fraction x box voxels).
///
/// ```
/// let job = cempack::generate::example_job([40, 40, 40], 0.4);
/// let lib = cempack::GrainLibrary::new();
/// let plan = cempack::generate::plan(&job, &lib).unwrap();
/// let placed: u64 = plan[0].classes.iter().map(|c| c.count as u64 * c.voxels_each as u64).sum();
/// assert_eq!(placed, plan[0].target_voxels);
/// ```
pub fn plan(job: &Job, lib: &GrainLibrary) -> Result<Vec<PhasePlan>> {
    let solid = solid_fraction_of(job)?;
    let total: f64 = job.phases.iter().map(|p| p.fraction).sum();
    if (total - 1.0).abs() > 1e-9 {
        return Err(Error::invalid(
            "phase",
            format!("solid phase fractions sum to {total}, not 1"),
        ));
    }
    let n = job.lattice.len() as f64;
    if (solid * n).round() < 1.0 {
        return Err(Error::invalid(
            "target",
            format!(
                "the solid fraction {solid:.2e} of {} voxels is no solid voxel: nothing to place (an all-pore image is refused)",
                job.lattice.len()
            ),
        ));
    }
    job.phases
        .iter()
        .map(|p| {
            let target_voxels = (p.fraction * solid * n).round() as u64;
            let (psd, folded_fraction) = match job.max_diameter_um {
                Some(m) if m.is_finite() && m > 0.0 => p.psd.truncated(m),
                Some(m) => {
                    return Err(Error::invalid(
                        "max-diameter-um",
                        format!("{m} must be a positive number"),
                    ))
                }
                None => (p.psd.clone(), 0.0),
            };
            let classes = psd.classes(job.digitisation, job.lattice.resolution_um);
            crate::lattice::checked_voxels(job.lattice.dims, "--size")?;
            for &(d, _) in &classes {
                // The nominal diameter first: a grain far wider than the box is refused
                // before its shape is built (which could take minutes).
                let min_dim = *job.lattice.dims.iter().min().unwrap_or(&0) as u64;
                if d as u64 > min_dim + 2 {
                    return Err(rsa::too_large(&job.lattice, p.phase, d));
                }
                crate::lattice::check_grain_diameter(d, job.lattice.resolution_um)?;
                if let Some(size) = job.digitisation.size_for_diameter(d) {
                    rsa::check_fits(&job.lattice, lib.extent(job.digitisation, size), p.phase, d)?;
                }
            }
            Ok(PhasePlan {
                phase: p.phase,
                target_voxels,
                classes: plan_counts(&classes, job.digitisation, target_voxels, lib),
                folded_fraction,
            })
        })
        .collect()
}

/// What a job will cost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Peak resident memory in bytes.
    pub peak_bytes: u64,
    /// Wall seconds on the 2-core reference machine (RSA and writing; rough).
    pub seconds: f64,
    /// Particles to place.
    pub particles: u64,
}

/// Estimate the peak memory and time of a job before running it: 5 bytes per voxel
/// (phase and particle images), 40 bytes per particle, 12 MB of program and buffers;
/// about 60 ns per voxel to place and write.
///
/// ```
/// let e = cempack::generate::estimate(&cempack::generate::example_job([100, 100, 100], 0.4)).unwrap();
/// assert!(e.peak_bytes > 5_000_000 && e.peak_bytes < 20_000_000);
/// ```
pub fn estimate(job: &Job) -> Result<Estimate> {
    Ok(estimate_of(job, &plan(job, &GrainLibrary::new())?))
}

/// [`estimate`] from the job's plan, computed once by the caller.
pub fn estimate_of(job: &Job, plan: &[PhasePlan]) -> Estimate {
    let particles: u64 = plan
        .iter()
        .flat_map(|p| &p.classes)
        .map(|c| c.count as u64)
        .sum();
    let n = job.lattice.len() as u64;
    // Real shapes: a 256 KB radius grid per shape of the set (built in about 10 ms) and
    // the bodies, built per grain (about 3 us per voxel) and cached as z-runs.
    let (shape_bytes, shape_seconds) = match &job.shapes {
        Some(g) => {
            let solid: u64 = plan.iter().map(|p| p.target_voxels).sum();
            (
                g.set.len() as u64 * 270_000 + solid * 4,
                g.set.len() as f64 * 0.01 + solid as f64 * 3e-6,
            )
        }
        None => (0, 0.0),
    };
    Estimate {
        peak_bytes: n * 5 + particles * 40 + 12_000_000 + shape_bytes,
        seconds: n as f64 * 60e-9 + particles as f64 * 0.3e-6 + shape_seconds,
        particles,
    }
}

/// A generated microstructure.
#[derive(Debug, Clone)]
pub struct Generated {
    /// The job it came from.
    pub job: Job,
    /// Target solid fraction.
    pub solid_fraction_target: f64,
    /// The plan.
    pub plan: Vec<PhasePlan>,
    /// The images and the particle list.
    pub placement: Placement,
}

/// Plan and place.
///
/// ```
/// let job = cempack::generate::example_job([30, 30, 30], 0.5);
/// let g = cempack::generate::run(&job, &cempack::progress::Silent).unwrap();
/// assert!((g.placement.phases.solid_fraction() - g.solid_fraction_target).abs() < 1e-4);
/// ```
pub fn run(job: &Job, progress: &dyn Progress) -> Result<Generated> {
    place(job, plan(job, &GrainLibrary::new())?, progress)
}

/// Place the particles of `plan` (the job's [`plan`], computed once by the caller) by
/// RSA.
///
/// ```
/// let job = cempack::generate::example_job([30, 30, 30], 0.5);
/// let plan = cempack::generate::plan(&job, &cempack::GrainLibrary::new()).unwrap();
/// let g = cempack::generate::place(&job, plan, &cempack::progress::Silent).unwrap();
/// assert!(!g.placement.particles.is_empty());
/// ```
pub fn place(job: &Job, plan: Vec<PhasePlan>, progress: &dyn Progress) -> Result<Generated> {
    let solid = solid_fraction_of(job)?;
    let mut requests = Vec::new();
    for p in &plan {
        for c in &p.classes {
            requests.push(ClassRequest {
                phase: p.phase,
                diameter: c.diameter,
                count: c.count,
            });
        }
    }
    let mut rng = crate::rng::stream(job.seed, "rsa");
    let mut cache = crate::shape::BodyCache::new(job.lattice.resolution_um, job.seed);
    let shaped = job.shapes.as_ref().map(|g| rsa::ShapedGrains {
        set: &g.set,
        cache: &mut cache,
    });
    let placement = rsa::place_onto_shaped(
        rsa::Placement::empty(job.lattice),
        job.digitisation,
        &requests,
        &job.rsa,
        shaped,
        solid,
        &mut rng,
        progress,
    )?;
    Ok(Generated {
        job: job.clone(),
        solid_fraction_target: solid,
        plan,
        placement,
    })
}

/// The largest particle id disrealnew can hold (16-bit signed).
pub const DISREALNEW_MAX_ID: u32 = vcctl::MAX_SHORT_ID;

/// Build the summary of a generated microstructure written in VCCTL 7.0 form (counts
/// taken from its images); [`summarize_as`] for another form.
///
/// ```
/// let job = cempack::generate::example_job([20, 20, 20], 0.5);
/// let g = cempack::generate::run(&job, &cempack::progress::Silent).unwrap();
/// let s = cempack::generate::summarize(&g, serde_json::json!({}), vec![], 0.0);
/// assert_eq!(s.particles, g.placement.particles.len());
/// ```
pub fn summarize(
    g: &Generated,
    config: serde_json::Value,
    outputs: Vec<String>,
    wall_seconds: f64,
) -> Summary {
    summarize_as(g, WriteOptions::default(), config, outputs, wall_seconds)
}

/// Build the summary of a generated microstructure written as `write` says: the
/// largest particle id and the 16-bit id warning are those of the particle file as
/// written ([`written_particle_image`]: renumbered in CEMHYD3D 3.0 form).
///
/// ```
/// use cempack::io::vcctl::{IdScheme, WriteOptions};
/// let job = cempack::generate::example_job([20, 20, 20], 0.5);
/// let g = cempack::generate::run(&job, &cempack::progress::Silent).unwrap();
/// let w = WriteOptions { ids: IdScheme::Cemhyd3d, ..Default::default() };
/// let s = cempack::generate::summarize_as(&g, w, serde_json::json!({}), vec![], 0.0);
/// assert!(s.max_particle_id >= 100);
/// ```
pub fn summarize_as(
    g: &Generated,
    write: WriteOptions,
    config: serde_json::Value,
    outputs: Vec<String>,
    wall_seconds: f64,
) -> Summary {
    let img = &g.placement.phases;
    let counts = img.counts();
    let n = img.voxels.len() as f64;
    let faces = crate::analysis::surface::phase_faces(img);
    let phases = counts
        .iter()
        .enumerate()
        .filter(|(id, &c)| c > 0 || *id == 0)
        .map(|(id, &c)| PhaseCount {
            id: id as u8,
            name: phase::name(id as u8),
            voxels: c,
            volume_fraction: c as f64 / n,
            target_voxels: g
                .plan
                .iter()
                .find(|p| p.phase as usize == id)
                .map(|p| p.target_voxels),
            specific_surface: (id != 0 && c > 0).then(|| faces[id] as f64 / c as f64),
        })
        .collect();
    let solid_voxels: u64 = counts[1..].iter().sum();
    let specific_surface = if solid_voxels > 0 {
        faces[1..].iter().sum::<u64>() as f64 / solid_voxels as f64
    } else {
        0.0
    };
    let grain_shapes = g.job.shapes.as_ref().map(|gs| {
        let mut used: Vec<u32> = g.placement.grain_shapes.iter().map(|r| r.shape).collect();
        used.sort_unstable();
        used.dedup();
        let min = crate::summary::SHAPE_STATS_MIN_VOXELS;
        let stats = crate::analysis::grains::grain_stats(&g.placement.particles_image, min);
        let shape_of: std::collections::HashMap<u32, u32> = g
            .placement
            .grain_shapes
            .iter()
            .map(|r| (r.id, r.shape))
            .collect();
        let stats: Vec<_> = stats
            .into_iter()
            .filter(|s| shape_of.contains_key(&s.id))
            .collect();
        let rows: Option<Vec<_>> = stats
            .iter()
            .map(|s| gs.set.shapes[shape_of[&s.id] as usize].geom.as_ref())
            .collect();
        let table = rows.filter(|r| !r.is_empty()).map(|rows| {
            let n = rows.len() as f64;
            let col = |c: &str| {
                rows.iter()
                    .map(|r| r.get(c).unwrap_or(f64::NAN))
                    .sum::<f64>()
                    / n
            };
            crate::analysis::grains::GrainMeans {
                grains: rows.len(),
                volume_um3: stats.iter().map(|s| s.volume_um3).sum::<f64>() / n,
                nsurface: col("nsurfarea"),
                nlength: col("nlength"),
                nwidth: col("nwidth"),
            }
        });
        crate::summary::ShapeReport {
            shape: gs.label.clone(),
            set: gs.set.name.clone(),
            shapes_in_set: gs.set.len(),
            shapes_used: used.len(),
            orientations: crate::shape::ORIENTATIONS,
            grains: g.placement.grain_shapes.len(),
            placed: crate::analysis::grains::means(&stats),
            table,
        }
    });
    let psd = g
        .plan
        .iter()
        .zip(&g.job.phases)
        .map(|(p, spec)| PhasePsd {
            id: p.phase,
            name: phase::name(p.phase),
            psd: spec.psd_label.clone(),
            solids_fraction: spec.fraction,
            classes: p
                .classes
                .iter()
                .map(|c| {
                    let placed = g
                        .placement
                        .shortfalls
                        .iter()
                        .find(|s| s.phase == p.phase && s.diameter == c.diameter)
                        .map(|s| s.placed)
                        .unwrap_or(c.count);
                    PsdClassRow {
                        diameter_voxels: c.diameter,
                        diameter_um: c.diameter as f64 * g.job.lattice.resolution_um,
                        voxels_each: c.voxels_each,
                        count: placed,
                        requested_fraction: c.requested_fraction,
                        achieved_fraction: if p.target_voxels > 0 {
                            placed as f64 * c.voxels_each as f64 / p.target_voxels as f64
                        } else {
                            0.0
                        },
                    }
                })
                .collect(),
        })
        .collect();
    let max_id = written_particle_image(g, write).max_id();
    let mut warnings = Vec::new();
    if let Some(w) = vcctl::particle_id_warning(max_id) {
        warnings.push(match write.ids {
            IdScheme::Vcctl => {
                format!(
                    "{w}; pass --fines-share-id to give the one-voxel fines of each phase one id"
                )
            }
            IdScheme::Cemhyd3d => format!(
                "{w}; the one-voxel fines are already id 0 in CEMHYD3D form, so only fewer \
                 multi-voxel particles lower it"
            ),
        });
    }
    // A phase that is mostly one-voxel fines: its PSD is finer than the resolution (sizes
    // in nm read as um, say).
    for p in &g.plan {
        let fines: u64 = p
            .classes
            .iter()
            .filter(|c| c.diameter <= 1)
            .map(|c| c.count as u64 * c.voxels_each as u64)
            .sum();
        if p.target_voxels > 0 && fines * 2 > p.target_voxels {
            let spec = g.job.phases.iter().find(|s| s.phase == p.phase);
            let median = spec.map(|s| s.psd.median_um()).unwrap_or(f64::NAN);
            warnings.push(format!(
                "{:.0} % of {} is one-voxel fines at {} um/voxel (its PSD's median diameter is {median:.3} um): check the unit of the PSD's size column, or use a finer --resolution-um",
                100.0 * fines as f64 / p.target_voxels as f64,
                phase::name(p.phase),
                g.job.lattice.resolution_um
            ));
        }
    }
    // Phases on one PSD (the cement and its sulfates) fold the same share: one warning.
    let mut folded: Vec<(String, Vec<String>)> = Vec::new();
    for p in g.plan.iter().filter(|p| p.folded_fraction > 0.0) {
        let f = format!("{:.4}", p.folded_fraction);
        match folded.iter_mut().find(|e| e.0 == f) {
            Some(e) => e.1.push(phase::name(p.phase)),
            None => folded.push((f, vec![phase::name(p.phase)])),
        }
    }
    for (f, names) in folded {
        warnings.push(format!(
            "{f} of the volume of {} lay above --max-diameter-um {} and was placed as particles of that diameter",
            names.join(", "),
            g.job.max_diameter_um.unwrap_or(0.0)
        ));
    }
    for s in &g.placement.shortfalls {
        warnings.push(format!(
            "shortfall: placed {} of {} particles of {} with diameter {} voxels ({} voxels missing)",
            s.placed,
            s.requested,
            phase::name(s.phase),
            s.diameter,
            s.missing_voxels
        ));
    }
    let solid = img.solid_fraction();
    let has = |ids: std::ops::RangeInclusive<u8>| ids.clone().any(|id| counts[id as usize] > 0);
    let cement = CementReport {
        name: None,
        clinker: if has(phase::C2S..=phase::NA2SO4) {
            "distributed".into()
        } else {
            "none".into()
        },
        sulfates: if has(phase::GYPSUM..=phase::ANHYDRITE) {
            "job phases".into()
        } else {
            "none".into()
        },
        phases: cement_phases(&counts, &cement_targets(&g.job, None)),
    };
    Summary {
        schema_version: SCHEMA_VERSION,
        cempack_version: crate::VERSION.to_string(),
        seed: g.job.seed,
        dims: g.job.lattice.dims,
        resolution_um: g.job.lattice.resolution_um,
        method: "rsa".into(),
        config,
        solid_fraction_target: g.solid_fraction_target,
        solid_fraction: solid,
        porosity: 1.0 - solid,
        wc_ratio: crate::mix::wc_from_counts(&counts),
        wc_ratio_cemhyd3d: crate::mix::wc_from_counts_with(
            &counts,
            crate::mix::cemhyd3d_specific_gravity,
        ),
        phases,
        specific_surface,
        grain_shapes,
        cement,
        particles: g.placement.particles.len(),
        max_particle_id: max_id,
        psd,
        shortfalls: g.placement.shortfalls.clone(),
        warnings,
        clinker: None,
        method_reason: None,
        packing: None,
        outputs,
        wall_seconds,
    }
}

/// The phases of the cement: ids 1 (C3S, or all the cement before the clinker split)
/// to 9 (anhydrite), clinker phases, alkali and calcium sulfates.
pub const CEMENT_PHASES: std::ops::RangeInclusive<phase::PhaseId> = phase::C3S..=phase::ANHYDRITE;

/// The mass fractions of the cement ([`CEMENT_PHASES`]) that `job` asks for: each cement
/// phase's volume fraction of the solids times its density, and with `clinker` the
/// phase-1 cement split into the clinker phases by the `.pfc` volume fractions (as the
/// clinker split divides the cement voxels), normalised to sum to 1. Empty when the job
/// has no cement.
///
/// ```
/// let job = cempack::generate::example_job([20, 20, 20], 0.4);
/// let f = cempack::io::pfc::builtin("cement140").unwrap();
/// let t = cempack::generate::cement_targets(&job, Some(&f));
/// assert_eq!(t.len(), 4);
/// assert!((t[0].1 - 0.6865 * 3.15 / cempack::mix::clinker_density(&f)).abs() < 1e-9);
/// ```
pub fn cement_targets(
    job: &Job,
    clinker: Option<&crate::io::pfc::PhaseFractions>,
) -> Vec<(phase::PhaseId, f64)> {
    let mut masses: Vec<(phase::PhaseId, f64)> = Vec::new();
    for p in job
        .phases
        .iter()
        .filter(|p| CEMENT_PHASES.contains(&p.phase))
    {
        match clinker {
            Some(f) if p.phase == phase::C3S => {
                let total: f64 = f.rows.iter().map(|r| r.1).sum();
                for &(id, v, _) in &f.rows {
                    if v > 0.0 && total > 0.0 {
                        masses.push((id, p.fraction * v / total * crate::mix::density(id)));
                    }
                }
            }
            _ => masses.push((p.phase, p.fraction * crate::mix::density(p.phase))),
        }
    }
    let total: f64 = masses.iter().map(|m| m.1).sum();
    if total > 0.0 {
        for m in &mut masses {
            m.1 /= total;
        }
    }
    masses
}

/// The cement rows of a summary from an image's voxel counts and the target mass
/// fractions ([`cement_targets`]): every cement phase present in the image or in the
/// targets, by id, with its voxels and its volume and mass (cempack's densities)
/// fractions of the cement.
///
/// ```
/// let mut counts = [0u64; 256];
/// counts[1] = 900;
/// counts[7] = 100;
/// let rows = cempack::generate::cement_phases(&counts, &[(1, 0.9), (7, 0.1)]);
/// assert_eq!(rows[1].volume_fraction, 0.1);
/// assert!((rows[1].mass_fraction - 232.0 / (2835.0 + 232.0)).abs() < 1e-12);
/// ```
pub fn cement_phases(counts: &[u64; 256], targets: &[(phase::PhaseId, f64)]) -> Vec<CementPhase> {
    let voxels: u64 = CEMENT_PHASES.map(|id| counts[id as usize]).sum();
    let mass: f64 = CEMENT_PHASES
        .map(|id| counts[id as usize] as f64 * crate::mix::density(id))
        .sum();
    CEMENT_PHASES
        .filter_map(|id| {
            let n = counts[id as usize];
            let target = targets.iter().find(|t| t.0 == id).map(|t| t.1);
            if n == 0 && target.is_none() {
                return None;
            }
            Some(CementPhase {
                id,
                name: phase::name(id),
                voxels: n,
                volume_fraction: if voxels > 0 {
                    n as f64 / voxels as f64
                } else {
                    0.0
                },
                mass_fraction: if mass > 0.0 {
                    n as f64 * crate::mix::density(id) / mass
                } else {
                    0.0
                },
                target_mass_fraction: target.unwrap_or(0.0),
            })
        })
        .collect()
}

/// How and where to write.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputSpec {
    /// Folder.
    pub dir: PathBuf,
    /// File stem.
    pub name: String,
    /// Voxel order and numbering.
    pub write: WriteOptions,
    /// Overwrite existing files.
    pub force: bool,
}

impl OutputSpec {
    /// Refuse a name that is not a plain file name.
    ///
    /// ```
    /// let o = cempack::generate::OutputSpec { dir: "out".into(), name: "a/b".into(), write: Default::default(), force: false };
    /// assert!(o.check_name().is_err());
    /// ```
    pub fn check_name(&self) -> Result<()> {
        if self.name.is_empty() || self.name.contains(['/', '\\']) || self.name.starts_with('.') {
            return Err(Error::invalid(
                "name",
                format!(
                    "`{}` must be a plain file name, not starting with `.`",
                    self.name
                ),
            ));
        }
        Ok(())
    }

    /// The paths this spec writes: `.img`, `.pimg`, `.particles.csv`, `.json`.
    ///
    /// ```
    /// let o = cempack::generate::OutputSpec { dir: "out".into(), name: "m".into(), write: Default::default(), force: false };
    /// assert_eq!(o.paths()[0], std::path::PathBuf::from("out/m.img"));
    /// ```
    pub fn paths(&self) -> [PathBuf; 4] {
        let p = |ext: &str| self.dir.join(format!("{}.{ext}", self.name));
        [p("img"), p("pimg"), p("particles.csv"), p("json")]
    }

    /// Check before a long run that the outputs can be written: the folder is created
    /// if missing, existing outputs are refused unless `force`.
    ///
    /// ```
    /// let dir = std::env::temp_dir().join(format!("cempack-doc-check-{}", std::process::id()));
    /// let o = cempack::generate::OutputSpec { dir: dir.clone(), name: "m".into(), write: Default::default(), force: false };
    /// o.check().unwrap();
    /// # std::fs::remove_dir_all(&dir).unwrap();
    /// ```
    pub fn check(&self) -> Result<()> {
        self.check_name()?;
        std::fs::create_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))?;
        if !self.force {
            for p in self.paths() {
                if p.exists() {
                    return Err(Error::invalid(
                        "--out",
                        format!(
                            "{} exists; pass --force to overwrite or choose another --out/--name",
                            p.display()
                        ),
                    ));
                }
            }
        }
        let probe = crate::io::atomic::temp_path(&self.dir.join(format!("{}.probe", self.name)));
        std::fs::write(&probe, b"").map_err(|e| Error::io(&self.dir, e))?;
        let _ = std::fs::remove_file(&probe);
        Ok(())
    }
}

/// The particle image as `write` writes it: as placed in VCCTL 7.0 form; in CEMHYD3D
/// 3.0 form the one-voxel fines are 0 and the other particles numbered from 100
/// ([`vcctl::cemhyd3d_particle_ids`]).
///
/// ```
/// use cempack::io::vcctl::{IdScheme, WriteOptions};
/// let job = cempack::generate::example_job([20, 20, 20], 0.5);
/// let g = cempack::generate::run(&job, &cempack::progress::Silent).unwrap();
/// let w = WriteOptions { ids: IdScheme::Cemhyd3d, ..Default::default() };
/// let p = cempack::generate::written_particle_image(&g, w);
/// assert!(p.ids.iter().all(|&id| id == 0 || id >= 100));
/// ```
pub fn written_particle_image(
    g: &Generated,
    write: WriteOptions,
) -> std::borrow::Cow<'_, ParticleImage> {
    let pimg = &g.placement.particles_image;
    if write.ids != IdScheme::Cemhyd3d {
        return std::borrow::Cow::Borrowed(pimg);
    }
    let mut fine = vec![false; pimg.max_id() as usize + 1];
    for p in &g.placement.particles {
        if p.voxels == 1 {
            fine[p.id as usize] = true;
        }
    }
    std::borrow::Cow::Owned(vcctl::cemhyd3d_particle_ids(pimg, |id| fine[id as usize]))
}

/// Write the images and the particle list (each atomically); with `threads > 1` the
/// two images are written concurrently (same bytes either way). Returns the paths.
pub fn write_images(g: &Generated, out: &OutputSpec, threads: usize) -> Result<Vec<PathBuf>> {
    let [img_p, pimg_p, csv_p, _] = out.paths();
    let pimg = written_particle_image(g, out.write);
    let write_img = |img: &PhaseImage| {
        crate::io::atomic::write_file(&img_p, |w| vcctl::write_img(w, img, out.write))
    };
    let write_pimg = |p: &ParticleImage| {
        crate::io::atomic::write_file(&pimg_p, |w| vcctl::write_pimg(w, p, out.write))
    };
    if threads > 1 {
        std::thread::scope(|s| {
            let h = s.spawn(|| write_pimg(&pimg));
            let a = write_img(&g.placement.phases);
            let b = h.join().expect("writer thread");
            a.and(b)
        })?;
    } else {
        write_img(&g.placement.phases)?;
        write_pimg(&pimg)?;
    }
    crate::io::atomic::write_file(&csv_p, |w| {
        crate::io::particles::write(w, &g.placement.particles)
    })?;
    Ok(vec![img_p, pimg_p, csv_p])
}

/// Write the summary JSON atomically.
pub fn write_summary(path: &Path, s: &Summary) -> Result<()> {
    crate::io::atomic::write_file(path, |w| {
        serde_json::to_writer_pretty(&mut *w, s)
            .map_err(|e| Error::invalid("summary", e.to_string()))?;
        use std::io::Write;
        writeln!(w)?;
        Ok(())
    })
}
