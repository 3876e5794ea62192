//! The engine with rigid voxel bodies of any shape (issue 25, item 3): the exact pair
//! tests of non-convex bodies against brute-force voxel sets, no overlap in walled beds
//! and periodic cells of real cement shapes (checked by an independent rasterisation),
//! spheres given as bodies packing exactly as sphere classes, and determinism.

use cempack::engine::cell::{self, CellParams, CellSpec, CellStop};
use cempack::engine::pairs::PairTable;
use cempack::engine::{self, BedSpec, BodyClass, GrainClass, Mode, PackParams};
use cempack::grain::{Digitisation, Grain, MOVES};
use cempack::progress::Silent;
use cempack::shape::{builtin, Body, BodyCache, Ellipsoid, Rotation};
use std::collections::HashSet;
use std::sync::Arc;

/// A body from a voxel set (runs rebuilt from scratch, independent of `Body::from_fn`).
fn body_of(voxels: &HashSet<[i32; 3]>) -> Body {
    let mut v: Vec<[i32; 3]> = voxels.iter().copied().collect();
    v.sort();
    let mut runs: Vec<[i32; 4]> = Vec::new();
    for o in v {
        match runs.last_mut() {
            Some(r) if r[0] == o[0] && r[1] == o[1] && r[2] + r[3] == o[2] => r[3] += 1,
            _ => runs.push([o[0], o[1], o[2], 1]),
        }
    }
    let lo = std::array::from_fn(|k| voxels.iter().map(|o| o[k]).min().unwrap());
    let hi = std::array::from_fn(|k| voxels.iter().map(|o| o[k]).max().unwrap());
    Body {
        runs,
        volume: voxels.len(),
        lo,
        hi,
    }
}

fn voxels_of(b: &Body) -> HashSet<[i32; 3]> {
    b.offsets().into_iter().collect()
}

/// A "C" in the x-z plane, open towards +x: columns of the open side hold two runs,
/// and two of them interlock.
fn c_shape() -> HashSet<[i32; 3]> {
    let mut v = HashSet::new();
    for x in -3..=3 {
        for y in -1..=1 {
            for z in -3..=3 {
                let slot = x >= -1 && (-1..=1).contains(&z);
                if !slot {
                    v.insert([x, y, z]);
                }
            }
        }
    }
    v
}

/// A hollow spherical shell (radius 4 minus radius 2): the columns through the hole
/// hold two runs.
fn shell() -> HashSet<[i32; 3]> {
    let mut v = HashSet::new();
    for x in -4i32..=4 {
        for y in -4i32..=4 {
            for z in -4i32..=4 {
                let r2 = x * x + y * y + z * z;
                if r2 <= 16 && r2 > 4 {
                    v.insert([x, y, z]);
                }
            }
        }
    }
    v
}

/// A real cement140 shape of about `voxels` voxels in a random orientation.
fn cement_body(shape: usize, voxels: u64, seed: u64) -> Body {
    let set = builtin("cement140").unwrap();
    let mut cache = BodyCache::new(1.0, seed);
    (*cache.get(&set, shape, voxels, 0)).clone()
}

/// Brute-force pair tests over voxel sets: `mask(d)` and `area(d)`.
struct Brute {
    /// Dense set of the differences b - a (b in B, a in A) over a box.
    diff: Vec<bool>,
    dlo: [i32; 3],
    dn: [i32; 3],
    dil_a: Vec<[i32; 3]>,
    /// Dense dilated B.
    dil_b: Vec<bool>,
    blo: [i32; 3],
    bn: [i32; 3],
}

fn dilate(v: &HashSet<[i32; 3]>) -> HashSet<[i32; 3]> {
    let mut out = v.clone();
    for o in v {
        for m in MOVES {
            out.insert([o[0] + m[0], o[1] + m[1], o[2] + m[2]]);
        }
    }
    out
}

