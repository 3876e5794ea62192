//! `--dry-run` of the commands that work on an existing image: the image's size from its
//! header and a memory and time estimate, before anything large is read. The figures
//! per voxel were measured on the 2-core reference machine (see `reports/`).

use crate::error::Result;
use crate::io::vcctl::{self, ImgHeader};
use std::path::{Path, PathBuf};

/// The size of an image and what a command on it will cost. Its `Display` is the line
/// the commands' `--dry-run` prints.
#[derive(Debug, Clone)]
pub struct ImageEstimate {
    /// The image file.
    pub path: PathBuf,
    /// The command (`analyze`, `convert`, ...).
    pub what: String,
    /// The image's header.
    pub header: ImgHeader,
    /// Estimated peak memory, MB.
    pub peak_memory_mb: f64,
    /// Estimated run time, seconds.
    pub seconds: f64,
}

impl ImageEstimate {
    /// The estimate of running `what` on the image at `path` (only its header is read):
    /// `bytes_per_voxel` of peak memory (plus 12 MB) and `ns_per_voxel` of time.
    pub fn new(path: &Path, what: &str, bytes_per_voxel: f64, ns_per_voxel: f64) -> Result<Self> {
        let header = vcctl::read_header_file(path)?;
        let n = (header.dims[0] * header.dims[1] * header.dims[2]) as f64;
        Ok(ImageEstimate {
            path: path.to_path_buf(),
            what: what.to_string(),
            header,
            peak_memory_mb: (n * bytes_per_voxel + 12e6) / 1e6,
            seconds: n * ns_per_voxel * 1e-9,
        })
    }

    /// `cempack analyze`: the image (3-4 bytes per voxel while read), the particle image
    /// (4 + text) and the per-particle contact lists of the coordination numbers.
    pub fn analyze(path: &Path, pimg: bool, coordination: bool, two_point: bool) -> Result<Self> {
        let per_voxel = 4.0 + if pimg { 10.0 } else { 0.0 };
        let ns =
            30.0 + if coordination { 300.0 } else { 0.0 } + if two_point { 400.0 } else { 0.0 };
        ImageEstimate::new(path, "analyze", per_voxel, ns)
    }

    /// `cempack convert`: the text reader holds the file (~2-4 bytes per voxel) and the
    /// image; zlib streams slab by slab (`reports/export-bench.md`: ~55 ns per voxel at
    /// level 6).
    pub fn convert(path: &Path, pimg: bool) -> Result<Self> {
        let per_voxel = if pimg { 12.0 } else { 4.0 };
        ImageEstimate::new(path, "convert", per_voxel, 80.0)
    }

    /// `cempack render`.
    pub fn render(path: &Path) -> Result<Self> {
        ImageEstimate::new(path, "render", 4.0, 25.0)
    }

    /// `cempack distribute` (`reports/clinker-bench.md`: 81 MB and ~1.9 s CPU at 100^3,
    /// 634 MB at 200^3).
    pub fn distribute(path: &Path) -> Result<Self> {
        ImageEstimate::new(path, "distribute", 80.0, 2000.0)
    }
}

impl std::fmt::Display for ImageEstimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let h = &self.header;
        write!(
            f,
            "{}: {}x{}x{} voxels at {} um/voxel ({:?} header); {}: estimated peak memory {:.0} MB, time {:.1} s",
            self.path.display(),
            h.dims[0],
            h.dims[1],
            h.dims[2],
            h.resolution_um,
            h.kind,
            self.what,
            self.peak_memory_mb,
            self.seconds
        )
    }
}
