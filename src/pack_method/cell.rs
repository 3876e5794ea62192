//! The pack method in the periodic cell ([`crate::engine::cell`]): what
//! `cempack generate --method pack|auto` does by default.
//!
//! 1. Every grain the plan puts in the box with a nominal diameter of `min_diameter`
//!    voxels and up is packed, exactly as planned: every class and phase, nothing cut,
//!    nothing rescaled ([`cell_for`]).
//! 2. `cof` comes from a calibration table of the cell (the packed fraction at which
//!    the cell jams at each cof, [`calibrate`]) at the packed fraction the box needs plus
//!    [`AIM_DENSER`], or is given.
//! 3. The cell is compressed from its RSA start to the box. If it stalls first
//!    ([`STALL_PATIENCE`] failed cuts in a row on every axis: the table's cof was a little
//!    too high for this seed), the cof is lowered and the
//!    compression goes on from where it stopped, up to `max_rounds` stages (the last at
//!    cof 0); a given cof is not lowered: a jam is then an error that states the
//!    packed fraction reached.
//! 4. The fines (the smaller classes and the one-voxel fines) of every phase are placed
//!    by RSA into the pores, exactly as planned.
//!
//! The image is periodic in x, y and z, every grain whole (wrapped across the faces),
//! and every phase holds its planned voxels.

use super::{fines_requests, reachable, CofSource, PackMethod, PackReport, PackRound};
use crate::calibrate::{CalibrationPoint, CalibrationTable, EngineSettings, SCHEMA_VERSION};
use crate::engine::cell::{Cell, CellParams, CellSpec, CellStop};
use crate::engine::GrainClass;
use crate::error::{Error, Result};
use crate::generate::{self, Generated, Job, PhasePlan};
use crate::phase::PhaseId;
use crate::progress::Progress;
use crate::rsa::{self, Placement};
use crate::summary::CellReport;
use rand::seq::SliceRandom;

/// How much denser than the box needs the first stage aims in the table: about the
/// seed spread of the jam fraction at cof 1-3 (+-0.02-0.03 for cement140 at 100^3),
/// so that most runs reach the box before they jam and need no lower cof.
pub const AIM_DENSER: f64 = 0.03;

/// Failed cuts in a row on every axis after which a stage at a table's cof counts as
/// jammed and the cof is lowered (the calibration waits `CellParams::patience`, 40, to
/// call a cell jammed; a stage only needs to know that it stalls short of the box).
pub const STALL_PATIENCE: u32 = 10;

/// The friction coefficients of a cell calibration (a wider grid than the bed's: the
/// loose pastes of w/c 0.5-0.6 jam at cof 3-5).
pub const CALIBRATION_COFS: [f64; 8] = [0.0, 0.3, 0.7, 1.0, 1.5, 2.0, 3.0, 5.0];

/// The packed part of a job in the cell: the grains and the phase of each.
#[derive(Debug, Clone)]
pub struct CellPlan {
    /// The cell (the box of the job, the packed classes largest first).
    pub spec: CellSpec,
    /// Phase of every grain, class by class in the order of `spec.classes`.
    pub phases: Vec<PhaseId>,
    /// Packed voxels: the sum of the grains' voxels.
    pub packed_voxels: u64,
}

