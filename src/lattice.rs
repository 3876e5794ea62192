//! The voxel box: dimensions, resolution, boundary per axis and the index order.
//!
//! In memory every image is stored **x outermost, then y, z fastest**, the order of
//! VCCTL 7.0 files: linear index `z + nz * (y + ny * x)`.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// The most voxels a box or an image file may hold: 2^31 (about 1290^3). Every size from a
/// user or a file header is checked against it before anything is allocated; the
/// limits are listed in `formats/limits.md`.
pub const MAX_VOXELS: usize = 1 << 31;

/// The largest grain diameter accepted, in voxels: a grain's shape tables grow as the
/// cube of its diameter (about 0.8 GB at this size), so larger ones are refused before
/// they are built.
pub const MAX_GRAIN_DIAMETER: u32 = 500;

/// Refuse a grain of `diameter` voxels above [`MAX_GRAIN_DIAMETER`].
///
/// ```
/// assert!(cempack::lattice::check_grain_diameter(74, 1.0).is_ok());
/// assert!(cempack::lattice::check_grain_diameter(2000, 1.0).unwrap_err().to_string().contains("500"));
/// ```
pub fn check_grain_diameter(diameter: u32, resolution_um: f64) -> Result<()> {
    if diameter > MAX_GRAIN_DIAMETER {
        return Err(Error::invalid(
            "size",
            format!(
                "a grain of diameter {diameter} voxels ({} um) is above the {MAX_GRAIN_DIAMETER} voxels a grain may have; use a coarser --resolution-um or smaller grains",
                diameter as f64 * resolution_um
            ),
        ));
    }
    Ok(())
}

/// The finest resolution accepted, in micrometres per voxel (10 nm).
pub const MIN_RESOLUTION_UM: f64 = 0.01;

/// The coarsest resolution accepted, in micrometres per voxel.
pub const MAX_RESOLUTION_UM: f64 = 1000.0;

/// The voxel count of `dims`, checked: every edge at least 1, the product computed
/// without overflow and at most [`MAX_VOXELS`]. `what` names the flag, key or file
/// field in the error.
///
/// ```
/// use cempack::lattice::checked_voxels;
/// assert_eq!(checked_voxels([100, 100, 100], "--size").unwrap(), 1_000_000);
/// let e = checked_voxels([4294967296, 4294967296, 1], "--size").unwrap_err();
/// assert!(e.to_string().contains("at most 2147483648"));
/// assert!(checked_voxels([10, 0, 10], "--size").is_err());
/// assert!(checked_voxels([usize::MAX; 3], "--size").is_err());
/// ```
pub fn checked_voxels(dims: [usize; 3], what: &str) -> Result<usize> {
    if dims.contains(&0) {
        return Err(Error::invalid(
            what,
            format!(
                "{}x{}x{} has an empty edge; every edge must be at least 1 voxel",
                dims[0], dims[1], dims[2]
            ),
        ));
    }
    let n = dims[0]
        .checked_mul(dims[1])
        .and_then(|n| n.checked_mul(dims[2]))
        .filter(|&n| n <= MAX_VOXELS);
    n.ok_or_else(|| {
        let exact = dims
            .iter()
            .try_fold(1u128, |n, &d| n.checked_mul(d as u128))
            .map_or_else(
                || format!("{:.3e}", dims.iter().map(|&d| d as f64).product::<f64>()),
                |n| n.to_string(),
            );
        Error::invalid(
            what,
            format!(
                "{}x{}x{} = {exact} voxels; a box may hold at most {MAX_VOXELS} (about 1290^3)",
                dims[0], dims[1], dims[2]
            ),
        )
    })
}

/// Check a resolution in micrometres per voxel: finite and within
/// [`MIN_RESOLUTION_UM`]..=[`MAX_RESOLUTION_UM`]. `what` names the flag or field.
///
/// ```
/// use cempack::lattice::check_resolution;
/// assert!(check_resolution(1.0, "--resolution-um").is_ok());
/// assert!(check_resolution(1e-9, "--resolution-um").unwrap_err().to_string().contains("0.01"));
/// ```
pub fn check_resolution(resolution_um: f64, what: &str) -> Result<()> {
    if resolution_um.is_finite() && (MIN_RESOLUTION_UM..=MAX_RESOLUTION_UM).contains(&resolution_um)
    {
        Ok(())
    } else {
        Err(Error::invalid(
            format!("{what} {resolution_um}"),
            format!(
                "must be a number of um per voxel from {MIN_RESOLUTION_UM} to {MAX_RESOLUTION_UM}"
            ),
        ))
    }
}

