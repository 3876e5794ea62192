//! A placed particle, as recorded in the particle list.

use crate::phase::PhaseId;
use serde::{Deserialize, Serialize};

/// One placed particle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Particle {
    /// Id in the particle image (from 2; 0 = none).
    pub id: u32,
    /// VCCTL phase id.
    pub phase: PhaseId,
    /// Sphere centre in voxel coordinates (a voxel's centre is at its integer index).
    pub centre: [f64; 3],
    /// Nominal diameter in voxels (1 for a one-voxel fine).
    pub diameter: u32,
    /// Body voxels.
    pub voxels: u32,
}