/// The grains of `plan` of `min_diameter` voxels and up, every one of them, with their
/// phases in exact numbers (shuffled within a class by `seed`).
///
/// ```
/// let job = cempack::generate::example_job([60, 60, 60], 0.4);
/// let plan = cempack::generate::plan(&job, &cempack::GrainLibrary::new()).unwrap();
/// let c = cempack::pack_method::cell::cell_for(&job, &plan, 5, 1).unwrap();
/// let planned: usize = plan.iter().flat_map(|p| &p.classes).filter(|k| k.diameter >= 5 && k.size > 0).map(|k| k.count).sum();
/// assert_eq!(c.phases.len(), planned);
/// assert_eq!(c.spec.dims, [60, 60, 60]);
/// ```
pub fn cell_for(job: &Job, plan: &[PhasePlan], min_diameter: u32, seed: u64) -> Result<CellPlan> {
    let mut packed: Vec<super::PackedClass> = Vec::new();
    let mut packed_voxels = 0u64;
    for p in plan {
        for c in p
            .classes
            .iter()
            .filter(|c| c.diameter >= min_diameter.max(2) && c.size > 0 && c.count > 0)
        {
            packed_voxels += c.count as u64 * c.voxels_each as u64;
            match packed.iter_mut().find(|e| e.1 == c.size) {
                Some(e) => e.2.push((p.phase, c.count)),
                None => packed.push((c.diameter, c.size, vec![(p.phase, c.count)])),
            }
        }
    }
    if packed.is_empty() {
        return Err(Error::invalid(
            "min-diameter",
            format!("no grain of the mix is {min_diameter} voxels or larger: nothing to pack"),
        ));
    }
    packed.sort_by_key(|e| std::cmp::Reverse(e.1));
    let mut rng = crate::rng::stream(seed, "cell-phases");
    let mut classes = Vec::new();
    let mut phases = Vec::new();
    for (_, size, per_phase) in &packed {
        let mut v: Vec<PhaseId> = per_phase
            .iter()
            .flat_map(|&(ph, n)| std::iter::repeat_n(ph, n))
            .collect();
        v.shuffle(&mut rng);
        classes.push(GrainClass {
            size: *size,
            count: v.len(),
        });
        phases.extend(v);
    }
    Ok(CellPlan {
        spec: CellSpec {
            dims: job.lattice.dims,
            resolution_um: job.lattice.resolution_um,
            digitisation: job.digitisation,
            classes,
            to_jam: false,
        },
        phases,
        packed_voxels,
    })
}

/// The cell parameters of a job under `m`: the contact law of `m.params` with `cof`,
/// the cell protocol of `m.cell`, the seed derived from the job's.
fn cell_params(job: &Job, m: &PackMethod, cof: f64) -> CellParams {
    let mut p = m.cell.clone();
    p.contact = m.params.clone();
    p.contact.cof = cof;
    p.contact.seed = crate::rng::derive_seed(job.seed, "pack-cell");
    p
}

/// The next, lower cof after a stage jammed at `cof` (the last stage runs at 0).
fn lower(cof: f64, stages_left: u32) -> f64 {
    if stages_left <= 1 {
        0.0
    } else {
        (cof - (0.25 * cof).max(0.1)).max(0.0)
    }
}