/// What happens at the two faces normal to one axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Boundary {
    /// The axis wraps around.
    Periodic,
    /// Solid walls at both ends.
    Wall,
}

/// A voxel box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lattice {
    /// Number of voxels along x, y, z.
    pub dims: [usize; 3],
    /// Micrometres per voxel edge.
    pub resolution_um: f64,
    /// Boundary along x, y, z.
    pub boundary: [Boundary; 3],
}

impl Lattice {
    /// A box periodic in all three axes (the VCCTL convention).
    ///
    /// ```
    /// let l = cempack::Lattice::periodic([4, 5, 6], 1.0);
    /// assert_eq!(l.len(), 120);
    /// ```
    pub fn periodic(dims: [usize; 3], resolution_um: f64) -> Self {
        Lattice {
            dims,
            resolution_um,
            boundary: [Boundary::Periodic; 3],
        }
    }

    /// A box periodic in x and y with walls at the bottom and top (the packing domain).
    ///
    /// ```
    /// let l = cempack::Lattice::walled_z([10, 10, 30], 1.0);
    /// assert_eq!(l.boundary[2], cempack::lattice::Boundary::Wall);
    /// ```
    pub fn walled_z(dims: [usize; 3], resolution_um: f64) -> Self {
        Lattice {
            dims,
            resolution_um,
            boundary: [Boundary::Periodic, Boundary::Periodic, Boundary::Wall],
        }
    }

    /// Number of voxels.
    ///
    /// ```
    /// assert_eq!(cempack::Lattice::periodic([2, 3, 4], 1.0).len(), 24);
    /// ```
    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// True when the box holds no voxel.
    ///
    /// ```
    /// assert!(cempack::Lattice::periodic([0, 3, 4], 1.0).is_empty());
    /// ```
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Linear index of `(x, y, z)`, z fastest.
    ///
    /// ```
    /// let l = cempack::Lattice::periodic([2, 2, 2], 1.0);
    /// assert_eq!(l.index(0, 0, 1), 1);
    /// assert_eq!(l.index(1, 0, 0), 4);
    /// ```
    #[inline]
    pub fn index(&self, x: usize, y: usize, z: usize) -> usize {
        z + self.dims[2] * (y + self.dims[1] * x)
    }

    /// Coordinates of a linear index.
    ///
    /// ```
    /// let l = cempack::Lattice::periodic([3, 4, 5], 1.0);
    /// assert_eq!(l.coords(l.index(2, 3, 4)), [2, 3, 4]);
    /// ```
    #[inline]
    pub fn coords(&self, i: usize) -> [usize; 3] {
        let z = i % self.dims[2];
        let r = i / self.dims[2];
        [r / self.dims[1], r % self.dims[1], z]
    }

    /// Map a possibly out-of-range coordinate on `axis` into the box: wraps on a
    /// periodic axis, `None` past a wall.
    ///
    /// ```
    /// let l = cempack::Lattice::walled_z([4, 4, 4], 1.0);
    /// assert_eq!(l.wrap(0, -1), Some(3));
    /// assert_eq!(l.wrap(2, -1), None);
    /// ```
    #[inline]
    pub fn wrap(&self, axis: usize, v: i64) -> Option<usize> {
        let n = self.dims[axis] as i64;
        if (0..n).contains(&v) {
            return Some(v as usize);
        }
        match self.boundary[axis] {
            Boundary::Periodic => Some(v.rem_euclid(n) as usize),
            Boundary::Wall => None,
        }
    }

    /// Linear index of a point given with signed coordinates, honouring the boundaries.
    ///
    /// ```
    /// let l = cempack::Lattice::periodic([4, 4, 4], 1.0);
    /// assert_eq!(l.index_wrapped([-1, 0, 0]), Some(l.index(3, 0, 0)));
    /// ```
    #[inline]
    pub fn index_wrapped(&self, p: [i64; 3]) -> Option<usize> {
        Some(self.index(
            self.wrap(0, p[0])?,
            self.wrap(1, p[1])?,
            self.wrap(2, p[2])?,
        ))
    }

    /// Box volume in cubic micrometres.
    ///
    /// ```
    /// assert_eq!(cempack::Lattice::periodic([10, 10, 10], 2.0).volume_um3(), 8000.0);
    /// ```
    pub fn volume_um3(&self) -> f64 {
        self.len() as f64 * self.resolution_um.powi(3)
    }
}
