//! `cempack convert IN OUT`: export an image (or a particle list) for viewers and
//! lattice-Boltzmann codes.
use anyhow::Context;
use cempack::export::{self, ExportOptions, Format, SolidPhases, VoxelValues};
use cempack::io::vcctl::{self, VoxelOrder};
use clap::Args;
use std::path::{Path, PathBuf};

/// Options of `cempack convert`.
#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// Input: a phase image (.img, any VCCTL/CEMHYD3D/THAMES header), or a particle list
    /// (.csv, for .vtp output).
    #[arg(value_name = "IN")]
    pub input: PathBuf,
    /// Output file; the format comes from its extension (.vti .vtk .raw .raw.gz .mhd .npy
    /// .tif .tiff .vtp) unless --format is given.
    #[arg(value_name = "OUT")]
    pub output: PathBuf,
    /// The output format: vti, vtk, raw (= mhd), npy, tiff, vtp.
    #[arg(long, value_name = "F")]
    pub format: Option<String>,
    /// Particle image (.pimg) whose ids go into a `particle` array (.vti, .vtk).
    #[arg(long, value_name = "P")]
    pub pimg: Option<PathBuf>,
    /// Particle list (.particles.csv) for a .vtp output from an .img input (its
    /// resolution is then the image's).
    #[arg(long, value_name = "CSV")]
    pub particles: Option<PathBuf>,
    /// Write the binary solid/pore mask (1 = solid, 0 = pore) instead of phase ids.
    #[arg(long)]
    pub mask: bool,
    /// Phases counted as solid in the mask: comma-separated names or ids
    /// (default: every phase but pore). Implies --mask.
    #[arg(long, value_name = "LIST")]
    pub solid: Option<String>,
    /// Do not zlib-compress .vti/.vtp data.
    #[arg(long)]
    pub no_compress: bool,
    /// gzip the .raw data file (also chosen by an OUT ending in .raw.gz).
    #[arg(long)]
    pub gzip: bool,
    /// zlib/gzip level 0..=9 for .vti, .vtp and .raw.gz (1 = fastest, 9 = smallest).
    #[arg(long, value_name = "L", default_value_t = 6, value_parser = clap::value_parser!(u32).range(0..=9))]
    pub level: u32,
    /// Replace existing output files.
    #[arg(long)]
    pub force: bool,
    /// Voxel order of IN when its header does not tell: z-fastest or x-fastest.
    #[arg(long, value_name = "ORDER")]
    pub order: Option<String>,
    /// Micrometres per voxel for a particle-list input (default 1.0).
    #[arg(long, value_name = "UM")]
    pub resolution: Option<f64>,
    /// Generator seed to record in the raw format's JSON sidecar.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Print the image size and the estimated memory and time; do nothing else.
    #[arg(long)]
    pub dry_run: bool,
}

fn is_csv(p: &Path) -> bool {
    p.extension()
        .is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case("csv"))
}

fn read_particles(path: &Path) -> anyhow::Result<Vec<cempack::Particle>> {
    let f = std::fs::File::open(path).map_err(|e| cempack::Error::io(path, e))?;
    Ok(cempack::io::particles::read(std::io::BufReader::new(f)).map_err(|e| e.in_file(path))?)
}

pub fn run(a: ConvertArgs) -> anyhow::Result<()> {
    if a.dry_run && !is_csv(&a.input) {
        // The text reader holds the file (~2-4 bytes per voxel) and the image; zlib
        // streams slab by slab (reports/export-bench.md: ~55 ns per voxel at level 6).
        let per_voxel = if a.pimg.is_some() { 12.0 } else { 4.0 };
        return super::estimate::image_dry_run(&a.input, "convert", per_voxel, 80.0);
    }
    let format = match &a.format {
        Some(f) => Format::parse(f)?,
        None => Format::from_extension(&a.output)?,
    };
    let order =
        match &a.order {
            Some(o) => Some(VoxelOrder::parse(o).with_context(|| {
                format!("invalid --order `{o}`: expected z-fastest or x-fastest")
            })?),
            None => None,
        };
    let values = match (&a.solid, a.mask) {
        (Some(list), _) => VoxelValues::Solid(SolidPhases::parse(list)?),
        (None, true) => VoxelValues::Solid(SolidPhases::default()),
        (None, false) => VoxelValues::Phase,
    };
    let opts = ExportOptions {
        compress: !a.no_compress,
        gzip: a.gzip,
        level: a.level,
        values,
        seed: a.seed,
    };
    if let Some(r) = a.resolution {
        if !(r.is_finite() && r > 0.0) {
            anyhow::bail!("invalid --resolution {r}: must be a positive number of micrometres");
        }
    }
    if a.pimg.is_some() && !matches!(format, Format::Vti | Format::LegacyVtk) {
        anyhow::bail!("--pimg adds a particle-id array, which only .vti and .vtk outputs hold");
    }
    // Fail on a bad output path before reading anything.
    export::check_output_with(format, &a.output, a.force, &opts)?;

    if format == Format::Vtp {
        let (particles, resolution) = if is_csv(&a.input) {
            (read_particles(&a.input)?, a.resolution.unwrap_or(1.0))
        } else {
            let csv = a.particles.as_ref().context(
                "a .vtp output holds the particle list: give IN as the .particles.csv, or --particles CSV with an .img IN",
            )?;
            let (h, _) = vcctl::read_img_file(&a.input, order)?;
            (
                read_particles(csv)?,
                a.resolution.unwrap_or(h.resolution_um),
            )
        };
        export::write_particles(&a.output, &particles, resolution, &opts)?;
        return Ok(());
    }
    if is_csv(&a.input) {
        anyhow::bail!(
            "{}: a particle list converts only to .vtp; give a phase image (.img) for {}",
            a.input.display(),
            a.output.display()
        );
    }
    let (_, img) = vcctl::read_img_file(&a.input, order)?;
    let pimg = match &a.pimg {
        Some(p) => {
            let (_, pi) = vcctl::read_pimg_file(p, order)?;
            vcctl::check_pair(p, &img.lattice, &pi.lattice)?;
            Some(pi)
        }
        None => None,
    };
    export::write(format, &a.output, &img, pimg.as_ref(), &opts)?;
    Ok(())
}