/// Generate `job` by packing its grains in the periodic cell: see the module docs.
///
/// ```
/// use cempack::pack_method::{cell, CofSource, PackMethod};
/// let job = cempack::generate::example_job([60, 60, 60], 0.5);
/// let plan = cempack::generate::plan(&job, &cempack::GrainLibrary::new()).unwrap();
/// let (g, report) = cell::run(&job, &plan, &PackMethod::new(CofSource::Fixed(0.3)), "pack".into(), &cempack::progress::Silent).unwrap();
/// assert!(report.z_periodic);
/// let counts = g.placement.phases.counts();
/// for p in &g.plan {
///     assert_eq!(counts[p.phase as usize], p.target_voxels);
/// }
/// ```
pub fn run(
    job: &Job,
    plan: &[PhasePlan],
    m: &PackMethod,
    method_reason: String,
    progress: &dyn Progress,
) -> Result<(Generated, PackReport)> {
    m.params.validate()?;
    let cp = cell_for(job, plan, m.min_diameter, job.seed)?;
    let n = job.lattice.len() as f64;
    let solid_target = generate::solid_fraction_of(job)?;
    let phi_c = cp.packed_voxels as f64 / n;
    let share = phi_c / solid_target.max(1e-12);
    let (cof0, table_name, reach, adapt) = match &m.cof {
        CofSource::Fixed(c) => (*c, None, None, false),
        CofSource::Table(t, name) => {
            t.check_current(job.digitisation.name())?;
            t.check_settings(&m.params)?;
            // Aimed a little denser than the box needs (the seed spread of a jam, see
            // `AIM_DENSER`): the cell then mostly reaches the box before it jams.
            let (_, densest) = t.range();
            (
                t.cof_for((phi_c + AIM_DENSER).min(densest))?,
                Some(name.clone()),
                Some(reachable(t, share)),
                true,
            )
        }
    };
    let params = cell_params(job, m, cof0);
    let mut cell = Cell::from_rsa(&params, &cp.spec)?;
    let mut rounds: Vec<PackRound> = Vec::new();
    let mut jammed_at = Vec::new();
    let mut cof = cof0;
    let stages = if adapt { m.max_rounds.max(2) } else { 1 };
    for k in 0..stages {
        let started = std::time::Instant::now();
        cell.set_cof(
            cof,
            if adapt {
                STALL_PATIENCE
            } else {
                params.patience
            },
        );
        let stop = cell.run(Some(job.lattice.dims), progress);
        let phi = cell.packing_fraction();
        rounds.push(PackRound {
            cof,
            seed: params.contact.seed,
            bed_packing_fraction_bulk: phi,
            bed_coordination_mean: 0.0,
            packed_fraction: phi,
            solid_fraction: phi / share.max(1e-12),
            iterations: cell.iteration(),
            stop_reason: stop.name().into(),
            seconds: started.elapsed().as_secs_f64(),
            threads: 1,
        });
        match stop {
            CellStop::Target => break,
            CellStop::IterationCap => {
                return Err(Error::invalid(
                    "pack",
                    format!(
                        "the cell reached its safety cap of {} iterations at packed fraction {phi:.4} (target {phi_c:.4})",
                        params.max_iterations
                    ),
                ))
            }
            CellStop::Jammed => {
                jammed_at.push(phi);
                if !adapt {
                    return Err(Error::invalid(
                        "cof",
                        format!(
                            "the given cof {cof} jammed the cell at packed fraction {phi:.4}, looser than the {phi_c:.4} the box needs (solid fraction {:.4} of the target {solid_target:.4}; the cell must reach the box exactly, tolerance 0): give a lower --cof, or leave it out to take it from the calibration",
                            phi / share.max(1e-12)
                        ),
                    ));
                }
                if cof == 0.0 || k + 1 == stages {
                    return Err(Error::invalid(
                        "target",
                        format!(
                            "the cell jams at packed fraction {phi:.4} even at cof {cof}: the box needs {phi_c:.4} (solid fraction {solid_target:.4}); this is denser than the cell packs these grains at this resolution: use a looser target, a finer --resolution-um or --method rsa"
                        ),
                    ));
                }
                cof = lower(cof, stages - k - 1);
            }
        }
    }
    let r = cell.finish(CellStop::Target);
    let (phases_img, particles_image) = r.rasterise(&cp.phases);
    let particles = r
        .particles
        .iter()
        .zip(&cp.phases)
        .map(|(p, &ph)| crate::particle::Particle {
            phase: ph,
            ..p.clone()
        })
        .collect();
    let start = Placement {
        phases: phases_img,
        particles_image,
        particles,
        shortfalls: Vec::new(),
        grain_shapes: Vec::new(),
    };
    let fines = fines_requests(plan, m.min_diameter, 1.0);
    let mut rng = crate::rng::stream(job.seed, "pack-fines");
    let placement = rsa::place_onto(
        start,
        job.digitisation,
        &fines,
        &job.rsa,
        solid_target,
        &mut rng,
        progress,
    )?;
    let solid_voxels = placement.phases.voxels.iter().filter(|&&v| v != 0).count() as u64;
    if let Some(last) = rounds.last_mut() {
        last.bed_coordination_mean = r.coordination_mean;
        last.solid_fraction = solid_voxels as f64 / n;
    }
    let delivered = rounds.len() - 1;
    let report = PackReport {
        method_reason,
        table: table_name,
        reachable_solid_fraction: reach,
        min_diameter: m.min_diameter,
        packed_fraction_target: phi_c,
        solid_fraction_target: solid_target,
        cof_predicted: cof0,
        cof_used: cof,
        tolerance: m.tolerance,
        delivered_round: delivered,
        rounds,
        bed_dims: r.start_dims,
        bed_top: 0,
        margin_voxels: 0,
        cut_z: [0, job.lattice.dims[2]],
        z_periodic: true,
        fines_voxels: solid_voxels - cp.packed_voxels,
        protocol: "cell".into(),
        cell: Some(CellReport {
            start_dims: r.start_dims,
            stop: CellStop::Target.name().into(),
            iterations: r.iterations,
            cuts: r.cuts,
            failed_cuts: r.failed_cuts,
            jammed_at,
            coordination_mean: r.coordination_mean,
            face_contacts_mean: r.face_contacts_mean,
            q6: r.q6,
            rejected_cuts: r.rejected_cuts,
        }),
    };
    let generated = Generated {
        job: job.clone(),
        solid_fraction_target: solid_target,
        plan: plan.to_vec(),
        placement,
    };
    Ok((generated, report))
}