fn bounds(v: &HashSet<[i32; 3]>) -> ([i32; 3], [i32; 3]) {
    (
        std::array::from_fn(|k| v.iter().map(|o| o[k]).min().unwrap()),
        std::array::from_fn(|k| v.iter().map(|o| o[k]).max().unwrap() + 1),
    )
}

fn idx(p: [i32; 3], lo: [i32; 3], n: [i32; 3]) -> Option<usize> {
    let u: [i32; 3] = std::array::from_fn(|k| p[k] - lo[k]);
    if (0..3).any(|k| u[k] < 0 || u[k] >= n[k]) {
        return None;
    }
    Some(((u[0] * n[1] + u[1]) * n[2] + u[2]) as usize)
}

impl Brute {
    fn new(a: &HashSet<[i32; 3]>, b: &HashSet<[i32; 3]>) -> Brute {
        let (alo, ahi) = bounds(a);
        let (blo0, bhi0) = bounds(b);
        let dlo = std::array::from_fn(|k| blo0[k] - ahi[k] + 1);
        let dn = std::array::from_fn(|k| bhi0[k] - alo[k] - dlo[k]);
        let mut diff = vec![false; (dn[0] * dn[1] * dn[2]) as usize];
        for p in a {
            for q in b {
                let i = idx([q[0] - p[0], q[1] - p[1], q[2] - p[2]], dlo, dn).unwrap();
                diff[i] = true;
            }
        }
        let db = dilate(b);
        let (blo, bhi) = bounds(&db);
        let bn = std::array::from_fn(|k| bhi[k] - blo[k]);
        let mut dil_b = vec![false; (bn[0] * bn[1] * bn[2]) as usize];
        for o in &db {
            dil_b[idx(*o, blo, bn).unwrap()] = true;
        }
        Brute {
            diff,
            dlo,
            dn,
            dil_a: dilate(a).into_iter().collect(),
            dil_b,
            blo,
            bn,
        }
    }

    /// Bit `i` for MOVES[i] of A overlapping B at d, bit 26 at rest: a + m = b + d for
    /// some a, b, i.e. m - d is a difference b - a.
    fn mask(&self, d: [i32; 3]) -> u32 {
        let mut mask = 0;
        let mut test = |m: [i32; 3], bit: u32| {
            let v = [m[0] - d[0], m[1] - d[1], m[2] - d[2]];
            if idx(v, self.dlo, self.dn).is_some_and(|i| self.diff[i]) {
                mask |= 1 << bit;
            }
        };
        for (i, m) in MOVES.iter().enumerate() {
            test(*m, i as u32);
        }
        test([0, 0, 0], 26);
        mask
    }

    /// The dilated A voxels in the dilated B at d, binned by the dominant axis of the
    /// offset from A's centre voxel (ties shared), in 1/6 voxels.
    fn area(&self, d: [i32; 3]) -> [u16; 6] {
        let mut bins = [0u32; 6];
        for o in &self.dil_a {
            let q = [o[0] - d[0], o[1] - d[1], o[2] - d[2]];
            if !idx(q, self.blo, self.bn).is_some_and(|i| self.dil_b[i]) {
                continue;
            }
            let a = o.map(|v| v.abs());
            let m = a[0].max(a[1]).max(a[2]);
            if m == 0 {
                continue;
            }
            let n = a.iter().filter(|&&v| v == m).count() as u32;
            for k in 0..3 {
                if a[k] == m {
                    bins[2 * k + usize::from(o[k] < 0)] += 6 / n;
                }
            }
        }
        bins.map(|v| v.min(65535) as u16)
    }
}

