//! Random sequential addition (RSA) of digitised grains in a periodic box.
//!
//! Classes are placed largest first. For each particle a reference voxel is drawn
//! uniformly; the particle is accepted when every voxel of its grain dilated by the
//! dispersion distance (a sphere of diameter `d + 2 * dispersion`) is pore, else another
//! position is drawn, up to `max_tries`. One-voxel fines go last, on pore voxels drawn
//! without replacement. A particle that cannot be placed is an error naming its class
//! and the solid fraction reached, unless shortfalls are allowed, in which case every
//! missing particle is reported: nothing is dropped silently.

use crate::error::{Error, Result};
use crate::grain::{Digitisation, ZRuns};
use crate::image::{ParticleImage, PhaseImage};
use crate::lattice::Lattice;
use crate::particle::Particle;
use crate::phase::{self, PhaseId};
use crate::progress::Progress;
use crate::rng::Rng;
use crate::shape::{BodyCache, ShapeSet, ORIENTATIONS};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::Arc;

/// RSA settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RsaParams {
    /// Minimum gap between grains in voxels (0, 1 or 2).
    pub dispersion: u32,
    /// Positions tried per particle before giving up.
    pub max_tries: u64,
    /// Report unplaced particles instead of failing.
    pub allow_shortfall: bool,
    /// Give all one-voxel fines of a phase one shared particle id.
    pub fines_share_id: bool,
}

impl Default for RsaParams {
    fn default() -> Self {
        RsaParams {
            dispersion: 0,
            max_tries: 1_000_000,
            allow_shortfall: false,
            fines_share_id: false,
        }
    }
}

/// Particles of one phase and one size to place.
#[derive(Debug, Clone)]
pub struct ClassRequest {
    /// VCCTL phase id.
    pub phase: PhaseId,
    /// Nominal diameter in voxels; 1 means one-voxel fines.
    pub diameter: u32,
    /// How many.
    pub count: usize,
}

/// Particles that could not be placed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Shortfall {
    /// Phase id.
    pub phase: PhaseId,
    /// Class diameter in voxels.
    pub diameter: u32,
    /// Particles requested.
    pub requested: usize,
    /// Particles placed.
    pub placed: usize,
    /// Voxels missing.
    pub missing_voxels: u64,
}

/// What RSA produced.
#[derive(Debug, Clone)]
pub struct Placement {
    /// Phase ids.
    pub phases: PhaseImage,
    /// Particle ids (from 2).
    pub particles_image: ParticleImage,
    /// Every placed particle.
    pub particles: Vec<Particle>,
    /// Classes not fully placed (empty unless shortfalls are allowed).
    pub shortfalls: Vec<Shortfall>,
    /// The measured shape and orientation of every real-shape grain (empty for spheres).
    pub grain_shapes: Vec<GrainShapeRecord>,
}

impl Placement {
    /// An all-pore box with no particles, to place into.
    ///
    /// ```
    /// let p = cempack::rsa::Placement::empty(cempack::Lattice::periodic([4, 4, 4], 1.0));
    /// assert!(p.particles.is_empty() && p.phases.voxels.iter().all(|&v| v == 0));
    /// ```
    pub fn empty(lattice: Lattice) -> Placement {
        let n = lattice.len();
        Placement {
            phases: PhaseImage {
                lattice,
                voxels: vec![0u8; n],
            },
            particles_image: ParticleImage {
                lattice,
                ids: vec![0u32; n],
            },
            particles: Vec::new(),
            shortfalls: Vec::new(),
            grain_shapes: Vec::new(),
        }
    }
}

/// A real-shape body as RSA stamps it, and dilated by the dispersion distance as RSA
/// checks it (None when the dispersion is 0: the body itself).
type StampAndCheck = (ZRuns, Option<ZRuns>);

/// Which shape of the run's set, in which orientation, a placed grain has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct GrainShapeRecord {
    /// Particle id.
    pub id: u32,
    /// Index of the shape in the set (its geometry table's row order).
    pub shape: u32,
    /// Orientation index ([`crate::shape::BodyCache::rotation`]).
    pub orientation: u32,
}

