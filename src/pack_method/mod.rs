//! Microstructures cut from a packed bed: `cempack generate --method pack` and the
//! choice of `--method auto`.
//!
//! The target (w/c, solid fraction or porosity) is met by the packing engine of
//! [`crate::engine`] with the friction coefficient as the knob:
//!
//! 1. [`crate::generate::plan`] turns the mix into particle counts for the requested box.
//!    The classes of nominal diameter `min_diameter` voxels and above are the *packed*
//!    grains; the smaller ones and the one-voxel fines are the *fines*, added by RSA
//!    afterwards. The packed grains must fill `phi_c = packed voxels / box voxels` of
//!    the box.
//! 2. `cof` is interpolated (monotone) from a calibration table
//!    ([`crate::calibrate::CalibrationTable`]) at `phi_c`, or given.
//! 3. A bed of the box's x-y size is packed from an RSA cloud (see [`bed_for`]): the
//!    packed classes scaled to a bed `nz + 2 * margin + d` tall, where the margin is the
//!    engine's bulk-window rule (2 volume-mean diameters) and at least the wall-effect
//!    thickness `wall_um` (20 um, the paper's). The delivered box is cut from
//!    `[margin, top - margin)`, at the height whose packed fraction (from the engine's
//!    exact z-profile) is nearest `phi_c` (ties to the most central): periodic in x and
//!    y, **not periodic in z**. The choice of height absorbs part of the bed-to-bed
//!    noise (about +-0.02 on a 100x100 bed in the steep part of phi(cof)).
//! 4. The fines are scaled by the packed voxels actually in the box (so the PSD holds)
//!    and placed by RSA into its pores (no grain crosses the z faces).
//! 5. If the achieved solid fraction is further than `tolerance` from the target, `cof`
//!    is refined on fresh runs with the same seed (common random numbers: a change of
//!    the bed is then due to `cof`, not to a new cloud), by the secant through the last
//!    two rounds (the table's slope after the first) until the rounds bracket the target,
//!    then by bisection, up to `max_rounds` runs. The round nearest the target is
//!    delivered; a miss is a warning in the summary. A bed that comes out too dense to
//!    hold the box is not deliverable but still steers the refinement.
//!
//! Every round is recorded in [`PackReport`], which goes into the summary JSON
//! (`formats/summary-json.md`, key `packing`). Design and figures: `formats/engine.md`,
//! `reports/pack-method.md`.

use crate::calibrate::CalibrationTable;
use crate::engine::{self, BedSpec, GrainClass, PackParams};
use crate::error::{Error, Result};
use crate::generate::{self, Generated, Job, PhasePlan};
use crate::grain::GrainLibrary;
use crate::image::{ParticleImage, PhaseImage};
use crate::lattice::Lattice;
use crate::particle::Particle;
use crate::phase::PhaseId;
use crate::progress::Progress;
use crate::rsa::{self, ClassRequest, Placement};
use rand::seq::SliceRandom;

pub mod cell;

/// Where the pack method packs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// The periodic cell: periodic in x, y and z, every planned grain.
    #[default]
    Cell,
    /// A box cut from the paper's walled bed (periodic in x and y only).
    Bed,
}

/// Where `cof` comes from.
#[derive(Debug, Clone)]
pub enum CofSource {
    /// Interpolated from a table, refined on fresh runs; `String` says which table.
    Table(Box<CalibrationTable>, String),
    /// Given: one run, no refinement.
    Fixed(f64),
}

/// Settings of the pack method.
#[derive(Debug, Clone)]
pub struct PackMethod {
    /// Where `cof` comes from.
    pub cof: CofSource,
    /// Smallest nominal diameter (voxels) packed by the engine; smaller grains are fines.
    pub min_diameter: u32,
    /// Largest accepted distance of the achieved solid fraction from the target.
    pub tolerance: f64,
    /// Most engine runs.
    pub max_rounds: u32,
    /// Wall-effect thickness in micrometres: the least margin kept from the floor and the
    /// bed top.
    pub wall_um: f64,
    /// Engine parameters (`cof` and `seed` are set per round).
    pub params: PackParams,
    /// The cell or the bed.
    pub protocol: Protocol,
    /// The cell's compression protocol (its `contact` is replaced by `params`).
    pub cell: engine::cell::CellParams,
}

impl PackMethod {
    /// The defaults: `min_diameter` 5, tolerance 0.005, 6 rounds, 20 um wall effect,
    /// the engine's defaults with a 500-iteration window and a 5000-iteration cap (the
    /// bulk packing fraction of a 100x100 cement bed stops drifting by ~3000
    /// iterations; `reports/pack-method.md`).
    ///
    /// ```
    /// let m = cempack::pack_method::PackMethod::new(cempack::pack_method::CofSource::Fixed(0.7));
    /// assert_eq!(m.min_diameter, 5);
    /// ```
    pub fn new(cof: CofSource) -> Self {
        let mut params = PackParams::default();
        params.stop.max_iterations = 5000;
        PackMethod {
            cof,
            min_diameter: 5,
            tolerance: 0.005,
            max_rounds: 6,
            wall_um: 20.0,
            params,
            protocol: Protocol::Cell,
            cell: engine::cell::CellParams::default(),
        }
    }
}

