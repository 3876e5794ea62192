//! `cempack analyze`: what an image holds ([`cempack::analysis::report`]).

use anyhow::Context;
use cempack::analysis::estimate::ImageEstimate;
use cempack::analysis::report::{Report, ReportOptions};
use clap::Args;
use std::path::PathBuf;

/// Options of `cempack analyze`.
#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// Phase image (.img, any header variant VCCTL or THAMES writes).
    pub image: PathBuf,
    /// Particle image (.pimg) of the same size: adds particle count and size histogram.
    #[arg(long, value_name = "FILE.pimg")]
    pub pimg: Option<PathBuf>,
    /// Voxel order of the files [default: from the header: z-fastest for 7.0, x-fastest for
    /// headerless and THAMES files].
    #[arg(long, value_enum)]
    pub order: Option<cempack::io::vcctl::VoxelOrder>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Porosity profile along x, y and z.
    #[arg(long)]
    pub profile: bool,
    /// Wall-effect (ITZ) thickness at both ends of this axis (x, y or z).
    #[arg(long, value_name = "AXIS")]
    pub itz: Option<char>,
    /// Porosity margin above the bulk that counts as wall effect.
    #[arg(long, default_value_t = 0.02)]
    pub itz_margin: f64,
    /// Smoothing window (slices) of the wall-effect profile.
    #[arg(long, default_value_t = 3)]
    pub itz_window: usize,
    /// REV analysis (the paper's Eq. 9, 8 corner sub-cubes per size, chi^2 < 0.03 %).
    #[arg(long)]
    pub rev: bool,
    /// Cube edges for --rev, comma separated [default: 10, 20, ... up to the region].
    #[arg(long, value_name = "L,L,...")]
    pub rev_sizes: Option<String>,
    /// Restrict --rev to a band of z slices, Z0:Z1 (e.g. the bulk of a packed bed).
    #[arg(long, value_name = "Z0:Z1")]
    pub z_range: Option<String>,
    /// Coordination numbers from the --pimg (paper's Moore rule and face contacts).
    #[arg(long, requires = "pimg")]
    pub coordination: bool,
    /// Smallest particle (voxels) whose coordination is counted (2 skips one-voxel fines).
    #[arg(long, default_value_t = 2)]
    pub min_voxels: u32,
    /// Treat z as walled (a packed bed) instead of periodic for --coordination.
    #[arg(long)]
    pub walled_z: bool,
    /// Two-point correlation S(r) of this set of phases (names or ids, comma separated,
    /// e.g. `1,2` for the silicates), by FFT over the periodic box.
    #[arg(long, value_name = "PHASES")]
    pub two_point: Option<String>,
    /// Largest distance (voxels) of --two-point.
    #[arg(long, default_value_t = 30)]
    pub r_max: usize,
    /// Surface of each solid phase (voxel faces shared with pore): its share of all such
    /// faces, and its specific surface (faces per voxel of the phase).
    #[arg(long)]
    pub surface: bool,
    /// Shape statistics of the grains of at least --min-voxels voxels (needs --pimg):
    /// volume, surface over the equal-volume sphere's, length, width and thickness along
    /// the principal axes, as the real-shape geometry tables give them (grains.csv with
    /// --csv).
    #[arg(long)]
    pub grains: bool,
    /// Also write profile.csv, rev.csv, coordination.csv, two-point.csv, grains.csv into
    /// this folder.
    #[arg(long, value_name = "DIR")]
    pub csv: Option<PathBuf>,
    /// Print the image size and the estimated memory and time; do nothing else.
    #[arg(long)]
    pub dry_run: bool,
}

pub fn run(a: AnalyzeArgs) -> anyhow::Result<()> {
    if a.dry_run {
        let (p, c, t) = (a.pimg.is_some(), a.coordination, a.two_point.is_some());
        return super::estimate::image_dry_run(ImageEstimate::analyze(&a.image, p, c, t));
    }
    let report = Report::from_files(
        &a.image,
        &ReportOptions {
            order: a.order,
            pimg: a.pimg,
            profile: a.profile,
            itz: a.itz,
            itz_margin: a.itz_margin,
            itz_window: a.itz_window,
            rev: a.rev,
            rev_sizes: a.rev_sizes,
            z_range: a.z_range,
            coordination: a.coordination,
            min_voxels: a.min_voxels,
            walled_z: a.walled_z,
            two_point: a.two_point,
            r_max: a.r_max,
            surface: a.surface,
            grains: a.grains,
        },
    )?;
    if let Some(dir) = &a.csv {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("--csv {}: cannot create the folder", dir.display()))?;
        report.write_csvs(dir)?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.to_text());
    }
    Ok(())
}