/// Visit the contiguous z-slices (as index ranges of the z-fastest image) that a
/// shape of z runs covers at reference voxel `p` in a periodic lattice.
#[inline]
fn for_each_slice(
    l: &Lattice,
    shape: &ZRuns,
    p: [usize; 3],
    mut f: impl FnMut(std::ops::Range<usize>) -> bool,
) -> bool {
    let [nx, ny, nz] = l.dims;
    let (nx, ny, nz) = (nx as i64, ny as i64, nz as i64);
    for &[x, y, z0, n] in &shape.runs {
        let xx = (p[0] as i64 + x as i64).rem_euclid(nx);
        let yy = (p[1] as i64 + y as i64).rem_euclid(ny);
        let base = ((xx * ny + yy) * nz) as usize;
        let zs = (p[2] as i64 + z0 as i64).rem_euclid(nz) as usize;
        let n = n as usize;
        let nz = nz as usize;
        let ok = if zs + n <= nz {
            f(base + zs..base + zs + n)
        } else {
            f(base + zs..base + nz) && f(base..base + zs + n - nz)
        };
        if !ok {
            return false;
        }
    }
    true
}

/// Whether every voxel of `shape` at reference `p` is free (and, in a box walled in z,
/// inside it: a grain never wraps through a wall).
#[inline]
fn fits(ids: &[u32], l: &Lattice, shape: &ZRuns, p: [usize; 3]) -> bool {
    if l.boundary[2] == crate::lattice::Boundary::Wall {
        let nz = l.dims[2] as i64;
        let inside = shape.runs.iter().all(|&[_, _, z0, n]| {
            let z = p[2] as i64 + z0 as i64;
            z >= 0 && z + n as i64 <= nz
        });
        if !inside {
            return false;
        }
    }
    for_each_slice(l, shape, p, |r| ids[r].iter().all(|&v| v == 0))
}

/// Fail when a grain of `extent` voxels (class `diameter`, phase `phase`) does not fit
/// in the box.
///
/// ```
/// use cempack::Lattice;
/// assert!(cempack::rsa::check_fits(&Lattice::periodic([20, 20, 20], 1.0), 30, 1, 30).is_err());
/// ```
pub fn check_fits(lattice: &Lattice, extent: u32, phase: PhaseId, diameter: u32) -> Result<()> {
    let min_dim = *lattice.dims.iter().min().unwrap_or(&0) as u64;
    if extent as u64 > min_dim {
        return Err(too_large(lattice, phase, diameter));
    }
    Ok(())
}

/// The error for a grain of `diameter` voxels that does not fit in the box.
///
/// ```
/// use cempack::Lattice;
/// let e = cempack::rsa::too_large(&Lattice::periodic([20, 20, 20], 1.0), 1, 30);
/// assert!(e.to_string().contains("smallest edge of 20 voxels"));
/// ```
pub fn too_large(lattice: &Lattice, phase: PhaseId, diameter: u32) -> Error {
    let min_dim = *lattice.dims.iter().min().unwrap_or(&0);
    Error::invalid(
        "size",
        format!(
            "a particle of diameter {} voxels ({} um, phase {}) is larger than the box's smallest edge of {} voxels; use a larger --size or fold the coarse tail with --max-diameter-um",
            diameter,
            diameter as f64 * lattice.resolution_um,
            phase::name(phase),
            min_dim
        ),
    )
}

/// Place `requests` by RSA in the periodic `lattice`.
///
/// Requests are sorted largest first (stable, so phases keep their given order within
/// a size); diameter-1 requests are fines, placed last on random pore voxels.
/// `target_solid` is only used for the error message when a particle cannot be placed.
///
/// ```
/// use cempack::rsa::{place, ClassRequest, RsaParams};
/// use cempack::{Digitisation, Lattice};
/// let req = [ClassRequest { phase: 1, diameter: 5, count: 10 }, ClassRequest { phase: 1, diameter: 1, count: 30 }];
/// let mut rng = cempack::rng::seeded(1);
/// let p = place(Lattice::periodic([20, 20, 20], 1.0), Digitisation::Genmic, &req,
///               &RsaParams::default(), 0.1, &mut rng, &cempack::progress::Silent).unwrap();
/// assert_eq!(p.particles.len(), 40);
/// assert_eq!(p.phases.voxels.iter().filter(|&&v| v == 1).count(), 10 * 81 + 30);
/// ```
#[allow(clippy::too_many_arguments)]
pub fn place(
    lattice: Lattice,
    rule: Digitisation,
    requests: &[ClassRequest],
    params: &RsaParams,
    target_solid: f64,
    rng: &mut Rng,
    progress: &dyn Progress,
) -> Result<Placement> {
    place_onto(
        Placement::empty(lattice),
        rule,
        requests,
        params,
        target_solid,
        rng,
        progress,
    )
}