pub use crate::summary::{PackReport, PackRound};

/// The packed part of a job: the bed to build and the fines to add.
#[derive(Debug, Clone)]
pub struct BedPlan {
    /// The bed (box x-y, grains scaled to its height).
    pub spec: BedSpec,
    /// Phase of every bed grain, class by class in the order of `spec.classes`.
    pub phases: Vec<PhaseId>,
    /// Packed voxels the plan puts in the box.
    pub packed_voxels: u64,
    /// Margin from the floor and the top, voxels.
    pub margin: usize,
    /// The plan of every phase (box-sized).
    pub plan: Vec<PhasePlan>,
}

/// Volume-weighted mean of the nominal diameters of `classes` (diameter, voxels).
fn mean_diameter(classes: &[(u32, u64)]) -> f64 {
    let v: f64 = classes.iter().map(|c| c.1 as f64).sum();
    let vd: f64 = classes.iter().map(|c| c.0 as f64 * c.1 as f64).sum();
    if v > 0.0 {
        vd / v
    } else {
        1.0
    }
}

/// A packed class: nominal diameter, shape size, grains per phase.
pub(crate) type PackedClass = (u32, u32, Vec<(PhaseId, usize)>);

/// Plan the bed of a job: which grains are packed, how tall the bed is, how many of each.
///
/// ```
/// let job = cempack::generate::example_job([60, 60, 60], 0.3);
/// let plan = cempack::generate::plan(&job, &cempack::GrainLibrary::new()).unwrap();
/// let b = cempack::pack_method::bed_for(&job, &plan, 5, 20.0, 1).unwrap();
/// assert_eq!(b.spec.dims[0], 60);
/// assert!(b.spec.classes.iter().all(|c| c.size >= 5));
/// assert_eq!(b.phases.len(), b.spec.classes.iter().map(|c| c.count).sum::<usize>());
/// ```
pub fn bed_for(
    job: &Job,
    plan: &[PhasePlan],
    min_diameter: u32,
    wall_um: f64,
    seed: u64,
) -> Result<BedPlan> {
    let lib = GrainLibrary::new();
    let rule = job.digitisation;
    let [nx, ny, nz] = job.lattice.dims;
    // Packed classes: (diameter, size, per-phase counts).
    let mut packed: Vec<PackedClass> = Vec::new();
    for p in plan {
        for c in p
            .classes
            .iter()
            .filter(|c| c.diameter >= min_diameter.max(2) && c.count > 0)
        {
            match packed.iter_mut().find(|e| e.0 == c.diameter) {
                Some(e) => e.2.push((p.phase, c.count)),
                None => packed.push((c.diameter, c.size, vec![(p.phase, c.count)])),
            }
        }
    }
    packed.sort_by_key(|e| std::cmp::Reverse(e.0));
    if packed.is_empty() {
        return Err(Error::invalid(
            "min-diameter",
            format!("no grain of the mix is {min_diameter} voxels or larger: nothing to pack"),
        ));
    }
    let vol = |size: u32| lib.volume(rule, size) as u64;
    let packed_voxels: u64 = packed
        .iter()
        .map(|e| e.2.iter().map(|x| x.1 as u64).sum::<u64>() * vol(e.1))
        .sum();
    let d_mean = mean_diameter(
        &packed
            .iter()
            .map(|e| (e.0, e.2.iter().map(|x| x.1 as u64).sum::<u64>() * vol(e.1)))
            .collect::<Vec<_>>(),
    );
    let margin = ((2.0 * d_mean).round() as usize)
        .max((wall_um / job.lattice.resolution_um).ceil() as usize);
    // 25 % taller than the plan needs at phi_c: a round whose bed comes out denser than
    // planned still leaves the box inside its bulk.
    let height = ((nz + 2 * margin + d_mean.ceil() as usize) as f64 * 1.25).ceil() as usize;
    let scale = height as f64 / nz as f64;
    let mut rng = crate::rng::stream(seed, "pack-phases");
    let mut classes = Vec::new();
    let mut phases = Vec::new();
    for (_, size, per_phase) in &packed {
        let total: usize = per_phase.iter().map(|x| x.1).sum();
        let count = ((total as f64 * scale).round() as usize).max(1);
        // Phases in proportion to the plan (largest remainder), shuffled.
        let mut assigned: Vec<PhaseId> = Vec::with_capacity(count);
        let mut rema: Vec<(f64, PhaseId)> = Vec::new();
        for &(ph, c) in per_phase {
            let exact = count as f64 * c as f64 / total as f64;
            assigned.extend(std::iter::repeat_n(ph, exact.floor() as usize));
            rema.push((exact - exact.floor(), ph));
        }
        rema.sort_by(|a, b| b.0.total_cmp(&a.0));
        for k in 0..count - assigned.len() {
            assigned.push(rema[k % rema.len()].1);
        }
        assigned.shuffle(&mut rng);
        phases.extend(assigned);
        classes.push(GrainClass { size: *size, count });
    }
    let solid: u64 = classes.iter().map(|c| c.count as u64 * vol(c.size)).sum();
    // The RSA cloud at a solid fraction of 0.05, as `cempack pack` builds it.
    let lz = ((solid as f64 / (nx * ny) as f64 / 0.05).ceil() as usize).max(height + 8);
    Ok(BedPlan {
        spec: BedSpec {
            dims: [nx, ny, lz],
            resolution_um: job.lattice.resolution_um,
            digitisation: rule,
            classes,
        },
        phases,
        packed_voxels,
        margin,
        plan: plan.to_vec(),
    })
}

