//! Unit tests of the cell.

use super::*;

fn spec(dims: usize, size: u32, count: usize, to_jam: bool) -> CellSpec {
    CellSpec {
        dims: [dims; 3],
        resolution_um: 1.0,
        digitisation: Digitisation::Paper,
        classes: vec![GrainClass { size, count }],
        to_jam,
    }
}

/// A cell compressed to its target holds every grain whole, without overlap.
#[test]
fn compresses_to_the_target_without_overlap() {
    let sp = spec(30, 3, 100, false);
    let mut cell = Cell::from_rsa(&CellParams::default(), &sp).unwrap();
    assert!(cell.dims()[0] > 30);
    let stop = cell.run(Some(sp.dims), &crate::progress::Silent);
    assert_eq!(stop, CellStop::Target);
    cell.check_no_overlap().unwrap();
    let r = cell.finish(stop);
    assert_eq!(r.dims, [30; 3]);
    assert_eq!(r.rejected_cuts, 0);
    let (img, _) = r.rasterise(&[crate::phase::C3S; 100]);
    let solid = img.voxels.iter().filter(|&&v| v != 0).count();
    assert_eq!(solid, 100 * 123);
}
