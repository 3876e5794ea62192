//! The run summary `<name>.json`. Specification: `formats/summary-json.md`.

use crate::phase::PhaseId;
use crate::rsa::Shortfall;
use serde::{Deserialize, Serialize};

/// Version of the summary layout; bumped on any incompatible change.
pub const SCHEMA_VERSION: u32 = 1;

/// Voxels of one phase in the written image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseCount {
    /// VCCTL id.
    pub id: PhaseId,
    /// VCCTL name.
    pub name: String,
    /// Voxels holding it, counted from the image.
    pub voxels: u64,
    /// Fraction of the box.
    pub volume_fraction: f64,
    /// Voxels the plan asked for (absent for pore).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_voxels: Option<u64>,
    /// Specific surface: faces this phase shares with pore per voxel of the phase
    /// (absent for pore; [`crate::analysis::surface`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub specific_surface: Option<f64>,
}

/// The real grain shapes of a run (`--shape`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShapeReport {
    /// What `--shape` named: a built-in set or a folder.
    pub shape: String,
    /// The set's name.
    pub set: String,
    /// Shapes in the set.
    pub shapes_in_set: usize,
    /// Distinct shapes among the placed grains.
    pub shapes_used: usize,
    /// Orientations each shape is drawn in ([`crate::shape::ORIENTATIONS`]).
    pub orientations: u32,
    /// Grains with a real shape (every grain larger than one voxel).
    pub grains: usize,
    /// Shape statistics of the placed grains of at least [`SHAPE_STATS_MIN_VOXELS`]
    /// voxels, measured on the particle image ([`crate::analysis::grains`]).
    pub placed: crate::analysis::grains::GrainMeans,
    /// The same grains' values in the set's geometry table (`nsurfarea`, `nlength`,
    /// `nwidth`; the volume is the placed one), when the set has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table: Option<crate::analysis::grains::GrainMeans>,
}

/// Smallest grain (voxels) in the summary's shape statistics: at 1 um/voxel a grain of
/// about 12 um, coarse enough for its voxel shape to follow the measured one.
pub const SHAPE_STATS_MIN_VOXELS: u64 = 1000;

/// One phase of the cement (a clinker phase or a calcium sulfate) in the written image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CementPhase {
    /// VCCTL id.
    pub id: PhaseId,
    /// VCCTL name.
    pub name: String,
    /// Voxels, counted from the image.
    pub voxels: u64,
    /// Fraction of the cement's volume (of its voxels).
    pub volume_fraction: f64,
    /// Fraction of the cement's mass (cempack's densities).
    pub mass_fraction: f64,
    /// The mass fraction of the cement the job asked for.
    pub target_mass_fraction: f64,
}

/// The cement of a paste: phases 1 to 9 (clinker phases, alkali and calcium sulfates).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CementReport {
    /// The built-in cement the PSD names (`cement140`), null for a PSD file or model.
    pub name: Option<String>,
    /// Where the clinker phases came from: `default (cement140)`, `--clinker NAME`,
    /// `--pfc FILE --correlation ROOT`, or `none` (all cement one phase, id 1).
    pub clinker: String,
    /// Where the calcium sulfates came from: `default (cement140)`, `--phase`, or `none`.
    pub sulfates: String,
    /// Per phase of the cement present in the image or asked for, by id.
    pub phases: Vec<CementPhase>,
}

/// Requested vs achieved PSD of one class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PsdClassRow {
    /// Nominal diameter in voxels (1 = one-voxel fines).
    pub diameter_voxels: u32,
    /// Nominal diameter in um.
    pub diameter_um: f64,
    /// Voxels of one grain.
    pub voxels_each: u32,
    /// Particles placed.
    pub count: usize,
    /// Volume fraction of the phase requested.
    pub requested_fraction: f64,
    /// Volume fraction of the phase achieved (from counts and digitised volumes).
    pub achieved_fraction: f64,
}

/// The PSD of one phase, requested vs achieved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhasePsd {
    /// VCCTL id.
    pub id: PhaseId,
    /// VCCTL name.
    pub name: String,
    /// Where the PSD came from.
    pub psd: String,
    /// Volume fraction of the solids requested.
    pub solids_fraction: f64,
    /// Classes, largest first.
    pub classes: Vec<PsdClassRow>,
}