/// Cut `[0, nz)` above `z0` out of a packed bed into a box walled in z, with the phases
/// of `phases` (bed grain order) and ids renumbered from 2 in bed order.
fn cut(r: &engine::PackResult, phases: &[PhaseId], dims: [usize; 3], z0: usize) -> Placement {
    let (_, bed_ids) = r.rasterise([0, 0, z0], dims);
    let lattice = Lattice::walled_z(dims, r.resolution_um);
    let mut voxels_of = vec![0u32; r.particles.len()];
    for &id in &bed_ids.ids {
        if id >= 2 {
            voxels_of[id as usize - 2] += 1;
        }
    }
    let mut new_id = vec![0u32; r.particles.len()];
    let mut particles = Vec::new();
    for (k, p) in r.particles.iter().enumerate() {
        if voxels_of[k] == 0 {
            continue;
        }
        let id = particles.len() as u32 + 2;
        new_id[k] = id;
        particles.push(Particle {
            id,
            phase: phases[k],
            centre: [p.centre[0], p.centre[1], p.centre[2] - z0 as f64],
            diameter: p.diameter,
            voxels: voxels_of[k],
        });
    }
    let mut voxels = vec![0u8; lattice.len()];
    let mut ids = bed_ids.ids;
    for (v, id) in voxels.iter_mut().zip(ids.iter_mut()) {
        if *id >= 2 {
            let k = *id as usize - 2;
            *v = phases[k];
            *id = new_id[k];
        }
    }
    Placement {
        phases: PhaseImage { lattice, voxels },
        particles_image: ParticleImage { lattice, ids },
        particles,
        shortfalls: Vec::new(),
        grain_shapes: Vec::new(),
    }
}

/// The fines of every phase scaled by `ratio` (packed voxels in the box over planned),
/// the one-voxel fines absorbing the rounding so the fines keep their share exactly.
fn fines_requests(plan: &[PhasePlan], min_diameter: u32, ratio: f64) -> Vec<ClassRequest> {
    let mut out = Vec::new();
    for p in plan {
        let fine: Vec<_> = p
            .classes
            .iter()
            .filter(|c| c.diameter < min_diameter.max(2) || c.size == 0)
            .collect();
        let planned: u64 = fine
            .iter()
            .map(|c| c.count as u64 * c.voxels_each as u64)
            .sum();
        let want = (planned as f64 * ratio).round() as u64;
        let mut got = 0u64;
        for c in fine.iter().filter(|c| c.diameter > 1) {
            let n = (c.count as f64 * ratio).round() as u64;
            let n = n.min((want - got.min(want)) / c.voxels_each.max(1) as u64);
            got += n * c.voxels_each as u64;
            out.push(ClassRequest {
                phase: p.phase,
                diameter: c.diameter,
                count: n as usize,
            });
        }
        out.push(ClassRequest {
            phase: p.phase,
            diameter: 1,
            count: (want - got.min(want)) as usize,
        });
    }
    out
}

/// What a deliverable round leaves: the box, the bed top, the cut, the fines' voxels.
type Delivery = (Placement, usize, [usize; 2], u64);