/// The engine's pair tests (mask: overlap at rest and each of the 26 blocked moves; D2
/// areas binned into 6 faces) equal brute-force voxel-set computations at every offset
/// of a box beyond the interaction range, for non-convex bodies with multi-run columns
/// (a C, a hollow shell), a turned ellipsoid and real cement140 bodies, in both orders.
#[test]
fn pair_tests_of_any_bodies_match_brute_force() {
    let mut rng = cempack::rng::seeded(5);
    let ellipsoid = Ellipsoid {
        axes: [4.0, 2.5, 1.5],
    }
    .body(1.0, &Rotation::random(&mut rng));
    let bodies: Vec<Arc<Body>> = vec![
        Arc::new(body_of(&c_shape())),
        Arc::new(body_of(&shell())),
        Arc::new(ellipsoid),
        Arc::new(cement_body(3, 150, 11)),
        Arc::new(cement_body(17, 90, 12)),
    ];
    // The non-convex bodies do have columns of several runs.
    for k in [0, 1] {
        let b = &bodies[k];
        let cols: HashSet<(i32, i32)> = b.runs.iter().map(|r| (r[0], r[1])).collect();
        assert!(
            cols.len() < b.runs.len(),
            "body {k} has no multi-run column"
        );
    }
    let sets: Vec<HashSet<[i32; 3]>> = bodies.iter().map(|b| voxels_of(b)).collect();
    let mut table = PairTable::new(&bodies).unwrap();
    let pairs = [
        (0, 0),
        (0, 1),
        (1, 0),
        (1, 1),
        (2, 0),
        (0, 3),
        (3, 3),
        (3, 4),
        (4, 2),
        (1, 4),
    ];
    let (mut interlocked, mut touching) = (0, 0);
    for (a, b) in pairs {
        let brute = Brute::new(&sets[a], &sets[b]);
        let (alo, ahi) = (bodies[a].lo, bodies[a].hi);
        let (blo, bhi) = (bodies[b].lo, bodies[b].hi);
        let lo: [i32; 3] = std::array::from_fn(|k| alo[k] - bhi[k] - 4);
        let hi: [i32; 3] = std::array::from_fn(|k| ahi[k] - blo[k] + 4);
        for dx in lo[0]..=hi[0] {
            for dy in lo[1]..=hi[1] {
                for dz in lo[2]..=hi[2] {
                    let d = [dx, dy, dz];
                    let got = table.get(a, b, d);
                    let mask = brute.mask(d);
                    assert_eq!(got.mask, mask, "pair ({a}, {b}) mask at {d:?}");
                    let area = if mask & (1 << 26) == 0 {
                        brute.area(d)
                    } else {
                        [0; 6]
                    };
                    assert_eq!(got.area, area, "pair ({a}, {b}) area at {d:?}");
                    if mask & (1 << 26) == 0 && mask != 0 {
                        touching += 1;
                    }
                    // Two Cs hooked into each other: B's arm in A's slot, no overlap.
                    if a == 0 && b == 0 && mask & (1 << 26) == 0 && dx.abs() <= 2 && dz.abs() <= 2 {
                        interlocked += 1;
                    }
                }
            }
        }
    }
    assert!(touching > 1000, "{touching}");
    assert!(interlocked > 0);
    // Asked again, the entries come from the cache.
    let n = table.computed();
    for d in [[0, 0, 7], [1, 2, 3], [-5, 0, 0]] {
        table.get(3, 4, d);
    }
    assert_eq!(table.computed(), n);
}

/// Real-shape grains of cement140 (a few sizes, random shapes, orientations from a
/// bounded set per size), `count_per` of each.
fn real_classes(seed: u64, volumes: &[u64], count_per: usize, kinds: usize) -> Vec<BodyClass> {
    use rand::Rng as _;
    let set = builtin("cement140").unwrap();
    let mut cache = BodyCache::new(1.0, seed);
    let mut rng = cempack::rng::stream(seed, "test-shapes");
    let mut out = Vec::new();
    for &v in volumes {
        let d = ((6.0 * v as f64 / std::f64::consts::PI).cbrt()).round() as u32;
        for _ in 0..kinds {
            let shape = rng.random_range(0..set.len());
            let k = rng.random_range(0..4u32);
            out.push(BodyClass {
                body: cache.get(&set, shape, v, k),
                diameter: d,
                count: count_per,
            });
        }
    }
    out
}