/// RSA of `requests` into the pores of an existing placement (`start`): its grains stay
/// where they are, new particles get ids above its largest. A box walled in z
/// ([`Lattice::walled_z`]) is periodic in x and y only: no grain crosses its bottom or
/// top face. This is how `generate --method pack` adds the fines to a box cut from a
/// packed bed.
///
/// ```
/// use cempack::{Lattice, grain::Digitisation, rsa::*};
/// let mut rng = cempack::rng::stream(1, "doc");
/// let l = Lattice::walled_z([20, 20, 20], 1.0);
/// let first = place(l, Digitisation::Genmic, &[ClassRequest { phase: 1, diameter: 9, count: 3 }], &RsaParams::default(), 0.0, &mut rng, &cempack::progress::Silent).unwrap();
/// let more = place_onto(first, Digitisation::Genmic, &[ClassRequest { phase: 2, diameter: 1, count: 50 }], &RsaParams::default(), 0.0, &mut rng, &cempack::progress::Silent).unwrap();
/// assert_eq!(more.particles.len(), 53);
/// assert_eq!(more.phases.voxels.iter().filter(|&&v| v == 2).count(), 50);
/// ```
#[allow(clippy::too_many_arguments)]
pub fn place_onto(
    start: Placement,
    rule: Digitisation,
    requests: &[ClassRequest],
    params: &RsaParams,
    target_solid: f64,
    rng: &mut Rng,
    progress: &dyn Progress,
) -> Result<Placement> {
    place_onto_shaped(
        start,
        rule,
        requests,
        params,
        None,
        target_solid,
        rng,
        progress,
    )
}

/// Real-shape grains for RSA: a shape set and the cache of its bodies (resolution and
/// orientation seed).
#[derive(Debug)]
pub struct ShapedGrains<'a> {
    /// The set each grain draws its shape from.
    pub set: &'a ShapeSet,
    /// Bodies built so far.
    pub cache: &'a mut BodyCache,
}