/// One round: pack at `cof`, cut, add the fines (no box when the bed came out too
/// short to cut it from its bulk).
fn round(
    job: &Job,
    m: &PackMethod,
    bed: &BedPlan,
    cof: f64,
    progress: &dyn Progress,
) -> Result<(PackRound, Option<Delivery>)> {
    let started = std::time::Instant::now();
    let mut params = m.params.clone();
    params.cof = cof;
    params.seed = crate::rng::derive_seed(job.seed, "pack-engine");
    params.phase = bed.phases.first().copied().unwrap_or(crate::phase::C3S);
    let r = engine::run(&params, &bed.spec, progress)?;
    let seconds = started.elapsed().as_secs_f64();
    let [nx, ny, nz] = job.lattice.dims;
    let top = r.top();
    let (lo, hi) = (
        bed.margin,
        top.min(r.measures.profile.len()).saturating_sub(bed.margin),
    );
    if hi < lo + nz {
        // Too dense for the bed to hold the box: not deliverable, but its bulk packing
        // fraction still tells the refinement which way to go.
        let want = bed.packed_voxels as f64 / job.lattice.len() as f64;
        let target = generate::solid_fraction_of(job)?;
        let est = r.measures.packing_fraction_bulk * target / want.max(1e-12);
        return Ok((
            PackRound {
                cof,
                seed: params.seed,
                bed_packing_fraction_bulk: r.measures.packing_fraction_bulk,
                bed_coordination_mean: r.measures.coordination_mean,
                packed_fraction: r.measures.packing_fraction_bulk,
                solid_fraction: est,
                iterations: r.iterations,
                stop_reason: format!("bed-too-short ({top} voxels)"),
                seconds,
                threads: params.threads,
            },
            None,
        ));
    }
    // The cut: of the heights inside [margin, top - margin), the one whose packed
    // fraction is nearest the plan's (ties to the most central). Packed voxels per slice
    // come from the engine's exact z-profile.
    let want = bed.packed_voxels as f64 / job.lattice.len() as f64;
    let slab = |z0: usize| r.measures.profile[z0..z0 + nz].iter().sum::<f64>() / nz as f64;
    let centre = lo + (hi - lo - nz) / 2;
    let z0 = (lo..=hi - nz)
        .min_by(|&a, &b| {
            let ka = ((slab(a) - want).abs(), a.abs_diff(centre));
            let kb = ((slab(b) - want).abs(), b.abs_diff(centre));
            ka.partial_cmp(&kb).unwrap_or(std::cmp::Ordering::Equal)
        })
        .unwrap_or(centre);
    let cut_placement = cut(&r, &bed.phases, [nx, ny, nz], z0);
    let packed_in_box = cut_placement
        .particles_image
        .ids
        .iter()
        .filter(|&&i| i != 0)
        .count() as u64;
    let ratio = packed_in_box as f64 / bed.packed_voxels.max(1) as f64;
    let fines = fines_requests(&bed.plan, m.min_diameter, ratio);
    let target = generate::solid_fraction_of(job)?;
    let mut rng = crate::rng::stream(job.seed, "pack-fines");
    let placement = rsa::place_onto(
        cut_placement,
        job.digitisation,
        &fines,
        &job.rsa,
        target,
        &mut rng,
        progress,
    )?;
    let n = job.lattice.len() as f64;
    let solid_voxels = placement.phases.voxels.iter().filter(|&&v| v != 0).count() as u64;
    // What RSA actually added (the requests, less any reported shortfall).
    let fines_voxels = solid_voxels - packed_in_box;
    let solid = solid_voxels as f64 / n;
    Ok((
        PackRound {
            cof,
            seed: params.seed,
            bed_packing_fraction_bulk: r.measures.packing_fraction_bulk,
            bed_coordination_mean: r.measures.coordination_mean,
            packed_fraction: packed_in_box as f64 / n,
            solid_fraction: solid,
            iterations: r.iterations,
            stop_reason: r.stop_reason.name().into(),
            seconds,
            threads: params.threads,
        },
        Some((placement, top, [z0, z0 + nz], fines_voxels)),
    ))
}

/// Solid fractions of the box the table can reach: its packed-fraction range over the
/// packed share of the solids.
fn reachable(table: &CalibrationTable, packed_share: f64) -> [f64; 2] {
    let (lo, hi) = table.range();
    [lo / packed_share, hi / packed_share]
}