/// An independent rasterisation of grains at integer reference voxels `refs` with
/// bodies `bodies` in a box periodic along the axes `periodic`: the number of voxels
/// claimed twice (and whether every voxel is inside).
fn doubly_claimed(
    dims: [usize; 3],
    periodic: [bool; 3],
    grains: &[([i32; 3], &Body)],
) -> (usize, bool) {
    let n = dims.map(|v| v as i32);
    let mut seen = vec![false; dims.iter().product()];
    let (mut twice, mut inside) = (0, true);
    for (p, b) in grains {
        for o in b.offsets() {
            let mut v = [0i32; 3];
            for k in 0..3 {
                v[k] = p[k] + o[k];
                if periodic[k] {
                    v[k] = v[k].rem_euclid(n[k]);
                } else if v[k] < 0 || v[k] >= n[k] {
                    inside = false;
                    continue;
                }
            }
            let i = ((v[0] * n[1] + v[1]) * n[2] + v[2]) as usize;
            if seen[i] {
                twice += 1;
            }
            seen[i] = true;
        }
    }
    (twice, inside)
}

/// A walled bed of real cement140 shapes settles with no two bodies ever sharing a
/// voxel (the engine's debug checks test every contact computation against scans; the
/// final bed is rasterised independently here) and with every grain whole inside.
#[test]
fn walled_bed_of_real_shapes_never_overlaps() {
    let bodies = real_classes(3, &[500, 180, 60], 6, 3);
    let total: usize = bodies.iter().map(|c| c.count).sum();
    let spec = BedSpec {
        dims: [34, 34, 90],
        resolution_um: 1.0,
        digitisation: Digitisation::Genmic,
        classes: vec![],
    };
    let mut params = PackParams {
        cof: 0.7,
        seed: 4,
        ..Default::default()
    };
    params.stop.max_iterations = 400;
    let r = engine::run_with_bodies(&params, &spec, &bodies, &Silent).unwrap();
    assert_eq!(r.particles.len(), total);
    let grains: Vec<([i32; 3], &Body)> = r
        .particles
        .iter()
        .enumerate()
        .map(|(k, p)| (p.centre.map(|c| c as i32), &**r.body_of(k).unwrap()))
        .collect();
    for (k, p) in r.particles.iter().enumerate() {
        assert_eq!(p.centre, p.centre.map(|c| c.round()), "grain {k}");
        assert_eq!(p.voxels as usize, r.body_of(k).unwrap().volume);
    }
    let (twice, inside) = doubly_claimed(spec.dims, [true, true, false], &grains);
    assert_eq!(twice, 0, "voxels claimed by two grains");
    assert!(inside, "a grain crosses a wall");
    // The engine's own images agree: every grain's voxels are its own.
    let (img, _) = r.bed_images();
    let solid = img.voxels.iter().filter(|&&v| v != 0).count();
    let want: usize = bodies.iter().map(|c| c.count * c.body.volume).sum();
    assert_eq!(solid, want);
    // The grains settled from the RSA cloud (solid fraction 0.05 over the box).
    assert!(r.moves > 10 * total as u64, "{} moves", r.moves);
    assert!(r.top() < 80, "bed top {}", r.top());
}

