//! `cempack convert IN OUT`: export an image (or a particle list) for viewers and
//! lattice-Boltzmann codes ([`cempack::export::Conversion`]), or, with `--to`, an
//! `.img`/`.pimg` pair between the VCCTL 7.0 and CEMHYD3D 3.0 forms
//! ([`cempack::export::IdConversion`]).
use anyhow::Context;
use cempack::analysis::estimate::ImageEstimate;
use cempack::export::{is_csv, Conversion, ExportOptions, Format, IdConversion, VoxelValues};
use cempack::io::vcctl::{IdScheme, VoxelOrder};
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
    /// .tif .tiff .vtp) unless --format is given. With --to, the phase image (.img); the
    /// particle image goes beside it as .pimg.
    #[arg(value_name = "OUT")]
    pub output: PathBuf,
    /// Convert the .img/.pimg pair to another numbering instead of exporting:
    /// `cemhyd3d` from a VCCTL image (CEMHYD3D 3.0 phase ids, no header, 100^3 only,
    /// one-voxel fines 0, particles from 100; a phase CEMHYD3D 3.0 has no id for is an
    /// error), `vcctl` from a headerless CEMHYD3D 3.0 pair (VCCTL 7.0 header and ids,
    /// particles from 2, each fine its own id). The particle image read is --pimg, or
    /// IN with .pimg.
    #[arg(long, value_name = "FORM", conflicts_with_all = ["format", "particles", "mask", "solid", "no_compress", "gzip", "seed"])]
    pub to: Option<IdScheme>,
    /// The output format: vti, vtk, raw (= mhd), npy, tiff, vtp.
    #[arg(long, value_name = "F")]
    pub format: Option<String>,
    /// Particle image (.pimg) whose ids go into a `particle` array (.vti, .vtk); with
    /// --to, the particle image converted (default: IN with .pimg).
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
    /// Voxel order of IN when its header does not tell: z-fastest or x-fastest (with
    /// --to vcctl the default is z-fastest, the order CEMHYD3D's hydration program reads).
    #[arg(long, value_name = "ORDER")]
    pub order: Option<String>,
    /// Micrometres per voxel for a particle-list input, or for the header --to vcctl
    /// writes (default 1.0; `--resolution` is the former name of this flag).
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
    if a.threads == 0 {
        anyhow::bail!("invalid --threads 0: must be at least 1");
    }
    if a.dry_run && !is_csv(&a.input) {
        let estimate = ImageEstimate::convert(&a.input, a.pimg.is_some());
        return super::estimate::image_dry_run(estimate);
    }
    if let Some(to) = a.to {
        let order = match a.order.as_deref() {
            Some(o) => Some(VoxelOrder::parse(o).with_context(|| {
                format!("invalid --order `{o}`: expected z-fastest or x-fastest")
            })?),
            None => None,
        };
        let c = IdConversion {
            input: a.input,
            pimg: a.pimg,
            output: a.output,
            to,
            order,
            resolution: a.resolution_um,
            force: a.force,
        };
        let report = c.run()?;
        for w in &report.warnings {
            eprintln!("warning: {w}");
        }
        return Ok(());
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