/// What `--method auto` does with a job and a table: `Ok(true)` to pack, `Ok(false)`
/// (with the reason) for RSA below the table's range, an error above it.
///
/// ```
/// # let p = |c: f64, f: f64| cempack::calibrate::CalibrationPoint::from_runs(c, &[(1, f, 6.0, 1, String::new())]);
/// # let t = cempack::calibrate::CalibrationTable { schema_version: 2, engine: String::new(), digitisation: "genmic".into(), resolution_um: 1.0, grains: String::new(), engine_settings: cempack::calibrate::EngineSettings::of(&Default::default()), points: vec![p(0.0, 0.62), p(2.0, 0.40)], grains_key: None, dims: None, min_diameter: None, protocol: None };
/// let job = cempack::generate::example_job([60, 60, 60], 0.6);
/// let plan = cempack::generate::plan(&job, &cempack::GrainLibrary::new()).unwrap();
/// let (pack, why) = cempack::pack_method::choose(&job, &plan, &t, 5).unwrap();
/// assert!(!pack && why.contains("RSA"));
/// ```
pub fn choose(
    job: &Job,
    plan: &[PhasePlan],
    table: &CalibrationTable,
    min_diameter: u32,
) -> Result<(bool, String)> {
    let bed = bed_for(job, plan, min_diameter, 0.0, job.seed)?;
    let n = job.lattice.len() as f64;
    let solid = generate::solid_fraction_of(job)?;
    let phi_c = bed.packed_voxels as f64 / n;
    let share = phi_c / solid;
    let (lo, hi) = table.range();
    let [slo, shi] = reachable(table, share);
    if phi_c > hi {
        return Err(Error::invalid(
            "target",
            format!(
                "solid fraction {solid:.4} (porosity {:.4}) is denser than the densest calibrated packing: the packed grains would need {phi_c:.4}, the table reaches {lo:.4} to {hi:.4}; reachable solid fractions {slo:.4} to {shi:.4} (porosity {:.4} to {:.4})",
                1.0 - solid,
                1.0 - shi,
                1.0 - slo
            ),
        ));
    }
    if phi_c < lo {
        return Ok((
            false,
            format!(
                "auto: RSA, the target solid fraction {solid:.4} is looser than the loosest calibrated packing (solid fraction {slo:.4})"
            ),
        ));
    }
    Ok((
        true,
        format!(
            "auto: pack, the target solid fraction {solid:.4} lies inside the calibrated range {slo:.4} to {shi:.4}"
        ),
    ))
}

