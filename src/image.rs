//! In-memory voxel images: a [`PhaseImage`] (one phase id per voxel) and a
//! [`ParticleImage`] (one particle id per voxel, 0 for none), both z fastest.

use crate::lattice::Lattice;
use crate::phase::PhaseId;

/// One VCCTL phase id per voxel.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseImage {
    /// The box.
    pub lattice: Lattice,
    /// Phase ids, index order of [`Lattice::index`].
    pub voxels: Vec<PhaseId>,
}

/// One particle id per voxel; 0 means the voxel belongs to no particle.
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleImage {
    /// The box.
    pub lattice: Lattice,
    /// Particle ids, index order of [`Lattice::index`].
    pub ids: Vec<u32>,
}

impl PhaseImage {
    /// An all-pore image.
    ///
    /// ```
    /// let img = cempack::PhaseImage::pore(cempack::Lattice::periodic([2, 2, 2], 1.0));
    /// assert_eq!(img.voxels, vec![0; 8]);
    /// ```
    pub fn pore(lattice: Lattice) -> Self {
        PhaseImage {
            voxels: vec![0; lattice.len()],
            lattice,
        }
    }

    /// Voxel count of each phase id (index = id).
    ///
    /// ```
    /// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([2, 2, 2], 1.0));
    /// img.voxels[3] = 7;
    /// let c = img.counts();
    /// assert_eq!((c[0], c[7]), (7, 1));
    /// ```
    pub fn counts(&self) -> [u64; 256] {
        let mut c = [0u64; 256];
        for &v in &self.voxels {
            c[v as usize] += 1;
        }
        c
    }

    /// Fraction of voxels that are not pore.
    ///
    /// ```
    /// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([2, 2, 1], 1.0));
    /// img.voxels[0] = 1;
    /// assert_eq!(img.solid_fraction(), 0.25);
    /// ```
    pub fn solid_fraction(&self) -> f64 {
        let solid = self.voxels.iter().filter(|&&v| v != 0).count();
        solid as f64 / self.voxels.len().max(1) as f64
    }
}

impl ParticleImage {
    /// An image with no particle.
    ///
    /// ```
    /// let p = cempack::ParticleImage::empty(cempack::Lattice::periodic([2, 2, 2], 1.0));
    /// assert_eq!(p.max_id(), 0);
    /// ```
    pub fn empty(lattice: Lattice) -> Self {
        ParticleImage {
            ids: vec![0; lattice.len()],
            lattice,
        }
    }

    /// The largest particle id.
    ///
    /// ```
    /// let mut p = cempack::ParticleImage::empty(cempack::Lattice::periodic([2, 2, 2], 1.0));
    /// p.ids[1] = 5;
    /// assert_eq!(p.max_id(), 5);
    /// ```
    pub fn max_id(&self) -> u32 {
        self.ids.iter().copied().max().unwrap_or(0)
    }
}
