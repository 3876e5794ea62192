//! The distinct grain shapes of a cell: one per sphere size and one per distinct body.

use super::super::shape::Shape;
use super::{BodyClass, CellSpec};
use crate::error::{Error, Result};

/// The distinct shapes of `spec`'s sphere classes and of `bodies` (classes with equal
/// shapes share one), and the shape index of every grain, class by class: the sphere
/// classes first, then the body classes in the order given.
pub(super) fn shapes_of(spec: &CellSpec, bodies: &[BodyClass]) -> Result<(Vec<Shape>, Vec<usize>)> {
    let mut shapes: Vec<Shape> = Vec::new();
    let mut shape_of = Vec::new();
    for c in &spec.classes {
        if c.count == 0 {
            continue;
        }
        let s = match shapes.iter().position(|s| s.size == c.size) {
            Some(s) => s,
            None => {
                shapes.push(Shape::new(spec.digitisation, c.size));
                shapes.len() - 1
            }
        };
        shape_of.extend(std::iter::repeat_n(s, c.count));
    }
    for (k, c) in bodies.iter().enumerate() {
        if c.count == 0 {
            continue;
        }
        let sh = super::super::bed::body_shape(k, c)?;
        let s = match shapes.iter().position(|s| s.same(&sh)) {
            Some(s) => s,
            None => {
                shapes.push(sh);
                shapes.len() - 1
            }
        };
        shape_of.extend(std::iter::repeat_n(s, c.count));
    }
    if !bodies.is_empty() && shapes.len() > super::super::cache::MAX_SHAPES {
        return Err(Error::invalid(
            "classes",
            format!(
                "{} distinct grain shapes; at most {} are supported (bound the orientations per shape)",
                shapes.len(),
                super::super::cache::MAX_SHAPES
            ),
        ));
    }
    Ok((shapes, shape_of))
}
