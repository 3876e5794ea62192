//! The voxel box: dimensions, resolution, boundary per axis and the index order.
//!
//! In memory every image is stored **x outermost, then y, z fastest**, the order of
//! VCCTL 7.0 files: linear index `z + nz * (y + ny * x)`.

use serde::{Deserialize, Serialize};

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