/// The cell settings a cell table records (beside the contact law's).
///
/// ```
/// let s = cempack::pack_method::cell::settings_of(&cempack::engine::cell::CellParams::default());
/// assert_eq!(s.cut_every, 5);
/// ```
pub fn settings_of(p: &CellParams) -> crate::calibrate::CellSettings {
    crate::calibrate::CellSettings {
        cut_every: p.cut_every,
        patience: p.patience,
        start_fraction: p.start_fraction,
    }
}

/// Calibrate the cell for the packed grains of `job`: at every cof of `cofs` and every
/// seed, the job's own grains in a cell compressed from its start until it jams; the
/// packed fraction at the jam is the table's value.
#[allow(clippy::too_many_arguments)]
pub fn calibrate(
    job: &Job,
    plan: &[PhasePlan],
    m: &PackMethod,
    grains: &str,
    cofs: &[f64],
    seeds: &[u64],
    progress: &dyn Progress,
) -> Result<CalibrationTable> {
    let mut cp = cell_for(job, plan, m.min_diameter, 1)?;
    cp.spec.to_jam = true;
    let mut points = Vec::new();
    for &cof in cofs {
        let mut runs = Vec::new();
        for &seed in seeds {
            let mut p = m.cell.clone();
            p.contact = m.params.clone();
            p.contact.cof = cof;
            p.contact.seed = seed;
            progress.note(&format!("calibrate the cell: cof {cof}, seed {seed} ..."));
            let r = crate::engine::cell::run(&p, &cp.spec, &crate::progress::Silent)?;
            runs.push((
                seed,
                r.packing_fraction,
                r.coordination_mean,
                r.iterations,
                r.stop.name().to_string(),
            ));
        }
        points.push(CalibrationPoint::from_runs(cof, &runs));
    }
    let mut settings = EngineSettings::of(&m.params);
    settings.cell = Some(settings_of(&m.cell));
    Ok(CalibrationTable {
        schema_version: SCHEMA_VERSION,
        engine: crate::calibrate::cell_id(),
        digitisation: job.digitisation.name().into(),
        resolution_um: job.lattice.resolution_um,
        grains: grains.into(),
        engine_settings: settings,
        points,
        grains_key: Some(super::grains_key_for(job, plan, m.min_diameter)?),
        dims: Some(job.lattice.dims),
        min_diameter: Some(m.min_diameter),
        protocol: Some("cell".into()),
    })
}