/// Everything `<name>.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The cempack version that wrote it.
    pub cempack_version: String,
    /// The master seed.
    pub seed: u64,
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// Micrometres per voxel.
    pub resolution_um: f64,
    /// `rsa` (and, with the packing engine, `pack`).
    pub method: String,
    /// The resolved configuration (every option, defaults filled in).
    pub config: serde_json::Value,
    /// Target solid volume fraction.
    pub solid_fraction_target: f64,
    /// Solid volume fraction counted from the written phase image.
    pub solid_fraction: f64,
    /// Pore volume fraction counted from the written phase image.
    pub porosity: f64,
    /// Water/solids mass ratio achieved (pore voxels as water), cempack's densities.
    pub wc_ratio: f64,
    /// The same with CEMHYD3D 3.0's specific gravities
    /// ([`crate::mix::cemhyd3d_specific_gravity`]).
    #[serde(default)]
    pub wc_ratio_cemhyd3d: f64,
    /// Voxels per phase, counted from the image.
    pub phases: Vec<PhaseCount>,
    /// Specific surface of all solids: solid-pore faces per solid voxel.
    #[serde(default)]
    pub specific_surface: f64,
    /// The grain shapes, with `--shape` (absent for spheres).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grain_shapes: Option<ShapeReport>,
    /// The cement: its clinker phases and calcium sulfates, where they came from, and
    /// their mass and volume fractions of the cement.
    #[serde(default)]
    pub cement: CementReport,
    /// Particles placed (one-voxel fines included).
    pub particles: usize,
    /// The largest particle id in the particle image.
    pub max_particle_id: u32,
    /// Requested vs achieved PSD per phase.
    pub psd: Vec<PhasePsd>,
    /// Particles that could not be placed (only with `--allow-shortfall`).
    pub shortfalls: Vec<Shortfall>,
    /// Things the user should know.
    pub warnings: Vec<String>,
    /// The clinker distribution (with `--clinker`): target vs achieved volume and
    /// surface fractions and S(r) errors per phase and split (formats/clinker-summary.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clinker: Option<serde_json::Value>,
    /// Why this method: with `--method auto`, the choice and its reason.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method_reason: Option<String>,
    /// With `--method pack`: the table, every engine round, the cut and the fines
    /// ([`PackReport`], formats/summary-json.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub packing: Option<PackReport>,
    /// Files written.
    pub outputs: Vec<String>,
    /// Wall-clock seconds of the run.
    pub wall_seconds: f64,
}

/// One engine run of the pack method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackRound {
    /// Friction coefficient.
    pub cof: f64,
    /// Engine seed.
    pub seed: u64,
    /// Bulk packing fraction of the bed (the engine's window rule).
    pub bed_packing_fraction_bulk: f64,
    /// Mean coordination of the bed (the paper's Moore rule).
    pub bed_coordination_mean: f64,
    /// Packed voxels in the delivered box over its voxels.
    pub packed_fraction: f64,
    /// Solid fraction of the box with the fines.
    pub solid_fraction: f64,
    /// Engine iterations and why it stopped.
    pub iterations: u64,
    /// Stop reason (`settled` or `iteration-cap`).
    pub stop_reason: String,
    /// Seconds of the engine run.
    pub seconds: f64,
    /// Worker threads the engine ran on.
    #[serde(default)]
    pub threads: usize,
}

/// What the pack method did (the summary's `packing` key).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackReport {
    /// `pack`, or for `--method auto` the choice and its reason.
    pub method_reason: String,
    /// The table used (built-in name, file or cache path), if any.
    pub table: Option<String>,
    /// The table's reachable solid fractions of the box (loosest, densest).
    pub reachable_solid_fraction: Option<[f64; 2]>,
    /// Smallest packed nominal diameter (voxels).
    pub min_diameter: u32,
    /// Packed voxels the box needs over its voxels.
    pub packed_fraction_target: f64,
    /// Solid fraction the box needs.
    pub solid_fraction_target: f64,
    /// `cof` read from the table (or given).
    pub cof_predicted: f64,
    /// `cof` of the delivered round.
    pub cof_used: f64,
    /// Tolerance on the solid fraction.
    pub tolerance: f64,
    /// Every run, in order.
    pub rounds: Vec<PackRound>,
    /// Index in `rounds` of the delivered one.
    pub delivered_round: usize,
    /// The bed's box (x, y as the delivered box).
    pub bed_dims: [usize; 3],
    /// Top of the delivered round's bed.
    pub bed_top: usize,
    /// Margin kept from the floor and the top, voxels.
    pub margin_voxels: usize,
    /// The z-range `[z0, z1)` of the bed that was cut.
    pub cut_z: [usize; 2],
    /// Always false: the box was cut from a walled bed.
    pub z_periodic: bool,
    /// Voxels of fines added by RSA.
    pub fines_voxels: u64,
    /// The packing protocol: `cell` (the periodic cell, `generate`'s default) or `bed`
    /// (a box cut from the paper's walled bed).
    #[serde(default = "bed_protocol")]
    pub protocol: String,
    /// The periodic cell's run (protocol `cell`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cell: Option<CellReport>,
}

fn bed_protocol() -> String {
    "bed".into()
}

/// What the periodic cell did (the `packing.cell` key of the summary).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellReport {
    /// The box the RSA start filled.
    pub start_dims: [usize; 3],
    /// Why the last stage stopped: `target` (the box was reached) or `jammed`.
    pub stop: String,
    /// Iterations of the contact law in all stages.
    pub iterations: u64,
    /// Cuts made per axis (x, y, z).
    pub cuts: [u32; 3],
    /// Cut attempts that found the axis jammed, per axis.
    pub failed_cuts: [u32; 3],
    /// Packed fraction at which a stage jammed before the box was reached (the cof was
    /// then lowered), per stage that jammed.
    pub jammed_at: Vec<f64>,
    /// Mean Moore-shell coordination of the packed grains (the paper's rule).
    pub coordination_mean: f64,
    /// Mean strict face-contact count.
    pub face_contacts_mean: f64,
    /// Global bond-order parameter Q6 of the contact network (0.575 for fcc; near 0
    /// for a disordered packing).
    pub q6: f64,
    /// Cuts undone because they would have left an overlap (always 0 so far).
    pub rejected_cuts: u32,
}