/// Spheres given as bodies (the paper's digitised spheres, as runs) pack exactly as the
/// sphere classes: the same pair tests, the same RSA start, the same moves.
#[test]
fn spheres_given_as_bodies_pack_as_sphere_classes() {
    let sphere = |r: u32| -> Arc<Body> {
        Arc::new(body_of(
            &Grain::new(Digitisation::Paper, r)
                .body
                .into_iter()
                .collect(),
        ))
    };
    let spec = BedSpec {
        dims: [26, 26, 70],
        resolution_um: 1.0,
        digitisation: Digitisation::Paper,
        classes: vec![
            GrainClass { size: 3, count: 25 },
            GrainClass { size: 2, count: 30 },
        ],
    };
    let mut params = PackParams::default();
    params.stop.max_iterations = 250;
    params.cof = 0.3;
    let a = engine::run(&params, &spec, &Silent).unwrap();
    let bodies = [
        BodyClass {
            body: sphere(3),
            diameter: 6,
            count: 25,
        },
        BodyClass {
            body: sphere(2),
            diameter: 4,
            count: 30,
        },
    ];
    let none = BedSpec {
        classes: vec![],
        ..spec.clone()
    };
    let b = engine::run_with_bodies(&params, &none, &bodies, &Silent).unwrap();
    let centres = |r: &engine::PackResult| -> Vec<[f64; 3]> {
        r.particles.iter().map(|p| p.centre).collect()
    };
    assert_eq!(centres(&a), centres(&b));
    assert_eq!((a.iterations, a.moves), (b.iterations, b.moves));
    assert_eq!(
        a.measures.packing_fraction_bulk,
        b.measures.packing_fraction_bulk
    );
}

/// The same seed gives the same real-shape bed, for 1 and 2 threads (debug builds run
/// the slab schedule from 16 grains) and in `rsa` mode; another seed another bed.
#[test]
fn real_shape_beds_are_deterministic_across_threads() {
    let bodies = real_classes(8, &[200, 70], 12, 2);
    let spec = BedSpec {
        dims: [40, 40, 80],
        resolution_um: 1.0,
        digitisation: Digitisation::Genmic,
        classes: vec![GrainClass { size: 3, count: 20 }],
    };
    let mut params = PackParams::default();
    params.stop.max_iterations = 150;
    let run = |threads: usize, seed: u64| {
        let mut p = params.clone();
        p.threads = threads;
        p.seed = seed;
        let r = engine::run_with_bodies(&p, &spec, &bodies, &Silent).unwrap();
        (
            r.particles.iter().map(|q| q.centre).collect::<Vec<_>>(),
            r.moves,
        )
    };
    let one = run(1, 2);
    assert_eq!(one, run(1, 2));
    assert_eq!(one, run(2, 2));
    assert_ne!(one, run(1, 3));
    let mut rsa = params.clone();
    rsa.mode = Mode::Rsa;
    let a = engine::run_with_bodies(&rsa, &spec, &bodies, &Silent).unwrap();
    let b = engine::run_with_bodies(&rsa, &spec, &bodies, &Silent).unwrap();
    let c = |r: &engine::PackResult| r.particles.iter().map(|q| q.centre).collect::<Vec<_>>();
    assert_eq!(c(&a), c(&b));
}

