//! The engine's exact pair tests of two rigid voxel bodies, as the engine computes and
//! caches them (for checks and studies; the engine itself uses them internally).
//!
//! For body B at the integer offset `d` of its reference voxel (the centre voxel of a
//! [`Body`]) from A's:
//!
//! - [`PairTest::mask`]: bit `i < 26` set when A moved by [`crate::grain::MOVES`]`[i]`
//!   overlaps B (the blocked-move and contact tests), bit 26 when the two overlap where
//!   they are;
//! - [`PairTest::area`]: when they do not overlap, the D2 area: the voxels of the
//!   Moore-dilated A that are in the Moore-dilated B, each binned into the face
//!   (+x, -x, +y, -y, +z, -z) of the dominant axis of its offset from A's centre voxel,
//!   in units of 1/6 voxel (a voxel tied between k axes gives 6/k to each), saturating
//!   at 65535.
//!
//! Bodies are only translated: the engine never turns a body (`formats/engine.md`).

use super::cache::PairCache;
use super::shape::{Shape, REST_BIT};
use crate::error::{Error, Result};
use crate::shape::Body;
use std::sync::Arc;

/// The exact pair quantities of two bodies at one offset.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PairTest {
    /// 27-bit mask: bit `i < 26` for the unit move `MOVES[i]` of A that overlaps B,
    /// bit 26 for an overlap at rest.
    pub mask: u32,
    /// Binned D2 area (1/6 voxel units; zero when the bodies overlap at rest).
    pub area: [u16; 6],
}

impl PairTest {
    /// True when the bodies share a voxel where they are.
    ///
    /// ```
    /// assert!(cempack::engine::pairs::PairTest { mask: 1 << 26, area: [0; 6] }.overlaps());
    /// ```
    pub fn overlaps(&self) -> bool {
        self.mask & REST_BIT != 0
    }
}

/// Pair tests of a list of bodies, computed on first use and cached per (body A,
/// body B, offset) by the engine's cache.
#[derive(Debug)]
pub struct PairTable {
    cache: PairCache,
}

impl PairTable {
    /// A table for `bodies` (indexed in the order given). Fails for an empty body.
    ///
    /// ```
    /// use std::sync::Arc;
    /// use cempack::engine::pairs::PairTable;
    /// use cempack::shape::{Ellipsoid, Rotation};
    /// let e = Arc::new(Ellipsoid { axes: [3.0, 2.0, 1.0] }.body(1.0, &Rotation::identity()));
    /// let mut t = PairTable::new(&[e.clone(), e]).unwrap();
    /// assert!(t.get(0, 1, [0, 0, 0]).overlaps());
    /// // Side by side along z, one voxel apart: the move +z is blocked, no overlap.
    /// let p = t.get(0, 1, [0, 0, 3]);
    /// assert!(!p.overlaps() && p.mask & (1 << 13) != 0);
    /// assert!(p.area[4] > 0);
    /// ```
    pub fn new(bodies: &[Arc<Body>]) -> Result<PairTable> {
        let mut shapes = Vec::with_capacity(bodies.len());
        for (k, b) in bodies.iter().enumerate() {
            shapes.push(Shape::from_body(b.clone(), 1).ok_or_else(|| {
                Error::invalid("bodies", format!("body {k} has no voxel or is too large"))
            })?);
        }
        Ok(PairTable {
            cache: PairCache::new(shapes),
        })
    }

    /// The pair test of body `b` at offset `d` from body `a` (all zero when the bounding
    /// boxes are more than 2 voxels apart on some axis: nothing interacts there).
    ///
    /// ```
    /// use std::sync::Arc;
    /// use cempack::engine::pairs::PairTable;
    /// use cempack::shape::{Ellipsoid, Rotation};
    /// let e = Arc::new(Ellipsoid { axes: [3.0, 2.0, 1.0] }.body(1.0, &Rotation::identity()));
    /// let mut t = PairTable::new(&[e]).unwrap();
    /// assert_eq!(t.get(0, 0, [20, 0, 0]).mask, 0);
    /// ```
    pub fn get(&mut self, a: usize, b: usize, d: [i32; 3]) -> PairTest {
        self.cache
            .get(a, b, d)
            .map(|e| PairTest {
                mask: e.mask,
                area: e.area,
            })
            .unwrap_or_default()
    }

    /// Pair entries computed so far (the others came from the cache).
    ///
    /// ```
    /// use std::sync::Arc;
    /// use cempack::engine::pairs::PairTable;
    /// use cempack::shape::{Ellipsoid, Rotation};
    /// let e = Arc::new(Ellipsoid { axes: [3.0, 2.0, 1.0] }.body(1.0, &Rotation::identity()));
    /// let mut t = PairTable::new(&[e]).unwrap();
    /// t.get(0, 0, [0, 0, 3]);
    /// t.get(0, 0, [0, 0, 3]);
    /// assert_eq!(t.computed(), 1);
    /// ```
    pub fn computed(&self) -> u64 {
        self.cache.computed
    }
}