/// Generate `job` by packing: see the module docs.
///
/// ```no_run
/// use cempack::pack_method::{run, CofSource, PackMethod};
/// let job = cempack::generate::example_job([60, 60, 60], 0.3);
/// let plan = cempack::generate::plan(&job, &cempack::GrainLibrary::new()).unwrap();
/// let (g, report) = run(&job, &plan, &PackMethod::new(CofSource::Fixed(0.7)), "pack".into(), &cempack::progress::Silent).unwrap();
/// assert_eq!(report.rounds.len(), 1);
/// assert!(!report.z_periodic);
/// # let _ = g;
/// ```
pub fn run(
    job: &Job,
    plan: &[PhasePlan],
    m: &PackMethod,
    method_reason: String,
    progress: &dyn Progress,
) -> Result<(Generated, PackReport)> {
    if m.protocol == Protocol::Cell {
        return cell::run(job, plan, m, method_reason, progress);
    }
    m.params.validate()?;
    let bed = bed_for(job, plan, m.min_diameter, m.wall_um, job.seed)?;
    let n = job.lattice.len() as f64;
    let solid_target = generate::solid_fraction_of(job)?;
    let phi_c = bed.packed_voxels as f64 / n;
    let share = phi_c / solid_target.max(1e-12);
    let (cof0, table_name, reach, refine) = match &m.cof {
        CofSource::Fixed(c) => (*c, None, None, false),
        CofSource::Table(t, name) => {
            t.check_current(job.digitisation.name())?;
            t.check_settings(&m.params)?;
            (
                t.cof_for(phi_c)?,
                Some(name.clone()),
                Some(reachable(t, share)),
                true,
            )
        }
    };
    let mut rounds: Vec<PackRound> = Vec::new();
    let mut best: Option<(usize, Placement, usize, [usize; 2], u64)> = None;
    let mut cof = cof0;
    let rounds_max = if refine { m.max_rounds.max(1) } else { 1 };
    for k in 0..rounds_max {
        let (r, delivery) = round(job, m, &bed, cof, progress)?;
        let err = r.solid_fraction - solid_target;
        let deliverable = delivery.is_some();
        if let Some((placement, top, cut_z, fines)) = delivery {
            let better = best
                .as_ref()
                .map(|b| err.abs() < (rounds[b.0].solid_fraction - solid_target).abs())
                .unwrap_or(true);
            if better {
                best = Some((k as usize, placement, top, cut_z, fines));
            }
        }
        rounds.push(r);
        if (deliverable && err.abs() <= m.tolerance) || k + 1 == rounds_max {
            break;
        }
        cof = next_cof(&rounds, solid_target, &m.cof, share);
    }
    let Some((idx, placement, top, cut_z, fines_voxels)) = best else {
        return Err(Error::invalid(
            "pack",
            format!(
                "every bed came out too dense to cut {} voxels from its bulk (rounds: {}); the table does not fit this mix: calibrate it (--calibration) or use --method rsa",
                job.lattice.dims[2],
                rounds
                    .iter()
                    .map(|r| format!("cof {:.3}: phi {:.4}", r.cof, r.bed_packing_fraction_bulk))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    };
    let generated = Generated {
        job: job.clone(),
        solid_fraction_target: solid_target,
        plan: bed.plan.clone(),
        placement,
    };
    Ok((
        generated,
        PackReport {
            method_reason,
            table: table_name,
            reachable_solid_fraction: reach,
            min_diameter: m.min_diameter,
            packed_fraction_target: phi_c,
            solid_fraction_target: solid_target,
            cof_predicted: cof0,
            cof_used: rounds[idx].cof,
            tolerance: m.tolerance,
            delivered_round: idx,
            rounds,
            bed_dims: bed.spec.dims,
            bed_top: top,
            margin_voxels: bed.margin,
            cut_z,
            z_periodic: false,
            fines_voxels,
            protocol: "bed".into(),
            cell: None,
        },
    ))
}

/// The next `cof`: bisection once the rounds bracket the target (the largest cof that
/// came out too dense, the smallest too loose); before that the secant through the last
/// two rounds, or the table's local slope when there is one round or the secant is not
/// falling.
fn next_cof(rounds: &[PackRound], target: f64, source: &CofSource, share: f64) -> f64 {
    let last = rounds.last().expect("a round");
    // Bracket: the largest cof that came out too dense, the smallest too loose.
    let dense = rounds
        .iter()
        .filter(|r| r.solid_fraction > target)
        .map(|r| r.cof)
        .fold(f64::NEG_INFINITY, f64::max);
    let loose = rounds
        .iter()
        .filter(|r| r.solid_fraction < target)
        .map(|r| r.cof)
        .fold(f64::INFINITY, f64::min);
    let slope = if rounds.len() >= 2 {
        let prev = &rounds[rounds.len() - 2];
        let dc = last.cof - prev.cof;
        if dc.abs() > 1e-9 {
            (last.solid_fraction - prev.solid_fraction) / dc
        } else {
            0.0
        }
    } else {
        0.0
    };
    let slope = if slope < 0.0 {
        slope
    } else {
        match source {
            CofSource::Table(t, _) => table_slope(t, last.cof) / share.max(1e-12),
            CofSource::Fixed(_) => -0.1,
        }
    };
    if dense.is_finite() && loose.is_finite() && dense < loose {
        // Bracketed: bisection, robust to the bed-to-bed noise that makes secants jump.
        return 0.5 * (dense + loose);
    }
    let c = last.cof + (target - last.solid_fraction) / slope;
    if c.is_finite() {
        c.max(0.0)
    } else {
        last.cof
    }
}

/// d phi / d cof of the table around `cof` (negative), from the bracketing points of
/// its monotone fit.
fn table_slope(t: &CalibrationTable, cof: f64) -> f64 {
    let pts = t.monotone();
    if pts.len() < 2 {
        return -0.1;
    }
    let k = pts
        .windows(2)
        .position(|w| cof <= w[1].0)
        .unwrap_or(pts.len() - 2);
    let (a, b) = (pts[k], pts[k + 1]);
    let s = (b.1 - a.1) / (b.0 - a.0);
    if s.is_finite() && s < 0.0 {
        s
    } else {
        -0.1
    }
}

/// The friction coefficients of an on-the-fly calibration.
pub const CALIBRATION_COFS: [f64; 7] = [0.0, 0.3, 0.7, 1.0, 1.5, 2.0, 3.0];

/// The seeds of an on-the-fly calibration (each cof is run once per seed; the built-in
/// tables use two, `examples/builtin_tables.rs`).
pub const CALIBRATION_SEEDS: [u64; 1] = [1];

/// The bed an on-the-fly calibration runs for `job`: the bed of [`bed_for`] for the
/// job's x-y size and a height of at most 100 voxels, with its grains counted for a
/// packed fraction of 0.5 (the bulk packing fraction does not depend on the count once
/// the bed is tall enough).
///
/// ```
/// let job = cempack::generate::example_job([60, 60, 60], 0.4);
/// let spec = cempack::pack_method::calibration_bed(&job, 5, 20.0).unwrap();
/// assert_eq!(&spec.dims[..2], &[60, 60]);
/// ```
pub fn calibration_bed(job: &Job, min_diameter: u32, wall_um: f64) -> Result<BedSpec> {
    let lib = GrainLibrary::new();
    let probe = bed_for(job, &generate::plan(job, &lib)?, min_diameter, wall_um, 1)?;
    let n = job.lattice.len() as f64;
    let share = probe.packed_voxels as f64 / n / generate::solid_fraction_of(job)?;
    let mut j = job.clone();
    j.lattice.dims[2] = j.lattice.dims[2].min(100);
    j.target = crate::mix::Target::SolidFraction((0.5 / share).min(0.95));
    // Another box and target: the calibration bed has a plan of its own.
    Ok(bed_for(&j, &generate::plan(&j, &lib)?, min_diameter, wall_um, 1)?.spec)
}

/// The grains key of the packed grains of `job`: every class of `min_diameter` and up,
/// with its share of the mix's requested volume (phases weighted by their fractions),
/// [`crate::calibrate::grains_key_of_shares`] to 4 decimals. It depends on the PSDs, the
/// rule, the resolution and `min_diameter`, not on the box or the target.
///
/// ```
/// let a = cempack::generate::example_job([60, 60, 60], 0.4);
/// let mut b = cempack::generate::example_job([60, 60, 60], 0.3);
/// b.lattice.dims = [80, 80, 70];
/// let plan = |j| cempack::generate::plan(j, &cempack::GrainLibrary::new()).unwrap();
/// let ka = cempack::pack_method::grains_key_for(&a, &plan(&a), 5).unwrap();
/// assert!(ka.starts_with("genmic 1um "));
/// assert_eq!(ka, cempack::pack_method::grains_key_for(&b, &plan(&b), 5).unwrap());
/// ```
pub fn grains_key_for(job: &Job, plan: &[PhasePlan], min_diameter: u32) -> Result<String> {
    let mut shares: Vec<(u32, f64)> = Vec::new();
    for (p, spec) in plan.iter().zip(&job.phases) {
        for c in p
            .classes
            .iter()
            .filter(|c| c.diameter >= min_diameter.max(2) && c.size > 0)
        {
            let v = spec.fraction * c.requested_fraction;
            match shares.iter_mut().find(|e| e.0 == c.size) {
                Some(e) => e.1 += v,
                None => shares.push((c.size, v)),
            }
        }
    }
    shares.sort_by_key(|e| std::cmp::Reverse(e.0));
    Ok(crate::calibrate::grains_key_of_shares(
        job.digitisation,
        job.lattice.resolution_um,
        &shares,
        4,
    ))
}

/// Calibrate the engine for the packed grains of `job` ([`calibration_bed`], the cofs of
/// [`CALIBRATION_COFS`], the engine settings of `m`), one run per cof and seed
/// ([`CALIBRATION_SEEDS`] on the fly).
pub fn calibrate_for(
    job: &Job,
    plan: &[PhasePlan],
    m: &PackMethod,
    grains: &str,
    seeds: &[u64],
) -> Result<CalibrationTable> {
    if m.protocol == Protocol::Cell {
        return cell::calibrate(
            job,
            plan,
            m,
            grains,
            &cell::CALIBRATION_COFS,
            seeds,
            &crate::progress::Silent,
        );
    }
    let spec = calibration_bed(job, m.min_diameter, m.wall_um)?;
    let mut t = crate::calibrate::run_grid(&m.params, &spec, &CALIBRATION_COFS, seeds, grains)?;
    t.grains_key = Some(grains_key_for(job, plan, m.min_diameter)?);
    t.min_diameter = Some(m.min_diameter);
    Ok(t)
}

/// The file name of the cached table for `job`'s packed grains and `m`'s engine
/// settings: `calibration-<16 hex digits of SHA-256>.json` of the grains key, the engine
/// id, the [`crate::calibrate::EngineSettings`] as JSON, the bed size and the wall margin.
///
/// ```
/// use cempack::pack_method::*;
/// let job = cempack::generate::example_job([60, 60, 60], 0.4);
/// let plan = cempack::generate::plan(&job, &cempack::GrainLibrary::new()).unwrap();
/// let n = cache_name(&job, &plan, &PackMethod::new(CofSource::Fixed(0.0))).unwrap();
/// assert!(n.starts_with("calibration-") && n.ends_with(".json"));
/// ```
pub fn cache_name(job: &Job, plan: &[PhasePlan], m: &PackMethod) -> Result<String> {
    use sha2::Digest;
    let key = grains_key_for(job, plan, m.min_diameter)?;
    // The typed settings a table records and is checked against (not the seed, the cof
    // or the thread count, which do not make another table).
    let value = serde_json::to_string(&crate::calibrate::EngineSettings::of(&m.params))
        .map_err(|e| crate::Error::invalid("calibration cache", e.to_string()))?;
    let (id, protocol) = match m.protocol {
        Protocol::Cell => (
            crate::calibrate::cell_id(),
            format!(
                "|cell {:?} {:?}",
                cell::settings_of(&m.cell),
                job.lattice.dims
            ),
        ),
        Protocol::Bed => (crate::calibrate::engine_id(), String::new()),
    };
    let text = format!(
        "{key}|{}|{}|{:?}|{}{protocol}",
        id,
        value,
        [
            job.lattice.dims[0],
            job.lattice.dims[1],
            job.lattice.dims[2].min(100)
        ],
        m.wall_um
    );
    let h = sha2::Sha256::digest(text.as_bytes());
    let hex: String = h.iter().take(8).map(|b| format!("{b:02x}")).collect();
    Ok(format!("calibration-{hex}.json"))
}

/// Where a table came from.
#[derive(Debug, Clone, PartialEq)]
pub enum TableOrigin {
    /// `--calibration FILE`.
    File(std::path::PathBuf),
    /// Built into cempack, by name.
    Builtin(&'static str),
    /// Found in the cache folder.
    Cached(std::path::PathBuf),
    /// Made now and written to the cache folder.
    Calibrated(std::path::PathBuf),
}

impl std::fmt::Display for TableOrigin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TableOrigin::File(p) => write!(f, "file {}", p.display()),
            TableOrigin::Builtin(n) => write!(f, "built-in {n}"),
            TableOrigin::Cached(p) => write!(f, "cached {}", p.display()),
            TableOrigin::Calibrated(p) => write!(f, "calibrated now, cached at {}", p.display()),
        }
    }
}

/// Read a table file, naming the file in every error.
pub fn read_table(path: &std::path::Path) -> Result<CalibrationTable> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text)
        .map_err(|e| Error::parse(e.line(), "calibration", e.to_string()).in_file(path))
}

