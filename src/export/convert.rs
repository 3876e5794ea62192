//! One file to another (`cempack convert`): a phase image to any voxel format, or a
//! particle list to `.vtp`, once the flags are parsed.

use super::{
    check_output_with, write, write_particles, ExportOptions, Format, SolidPhases, VoxelValues,
};
use crate::error::{Error, Result};
use crate::io::vcctl::{self, VoxelOrder};
use crate::particle::Particle;
use std::path::{Path, PathBuf};

impl VoxelValues {
    /// The values of `--solid LIST` (the mask of those phases) or `--mask` (every phase
    /// but pore solid); phase ids without either.
    ///
    /// ```
    /// use cempack::export::VoxelValues;
    /// assert_eq!(VoxelValues::from_flags(None, false).unwrap(), VoxelValues::Phase);
    /// assert_ne!(VoxelValues::from_flags(Some("1,2"), false).unwrap(), VoxelValues::Phase);
    /// ```
    pub fn from_flags(solid: Option<&str>, mask: bool) -> Result<VoxelValues> {
        Ok(match (solid, mask) {
            (Some(list), _) => VoxelValues::Solid(SolidPhases::parse(list)?),
            (None, true) => VoxelValues::Solid(SolidPhases::default()),
            (None, false) => VoxelValues::Phase,
        })
    }
}

/// Whether `path` names a particle list (`.csv`).
///
/// ```
/// assert!(cempack::export::is_csv("a/b.particles.CSV".as_ref()));
/// ```
pub fn is_csv(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case("csv"))
}

/// A conversion: what to read, what to write and how.
#[derive(Debug, Clone)]
pub struct Conversion {
    /// A phase image (`.img`), or a particle list (`.csv`) for a `.vtp` output.
    pub input: PathBuf,
    /// The output file.
    pub output: PathBuf,
    /// Its format.
    pub format: Format,
    /// Particle image whose ids go into a `particle` array (`.vti`, `.vtk`).
    pub pimg: Option<PathBuf>,
    /// Particle list for a `.vtp` output from an `.img` input.
    pub particles: Option<PathBuf>,
    /// Voxel order of the input when its header does not tell.
    pub order: Option<VoxelOrder>,
    /// Micrometres per voxel of a particle list (default: the image's, or 1.0).
    pub resolution: Option<f64>,
    /// Replace existing output files.
    pub force: bool,
    /// Compression, values and seed of the output.
    pub options: ExportOptions,
    /// Worker threads of the writers (block compression); the bytes are the same for
    /// any count. 0 counts as 1.
    pub threads: usize,
}

fn read_particles(path: &Path) -> Result<Vec<Particle>> {
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    crate::io::particles::read(std::io::BufReader::new(f)).map_err(|e| e.in_file(path))
}

impl Conversion {
    /// What is wrong with this combination of input, output and options, as a message
    /// naming the command line's flags; `None` when it can run.
    pub fn conflict(&self) -> Option<String> {
        let csv = is_csv(&self.input);
        if let Some(r) = self.resolution.filter(|r| !(r.is_finite() && *r > 0.0)) {
            Some(format!(
                "invalid --resolution-um {r}: must be a positive number of micrometres"
            ))
        } else if self.pimg.is_some() && !matches!(self.format, Format::Vti | Format::LegacyVtk) {
            Some("--pimg adds a particle-id array, which only .vti and .vtk outputs hold".into())
        } else if self.format == Format::Vtp && !csv && self.particles.is_none() {
            Some("a .vtp output holds the particle list: give IN as the .particles.csv, or --particles CSV with an .img IN".into())
        } else if self.format != Format::Vtp && csv {
            Some(format!(
                "{}: a particle list converts only to .vtp; give a phase image (.img) for {}",
                self.input.display(),
                self.output.display()
            ))
        } else {
            None
        }
    }

    /// Check the flags ([`Conversion::conflict`]) and the outputs (before anything is
    /// read), then read the input and write the output atomically, on a pool of
    /// [`Conversion::threads`] threads of its own.
    pub fn run(&self) -> Result<()> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(self.threads.max(1))
            .build()
            .map_err(|e| Error::invalid("--threads", e.to_string()))?;
        pool.install(|| self.run_here())
    }

    fn run_here(&self) -> Result<()> {
        if let Some(m) = self.conflict() {
            return Err(Error::invalid("conversion", m));
        }
        // Fail on a bad output path before reading anything.
        check_output_with(self.format, &self.output, self.force, &self.options)?;
        if self.format == Format::Vtp {
            let (particles, resolution) = match (&self.particles, is_csv(&self.input)) {
                (_, true) => (read_particles(&self.input)?, self.resolution.unwrap_or(1.0)),
                (Some(csv), false) => {
                    let (h, _) = vcctl::read_img_file(&self.input, self.order)?;
                    let r = self.resolution.unwrap_or(h.resolution_um);
                    (read_particles(csv)?, r)
                }
                (None, false) => unreachable!("Conversion::conflict"),
            };
            write_particles(&self.output, &particles, resolution, &self.options)?;
            return Ok(());
        }
        let (_, img) = vcctl::read_img_file(&self.input, self.order)?;
        let pimg = match &self.pimg {
            Some(p) => {
                let (_, pi) = vcctl::read_pimg_file(p, self.order)?;
                vcctl::check_pair(p, &img.lattice, &pi.lattice)?;
                Some(pi)
            }
            None => None,
        };
        write(
            self.format,
            &self.output,
            &img,
            pimg.as_ref(),
            &self.options,
        )?;
        Ok(())
    }
}
