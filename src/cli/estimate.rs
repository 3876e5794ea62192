//! `--dry-run` of the commands that work on an existing image: the image's size from
//! its header and a memory and time estimate, before anything large is read.

use std::path::Path;

/// Print the estimate of running `what` on the image at `path`: `bytes_per_voxel` of
/// peak memory and `ns_per_voxel` of time (figures measured on the 2-core reference
/// machine, see reports/).
pub fn image_dry_run(
    path: &Path,
    what: &str,
    bytes_per_voxel: f64,
    ns_per_voxel: f64,
) -> anyhow::Result<()> {
    let h = cempack::io::vcctl::read_header_file(path)?;
    let n = (h.dims[0] * h.dims[1] * h.dims[2]) as f64;
    println!(
        "{}: {}x{}x{} voxels at {} um/voxel ({:?} header); {what}: estimated peak memory {:.0} MB, time {:.1} s",
        path.display(),
        h.dims[0],
        h.dims[1],
        h.dims[2],
        h.resolution_um,
        h.kind,
        (n * bytes_per_voxel + 12e6) / 1e6,
        n * ns_per_voxel * 1e-9
    );
    Ok(())
}