/// The table for `job`: `file` if given (it must be current and made with `m`'s engine
/// settings, [`CalibrationTable::check_settings`]), else the built-in one for its grains,
/// else the one in `cache_dir` (either skipped when stale or made with other settings);
/// `None` when there is none (the caller then calibrates with [`calibrate_for`] and
/// [`store_table`]).
pub fn find_table(
    job: &Job,
    plan: &[PhasePlan],
    m: &PackMethod,
    file: Option<&std::path::Path>,
    cache_dir: Option<&std::path::Path>,
) -> Result<Option<(CalibrationTable, TableOrigin)>> {
    let is_cell = m.protocol == Protocol::Cell;
    let settings = is_cell.then(|| cell::settings_of(&m.cell));
    let fits = |t: &CalibrationTable| {
        t.check_current(job.digitisation.name()).is_ok()
            && t.check_settings(&m.params).is_ok()
            && t.check_protocol(is_cell, settings.as_ref()).is_ok()
    };
    if let Some(p) = file {
        let t = read_table(p)?;
        t.check_current(job.digitisation.name())
            .and_then(|()| t.check_settings(&m.params))
            .and_then(|()| t.check_protocol(is_cell, settings.as_ref()))
            .map_err(|e| Error::invalid("calibration", format!("{}: {e}", p.display())))?;
        return Ok(Some((t, TableOrigin::File(p.to_path_buf()))));
    }
    let key = grains_key_for(job, plan, m.min_diameter)?;
    if let Some((name, t)) = crate::calibrate::builtin_for_box(
        &key,
        Some(m.min_diameter),
        is_cell,
        Some(job.lattice.dims),
    ) {
        if fits(&t) {
            return Ok(Some((t, TableOrigin::Builtin(name))));
        }
    }
    if let Some(dir) = cache_dir {
        let p = dir.join(cache_name(job, plan, m)?);
        if p.exists() {
            let t = read_table(&p)?;
            if fits(&t) {
                return Ok(Some((t, TableOrigin::Cached(p))));
            }
        }
    }
    Ok(None)
}