/// A periodic cell of real cement140 shapes is compressed to its target (the corrugated
/// cut's contact tests are the bodies' exact pair tests) with every grain whole and no
/// voxel claimed twice, independently rasterised; the same seed gives the same cell.
#[test]
fn periodic_cell_of_real_shapes_never_overlaps() {
    let bodies = real_classes(5, &[400, 150, 50], 5, 3);
    let total: usize = bodies.iter().map(|c| c.count).sum();
    let spec = CellSpec {
        dims: [30, 30, 30],
        resolution_um: 1.0,
        digitisation: Digitisation::Genmic,
        classes: vec![],
        to_jam: false,
    };
    let mut params = CellParams::default();
    params.contact.cof = 0.3;
    params.contact.seed = 9;
    let mut c = cell::Cell::from_rsa_with_bodies(&params, &spec, &bodies).unwrap();
    c.check_no_overlap().unwrap();
    let stop = c.run(Some(spec.dims), &Silent);
    assert_eq!(stop, CellStop::Target);
    c.check_no_overlap().unwrap();
    let r = c.finish(stop);
    assert_eq!(r.rejected_cuts, 0);
    assert_eq!(r.particles.len(), total);
    let grains: Vec<([i32; 3], &Body)> = r
        .particles
        .iter()
        .enumerate()
        .map(|(k, p)| (p.centre.map(|c| c as i32), &**r.body_of(k).unwrap()))
        .collect();
    let (twice, _) = doubly_claimed(r.dims, [true; 3], &grains);
    assert_eq!(twice, 0);
    let want: usize = bodies.iter().map(|c| c.count * c.body.volume).sum();
    let (img, _) = r.rasterise(&vec![cempack::phase::C3S; total]);
    assert_eq!(img.voxels.iter().filter(|&&v| v != 0).count(), want);
    assert!((r.packing_fraction - want as f64 / 27000.0).abs() < 1e-12);
    // Grains numbered class by class.
    let mut k = 0;
    for class in &bodies {
        for _ in 0..class.count {
            assert!(
                Arc::ptr_eq(r.body_of(k).unwrap(), &class.body)
                    || **r.body_of(k).unwrap() == *class.body
            );
            k += 1;
        }
    }
    let again = cell::run_with_bodies(&params, &spec, &bodies, &Silent).unwrap();
    let centres = |r: &cell::CellResult| r.particles.iter().map(|p| p.centre).collect::<Vec<_>>();
    assert_eq!(centres(&again), centres(&r));
    assert_eq!(again.iterations, r.iterations);
}

/// Interlocking C shapes (non-convex, multi-run columns) in a cell compressed until it
/// jams: never an overlap, whatever the hooks.
#[test]
fn cell_of_c_shapes_jams_without_overlap() {
    let c = Arc::new(body_of(&c_shape()));
    let spec = CellSpec {
        dims: [22, 22, 22],
        resolution_um: 1.0,
        digitisation: Digitisation::Paper,
        classes: vec![GrainClass { size: 2, count: 20 }],
        to_jam: true,
    };
    let params = CellParams {
        patience: 10,
        max_iterations: 3000,
        ..Default::default()
    };
    let bodies = [BodyClass {
        body: c.clone(),
        diameter: 6,
        count: 30,
    }];
    let mut cell = cell::Cell::from_rsa_with_bodies(&params, &spec, &bodies).unwrap();
    let stop = cell.run(None, &Silent);
    cell.check_no_overlap().unwrap();
    let r = cell.finish(stop);
    assert_eq!(r.rejected_cuts, 0);
    let sphere = Grain::new(Digitisation::Paper, 2);
    let sphere_body = body_of(&sphere.body.iter().copied().collect());
    let grains: Vec<([i32; 3], &Body)> = r
        .particles
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let b: &Body = r.body_of(k).map_or(&sphere_body, |b| &**b);
            (p.centre.map(|c| c as i32), b)
        })
        .collect();
    let (twice, _) = doubly_claimed(r.dims, [true; 3], &grains);
    assert_eq!(twice, 0);
    assert!(r.packing_fraction > 0.2, "{}", r.packing_fraction);
}

/// A body class that cannot be packed is refused by name.
#[test]
fn bad_body_classes_are_refused() {
    let spec = BedSpec {
        dims: [20, 20, 40],
        resolution_um: 1.0,
        digitisation: Digitisation::Paper,
        classes: vec![],
    };
    let empty = Body {
        runs: vec![],
        volume: 0,
        lo: [0; 3],
        hi: [0; 3],
    };
    let bad = [BodyClass {
        body: Arc::new(empty),
        diameter: 4,
        count: 3,
    }];
    let e = engine::run_with_bodies(&PackParams::default(), &spec, &bad, &Silent).unwrap_err();
    assert!(e.to_string().contains("body class 0"), "{e}");
    let c = Arc::new(body_of(&c_shape()));
    let zero = [BodyClass {
        body: c,
        diameter: 0,
        count: 3,
    }];
    let e = engine::run_with_bodies(&PackParams::default(), &spec, &zero, &Silent).unwrap_err();
    assert!(e.to_string().contains("diameter"), "{e}");
}
