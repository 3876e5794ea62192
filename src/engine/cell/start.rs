//! The start of a cell: every grain placed by random sequential addition.

use super::CellParams;
use crate::engine::shape::Shape;
use crate::error::{Error, Result};

/// Random sequential addition of every grain, largest first, into the periodic box.
pub(super) fn rsa_start(
    shapes: &[Shape],
    shape_of: &[usize],
    dims: [i32; 3],
    params: &CellParams,
) -> Result<Vec<[i32; 3]>> {
    use rand::Rng as _;
    let mut rng = crate::rng::stream(params.contact.seed, "cell-rsa");
    let len: usize = dims.iter().map(|&v| v as usize).product();
    let mut occupied = vec![false; len];
    let index = |v: [i32; 3]| -> usize {
        // usize arithmetic: a start box may hold more than 2^31 voxels.
        let w: [usize; 3] = std::array::from_fn(|a| v[a].rem_euclid(dims[a]) as usize);
        (w[0] * dims[1] as usize + w[1]) * dims[2] as usize + w[2]
    };
    let bodies: Vec<Vec<[i32; 3]>> = shapes
        .iter()
        .map(|s| {
            let mut v = Vec::new();
            s.for_each_voxel(|o| v.push(o));
            v
        })
        .collect();
    let mut order: Vec<usize> = (0..shape_of.len()).collect();
    // Largest first; grain order within a class kept (a stable sort).
    order.sort_by_key(|&i| std::cmp::Reverse(shapes[shape_of[i]].volume));
    let mut pos = vec![[0i32; 3]; shape_of.len()];
    for i in order {
        let body = &bodies[shape_of[i]];
        let mut placed = false;
        for _ in 0..params.contact.rsa_tries.max(1) {
            let p: [i32; 3] = std::array::from_fn(|a| rng.random_range(0..dims[a]));
            if body
                .iter()
                .all(|o| !occupied[index([p[0] + o[0], p[1] + o[1], p[2] + o[2]])])
            {
                for o in body {
                    occupied[index([p[0] + o[0], p[1] + o[1], p[2] + o[2]])] = true;
                }
                pos[i] = p;
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(Error::invalid(
                "start-fraction",
                format!(
                    "RSA could not place grain {i} (diameter {} voxels) in the {}x{}x{} start box after {} tries",
                    shapes[shape_of[i]].diameter, dims[0], dims[1], dims[2], params.contact.rsa_tries
                ),
            ));
        }
    }
    Ok(pos)
}
