//! `cempack convert IN OUT`: export an image (or a particle list) for viewers and
//! lattice-Boltzmann codes ([`cempack::export::Conversion`]).
use anyhow::Context;
use cempack::analysis::estimate::ImageEstimate;
use cempack::export::{is_csv, Conversion, ExportOptions, Format, VoxelValues};
use cempack::io::vcctl::VoxelOrder;
use clap::Args;
use std::path::PathBuf;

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
    /// Micrometres per voxel for a particle-list input (default 1.0; `--resolution` is
    /// the former name of this flag).
    #[arg(long, alias = "resolution", value_name = "UM")]
    pub resolution_um: Option<f64>,
    /// Generator seed to record in the raw format's JSON sidecar.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Worker threads of the writers (the output is the same for any count).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Print the image size and the estimated memory and time; do nothing else.
    #[arg(long)]
    pub dry_run: bool,
}

pub fn run(a: ConvertArgs) -> anyhow::Result<()> {
    if a.dry_run && !is_csv(&a.input) {
        let estimate = ImageEstimate::convert(&a.input, a.pimg.is_some());
        return super::estimate::image_dry_run(estimate);
    }
    let format = match &a.format {
        Some(f) => Format::parse(f)?,
        None => Format::from_extension(&a.output)?,
    };
    let order = a.order.as_deref().map(|o| {
        VoxelOrder::parse(o)
            .with_context(|| format!("invalid --order `{o}`: expected z-fastest or x-fastest"))
    });
    let order = order.transpose()?;
    let options = ExportOptions {
        compress: !a.no_compress,
        gzip: a.gzip,
        level: a.level,
        values: VoxelValues::from_flags(a.solid.as_deref(), a.mask)?,
        seed: a.seed,
    };
    let c = Conversion {
        input: a.input,
        output: a.output,
        format,
        pimg: a.pimg,
        particles: a.particles,
        order,
        resolution: a.resolution_um,
        force: a.force,
        options,
        threads: a.threads,
    };
    if let Some(message) = c.conflict() {
        anyhow::bail!("{message}");
    }
    Ok(c.run()?)
}