/// [`place_onto`] with real shapes: when `shapes` is given, every grain larger than one
/// voxel draws a shape of the set (uniformly) and one of [`ORIENTATIONS`] orientations,
/// then takes the body of that shape with exactly its class's voxel count
/// ([`crate::shape::Shape::body_of_voxels`]), so every class keeps its planned voxels.
/// A drawn body longer than the box's smallest edge is drawn again (at most 1000 times).
/// Its reference voxel is the body's centre voxel; the particle's `centre` is that
/// voxel. Without `shapes` this is exactly [`place_onto`] (the same random stream).
///
/// ```
/// use cempack::{Lattice, grain::Digitisation, rsa::*, shape::BodyCache};
/// let set = cempack::shape::builtin("cement140").unwrap();
/// let mut cache = BodyCache::new(1.0, 3);
/// let req = [ClassRequest { phase: 1, diameter: 7, count: 20 }];
/// let start = place(Lattice::periodic([30, 30, 30], 1.0), Digitisation::Genmic, &[], &RsaParams::default(), 0.0, &mut cempack::rng::seeded(1), &cempack::progress::Silent).unwrap();
/// let p = place_onto_shaped(start, Digitisation::Genmic, &req, &RsaParams::default(),
///     Some(ShapedGrains { set: &set, cache: &mut cache }), 0.0, &mut cempack::rng::seeded(1), &cempack::progress::Silent).unwrap();
/// assert_eq!(p.phases.voxels.iter().filter(|&&v| v == 1).count(), 20 * 179);
/// assert_eq!(p.grain_shapes.len(), 20);
/// ```
#[allow(clippy::too_many_arguments)]
pub fn place_onto_shaped(
    start: Placement,
    rule: Digitisation,
    requests: &[ClassRequest],
    params: &RsaParams,
    mut shapes: Option<ShapedGrains<'_>>,
    target_solid: f64,
    rng: &mut Rng,
    progress: &dyn Progress,
) -> Result<Placement> {
    if params.dispersion > 2 {
        return Err(Error::invalid(
            "dispersion",
            format!("must be 0, 1 or 2 voxels, got {}", params.dispersion),
        ));
    }
    let lattice = start.phases.lattice;
    let n = lattice.len();
    let mut ids = start.particles_image.ids;
    let mut vox = start.phases.voxels;
    let mut particles = start.particles;
    let mut shortfalls = start.shortfalls;
    let mut grain_shapes = start.grain_shapes;
    let mut next_id = ids.iter().copied().max().unwrap_or(0).max(1) + 1;
    let mut solid: u64 = ids.iter().filter(|&&v| v != 0).count() as u64;
    let mut order: Vec<&ClassRequest> = requests.iter().filter(|r| r.count > 0).collect();
    order.sort_by_key(|r| std::cmp::Reverse(r.diameter));
    let total: u64 = order.iter().map(|r| r.count as u64).sum();
    let mut done: u64 = 0;
    for req in order.iter().filter(|r| r.diameter > 1) {
        let size = rule.size_for_diameter(req.diameter).ok_or_else(|| {
            Error::invalid("psd", format!("diameter {} has no grain", req.diameter))
        })?;
        let shape = ZRuns::new(rule, size);
        check_fits(&lattice, shape.extent(), req.phase, req.diameter)?;
        let check = if params.dispersion == 0 {
            shape.clone()
        } else {
            ZRuns::new(
                rule,
                match rule {
                    Digitisation::Paper => size + params.dispersion,
                    Digitisation::Genmic => size + 2 * params.dispersion,
                },
            )
        };
        let voxels_each = shape.volume as u32;
        // Real shapes: (stamp, check) bodies per (shape, orientation), for this class.
        let mut bodies: HashMap<(u32, u32), Arc<StampAndCheck>> = HashMap::new();
        let min_dim = *lattice.dims.iter().min().unwrap_or(&0) as u32;
        for k in 0..req.count {
            let drawn = match shapes.as_mut() {
                None => None,
                Some(sg) => {
                    let mut got = None;
                    for _ in 0..1000 {
                        let si = rng.random_range(0..sg.set.len()) as u32;
                        let oi = rng.random_range(0..ORIENTATIONS);
                        let pair = bodies
                            .entry((si, oi))
                            .or_insert_with(|| {
                                let b = sg.cache.get(sg.set, si as usize, voxels_each as u64, oi);
                                let stamp = ZRuns::from_body(&b);
                                let check = (params.dispersion > 0)
                                    .then(|| ZRuns::from_body(&b.dilated(params.dispersion)));
                                Arc::new((stamp, check))
                            })
                            .clone();
                        if pair.1.as_ref().unwrap_or(&pair.0).extent() <= min_dim {
                            got = Some((si, oi, pair));
                            break;
                        }
                    }
                    match got {
                        Some(g) => Some(g),
                        None => return Err(too_large(&lattice, req.phase, req.diameter)),
                    }
                }
            };
            let (stamp, test) = match &drawn {
                Some((_, _, pair)) => (&pair.0, pair.1.as_ref().unwrap_or(&pair.0)),
                None => (&shape, &check),
            };
            let mut tries = 0u64;
            let mut placed = None;
            while tries < params.max_tries {
                tries += 1;
                let p = [
                    rng.random_range(0..lattice.dims[0]),
                    rng.random_range(0..lattice.dims[1]),
                    rng.random_range(0..lattice.dims[2]),
                ];
                if fits(&ids, &lattice, test, p) {
                    placed = Some(p);
                    break;
                }
            }
            match placed {
                Some(p) => {
                    for_each_slice(&lattice, stamp, p, |r| {
                        ids[r.clone()].fill(next_id);
                        vox[r].fill(req.phase);
                        true
                    });
                    if let Some((si, oi, _)) = &drawn {
                        grain_shapes.push(GrainShapeRecord {
                            id: next_id,
                            shape: *si,
                            orientation: *oi,
                        });
                    }
                    let c = stamp.centre;
                    particles.push(Particle {
                        id: next_id,
                        phase: req.phase,
                        centre: [p[0] as f64 + c[0], p[1] as f64 + c[1], p[2] as f64 + c[2]],
                        diameter: req.diameter,
                        voxels: voxels_each,
                    });
                    next_id += 1;
                    solid += voxels_each as u64;
                }
                None if params.allow_shortfall => {
                    shortfalls.push(Shortfall {
                        phase: req.phase,
                        diameter: req.diameter,
                        requested: req.count,
                        placed: k,
                        missing_voxels: (req.count - k) as u64 * voxels_each as u64,
                    });
                    done += (req.count - k) as u64;
                    break;
                }
                None => {
                    return Err(Error::Placement {
                        phase: phase::name(req.phase),
                        diameter: req.diameter,
                        placed: k,
                        count: req.count,
                        tries,
                        reached: solid as f64 / n as f64,
                        target: target_solid,
                    })
                }
            }
            done += 1;
            if done.is_multiple_of(256) {
                progress.update("rsa", done, total, &format!("d={} voxels", req.diameter));
            }
        }
    }
    // One-voxel fines on random pore voxels, drawn uniformly without replacement: by
    // rejection while pore is plentiful (no extra memory), from an explicit list of the
    // free voxels once less than 1/16 of the box is free.
    let fines: Vec<&ClassRequest> = order.iter().copied().filter(|r| r.diameter <= 1).collect();
    let want: usize = fines.iter().map(|r| r.count).sum();
    if want > 0 {
        let mut free = n - solid as usize;
        let mut pores: Option<Vec<u32>> = None;
        if want > free && !params.allow_shortfall {
            return Err(Error::Placement {
                phase: phase::name(fines[0].phase),
                diameter: 1,
                placed: 0,
                count: want,
                tries: 0,
                reached: solid as f64 / n as f64,
                target: target_solid,
            });
        }
        let mut taken = 0usize;
        for req in fines {
            let shared = next_id;
            let mut placed = 0usize;
            for _ in 0..req.count {
                if free == 0 {
                    break;
                }
                if pores.is_none() && free * 16 < n {
                    pores = Some((0..n as u32).filter(|&i| ids[i as usize] == 0).collect());
                }
                let i = match pores.as_mut() {
                    Some(list) => {
                        let j = rng.random_range(taken..list.len());
                        list.swap(taken, j);
                        taken += 1;
                        list[taken - 1] as usize
                    }
                    None => loop {
                        let i = rng.random_range(0..n);
                        if ids[i] == 0 {
                            break i;
                        }
                    },
                };
                free -= 1;
                let id = if params.fines_share_id {
                    shared
                } else {
                    next_id
                };
                ids[i] = id;
                vox[i] = req.phase;
                let [x, y, z] = lattice.coords(i);
                particles.push(Particle {
                    id,
                    phase: req.phase,
                    centre: [x as f64, y as f64, z as f64],
                    diameter: 1,
                    voxels: 1,
                });
                if !params.fines_share_id {
                    next_id += 1;
                }
                placed += 1;
            }
            if params.fines_share_id && placed > 0 {
                next_id += 1;
            }
            if placed < req.count {
                shortfalls.push(Shortfall {
                    phase: req.phase,
                    diameter: 1,
                    requested: req.count,
                    placed,
                    missing_voxels: (req.count - placed) as u64,
                });
            }
        }
    }
    progress.update("rsa", total, total, "done");
    Ok(Placement {
        phases: PhaseImage {
            lattice,
            voxels: vox,
        },
        particles_image: ParticleImage { lattice, ids },
        particles,
        shortfalls,
        grain_shapes,
    })
}