/// Write a table made by [`calibrate_for`] into `cache_dir` (atomically) and return its
/// path.
pub fn store_table(
    job: &Job,
    plan: &[PhasePlan],
    m: &PackMethod,
    t: &CalibrationTable,
    cache_dir: &std::path::Path,
) -> Result<std::path::PathBuf> {
    std::fs::create_dir_all(cache_dir).map_err(|e| Error::io(cache_dir, e))?;
    let p = cache_dir.join(cache_name(job, plan, m)?);
    crate::io::atomic::write_file(&p, |w| {
        serde_json::to_writer_pretty(&mut *w, t)
            .map_err(|e| Error::invalid("calibration", e.to_string()))?;
        Ok(())
    })?;
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cache name follows the engine settings a table is checked against: another
    /// stop window makes another name, another thread count or seed does not.
    #[test]
    fn cache_name_follows_the_engine_settings_only() {
        let job = crate::generate::example_job([60, 60, 60], 0.4);
        let bulk = PackMethod::new(CofSource::Fixed(0.0));
        let mut deep = PackMethod::new(CofSource::Fixed(0.0));
        deep.params.stop.measure = crate::engine::StopMeasure::Deep;
        let mut threads = PackMethod::new(CofSource::Fixed(0.7));
        threads.params.threads = 2;
        threads.params.seed = 9;
        let plan = generate::plan(&job, &GrainLibrary::new()).unwrap();
        let name = |m: &PackMethod| cache_name(&job, &plan, m).unwrap();
        assert_ne!(name(&bulk), name(&deep));
        assert_eq!(name(&bulk), name(&threads));
    }
}
