//! The typed options of a generation job: what `cempack generate` takes as flags, what a
//! `--config` TOML file, a batch plan's `[generate]` table or a JSON job holds under the
//! same keys (the flags without dashes; `formats/config-toml.md`).

use crate::error::{Error, Result};
use crate::generate::Method;
use crate::grain::Digitisation;
use crate::io::vcctl::{IdScheme, VoxelOrder};
use crate::pack_method::Protocol;
use crate::psd::{Psd, PsdModel, PsdModelName};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Where a size distribution comes from: a table (file or built-in name) or a model.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct PsdOptions {
    /// PSD table file (VCCTL two-column or a CSV/TSV lab export, see formats/psd-table.md),
    /// or the name of a built-in one: cement140, cement141, cement152.
    #[cfg_attr(
        feature = "cli",
        arg(long, value_name = "FILE|NAME", conflicts_with = "psd_model")
    )]
    pub psd: Option<String>,
    /// A parametric PSD model instead of a table.
    #[cfg_attr(feature = "cli", arg(long, value_enum))]
    pub psd_model: Option<PsdModelName>,
    /// Diameter in um for --psd-model mono.
    #[cfg_attr(feature = "cli", arg(long, value_name = "UM"))]
    pub diameter_um: Option<f64>,
    /// Median diameter (by volume) in um for --psd-model lognormal.
    #[cfg_attr(feature = "cli", arg(long, value_name = "UM"))]
    pub median_um: Option<f64>,
    /// Standard deviation of ln(diameter) for --psd-model lognormal.
    #[cfg_attr(feature = "cli", arg(long))]
    pub sigma: Option<f64>,
    /// Characteristic diameter in um (63.2 % passing) for --psd-model rosin-rammler.
    #[cfg_attr(feature = "cli", arg(long, value_name = "UM"))]
    pub x0_um: Option<f64>,
    /// Spread exponent for --psd-model rosin-rammler.
    #[cfg_attr(feature = "cli", arg(long))]
    pub n: Option<f64>,
}

/// The built-in PSD of a job that names none.
pub const DEFAULT_PSD: &str = "cement140";

impl PsdOptions {
    /// True when no PSD option was given.
    ///
    /// ```
    /// assert!(cempack::pipeline::PsdOptions::default().is_empty());
    /// ```
    pub fn is_empty(&self) -> bool {
        self.psd.is_none() && self.psd_model.is_none()
    }

    /// A human-readable label for summaries ([`DEFAULT_PSD`] when nothing was given).
    pub fn label(&self) -> String {
        match (&self.psd, self.psd_model) {
            (Some(p), _) => p.clone(),
            (None, Some(m)) => format!("{m:?}").to_lowercase(),
            _ => DEFAULT_PSD.into(),
        }
    }

    /// Resolve to a PSD sampled every `step_um` up to `max_um` ([`DEFAULT_PSD`] when
    /// nothing was given). `base` resolves relative file names (a config file's folder).
    pub fn resolve(&self, step_um: f64, max_um: f64, base: Option<&Path>) -> Result<Psd> {
        let need = |v: Option<f64>, flag: &str, model: &str| {
            v.ok_or_else(|| {
                Error::invalid("psd-model", format!("--psd-model {model} needs --{flag}"))
            })
        };
        let model = match self.psd_model {
            None => {
                let name = self.psd.as_deref().unwrap_or(DEFAULT_PSD);
                if let Some(p) = crate::io::psd_table::builtin(name) {
                    return Ok(p);
                }
                let mut path = PathBuf::from(name);
                if let (Some(b), true) = (base, path.is_relative()) {
                    if b.join(&path).exists() {
                        path = b.join(path);
                    }
                }
                if !path.exists() && !name.contains(['/', '.', '\\']) {
                    return Err(Error::invalid(
                        format!("--psd `{name}`"),
                        "is neither a built-in PSD (cement140, cement141, cement152) nor a file",
                    ));
                }
                return crate::io::psd_table::read_file(&path);
            }
            Some(PsdModelName::Mono) => PsdModel::Mono {
                diameter_um: need(self.diameter_um, "diameter-um", "mono")?,
            },
            Some(PsdModelName::Lognormal) => PsdModel::LogNormal {
                median_um: need(self.median_um, "median-um", "lognormal")?,
                sigma: need(self.sigma, "sigma", "lognormal")?,
            },
            Some(PsdModelName::RosinRammler) => PsdModel::RosinRammler {
                x0_um: need(self.x0_um, "x0-um", "rosin-rammler")?,
                n: need(self.n, "n", "rosin-rammler")?,
            },
        };
        model.to_psd(step_um, max_um)
    }
}

/// Flags (and config, plan and job keys) renamed so that one notion has one name
/// across the commands: (former name, name). The former names are still accepted, as
/// clap aliases and serde aliases; the binary warns when one is used.
///
/// ```
/// assert!(cempack::pipeline::RENAMED_KEYS.contains(&("box", "size")));
/// ```
pub const RENAMED_KEYS: &[(&str, &str)] = &[("resolution", "resolution-um"), ("box", "size")];

/// Every option of a generation job. Defaults are those of `cempack generate`; the
/// serde keys are the flags without dashes, and unknown keys are errors.
///
/// ```
/// let o: cempack::pipeline::GenerateOptions = serde_json::from_str(r#"{"wc": 0.35, "size": 40}"#).unwrap();
/// assert_eq!(o.wc, Some(0.35));
/// assert_eq!(o.size, "40");
/// assert_eq!(o.seed, 1);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct GenerateOptions {
    /// PSD table file (VCCTL two-column or a CSV/TSV lab export, see formats/psd-table.md),
    /// or the name of a built-in one: cement140, cement141, cement152.
    #[cfg_attr(
        feature = "cli",
        arg(long, value_name = "FILE|NAME", conflicts_with = "psd_model")
    )]
    pub psd: Option<String>,
    /// A parametric PSD model instead of a table.
    #[cfg_attr(feature = "cli", arg(long, value_enum))]
    pub psd_model: Option<PsdModelName>,
    /// Diameter in um for --psd-model mono.
    #[cfg_attr(feature = "cli", arg(long, value_name = "UM"))]
    pub diameter_um: Option<f64>,
    /// Median diameter (by volume) in um for --psd-model lognormal.
    #[cfg_attr(feature = "cli", arg(long, value_name = "UM"))]
    pub median_um: Option<f64>,
    /// Standard deviation of ln(diameter) for --psd-model lognormal.
    #[cfg_attr(feature = "cli", arg(long))]
    pub sigma: Option<f64>,
    /// Characteristic diameter in um (63.2 % passing) for --psd-model rosin-rammler.
    #[cfg_attr(feature = "cli", arg(long, value_name = "UM"))]
    pub x0_um: Option<f64>,
    /// Spread exponent for --psd-model rosin-rammler.
    #[cfg_attr(feature = "cli", arg(long))]
    pub n: Option<f64>,
    /// Water/solids mass ratio [default: 0.40 when no target is given].
    #[cfg_attr(feature = "cli", arg(long, value_name = "W", group = "target"))]
    pub wc: Option<f64>,
    /// Solid volume fraction of the box instead of --wc.
    #[cfg_attr(feature = "cli", arg(long, value_name = "S", group = "target"))]
    pub solid_fraction: Option<f64>,
    /// Porosity (pore volume fraction) instead of --wc.
    #[cfg_attr(feature = "cli", arg(long, value_name = "P", group = "target"))]
    pub porosity: Option<f64>,
    /// Another solid phase, `NAME:FRACTION[:PSD]`: volume fraction of the solids, PSD a
    /// file or built-in name (default: the cement's). Repeatable. Names: gypsum,
    /// hemihydrate, anhydrite, silica-fume, inert, slag, fly-ash, caco3, free-lime.
    #[cfg_attr(feature = "cli", arg(long, value_name = "NAME:FRACTION[:PSD]"))]
    pub phase: Vec<String>,
    /// Fold the PSD volume above this diameter into particles of this diameter (for boxes
    /// smaller than the coarsest grains; reported in the summary's warnings).
    #[cfg_attr(feature = "cli", arg(long, value_name = "UM"))]
    pub max_diameter_um: Option<f64>,
    /// Box size: N (a cube) or NXxNYxNZ, in voxels.
    #[cfg_attr(
        feature = "cli",
        arg(long, value_name = "N|NXxNYxNZ", default_value = "100")
    )]
    #[serde(deserialize_with = "string_or_integer")]
    pub size: String,
    /// Micrometres per voxel (`--resolution` is the former name of this flag).
    #[cfg_attr(
        feature = "cli",
        arg(long, alias = "resolution", value_name = "UM", default_value_t = 1.0)
    )]
    #[serde(alias = "resolution")]
    pub resolution_um: f64,
    /// Sphere digitisation: genmic (integer diameters, as VCCTL) or paper (Eq. 1, radii).
    #[cfg_attr(feature = "cli", arg(long, value_enum, default_value_t = Digitisation::Genmic))]
    pub digitisation: Digitisation,
    /// Grain shapes: `sphere`, a built-in set of measured cement grains (cement140,
    /// cement152: spherical-harmonic shapes from X-ray tomography), or a folder holding
    /// a shape set (formats/shapes.md). Real shapes are placed by RSA, each grain with
    /// exactly its class's voxels [default: sphere].
    #[cfg_attr(feature = "cli", arg(long, value_name = "sphere|SET|DIR"))]
    pub shape: Option<String>,
    /// Placement method: `auto` packs with the engine when a calibration table reaches the
    /// target and places by RSA when the target is looser than the table's loosest bed.
    #[cfg_attr(feature = "cli", arg(long, value_enum, default_value_t = Method::Auto))]
    pub method: Method,
    /// Where --method pack/auto packs: `cell`, a box periodic in x, y and z compressed
    /// to the target (every planned grain whole, every phase exact), or `bed`, a box cut
    /// from the paper's walled bed (not periodic in z; for comparisons).
    #[cfg_attr(feature = "cli", arg(long, value_enum, default_value_t = Protocol::Cell))]
    pub protocol: Protocol,
    /// With --method pack: this friction coefficient, no table and no refinement.
    #[cfg_attr(feature = "cli", arg(long, value_name = "C"))]
    pub cof: Option<f64>,
    /// Calibration table for --method pack/auto (from `cempack calibrate` or a cache)
    /// [default: the built-in table for the grains, else the cache, else calibrate now].
    #[cfg_attr(feature = "cli", arg(long, value_name = "FILE"))]
    pub calibration: Option<PathBuf>,
    /// Folder of the tables calibrated on the fly [default: $XDG_CACHE_HOME/cempack or
    /// ~/.cache/cempack].
    #[cfg_attr(
        feature = "cli",
        arg(
            long,
            value_name = "DIR",
            env = "CEMPACK_CACHE",
            hide_env_values = true
        )
    )]
    #[serde(skip_serializing)]
    pub calibration_cache: Option<PathBuf>,
    /// Smallest nominal diameter (voxels) the engine packs; smaller grains and the
    /// one-voxel fines are added by RSA into the pores of the cut box.
    #[cfg_attr(feature = "cli", arg(long, value_name = "D", default_value_t = 5))]
    pub pack_min_diameter: u32,
    /// Largest accepted distance of the achieved solid fraction from the target
    /// (--method pack); further, cof is refined on fresh runs.
    #[cfg_attr(feature = "cli", arg(long, value_name = "T", default_value_t = 0.005))]
    pub tolerance: f64,
    /// Most packing runs of one --method pack generation (the first included).
    #[cfg_attr(feature = "cli", arg(long, value_name = "N", default_value_t = 6))]
    pub pack_rounds: u32,
    /// Minimum gap between particles in voxels (0-2).
    #[cfg_attr(feature = "cli", arg(long, value_name = "VOXELS", default_value_t = 0))]
    pub dispersion: u32,
    /// Positions tried per particle before RSA gives up.
    #[cfg_attr(
        feature = "cli",
        arg(long, value_name = "N", default_value_t = 1_000_000)
    )]
    pub max_tries: u64,
    /// Report particles RSA cannot place in the summary instead of failing.
    #[cfg_attr(feature = "cli", arg(long))]
    pub allow_shortfall: bool,
    /// Give all one-voxel fines of a phase one particle id (keeps ids <= 32,767 for disrealnew).
    #[cfg_attr(feature = "cli", arg(long))]
    pub fines_share_id: bool,
    /// Voxel order of the written images.
    #[cfg_attr(feature = "cli", arg(long, value_enum, default_value_t = VoxelOrder::ZFastest))]
    pub order: VoxelOrder,
    /// Phase and particle numbering of the written images (for CEMHYD3D 3.0 see
    /// docs/hydrating-with-cemhyd3d.md).
    #[cfg_attr(feature = "cli", arg(long, value_enum, default_value_t = IdScheme::Vcctl))]
    pub ids: IdScheme,
    /// Also write these exports beside the .img: vti, vtk, raw (with .mhd and .json), npy,
    /// tiff, vtp (the particle list as points), comma separated.
    #[cfg_attr(feature = "cli", arg(long, value_name = "FORMATS"))]
    pub export: Option<String>,
    /// Export a solid/pore mask (1/0) instead of phase ids, with these solid phases
    /// (names or ids, comma separated; `all` = every non-pore phase).
    #[cfg_attr(feature = "cli", arg(long, value_name = "PHASES"))]
    pub export_solid: Option<String>,
    /// Distribute the clinker phases (C3S, C2S, C3A, C4AF, alkali sulfates) over the
    /// cement with the built-in data of this cement (cement140, cement141, cement152)
    /// [default: the built-in cement's own when --psd names one or is not given].
    #[cfg_attr(feature = "cli", arg(long, value_name = "NAME", conflicts_with_all = ["pfc", "correlation"]))]
    pub clinker: Option<String>,
    /// Keep all cement one phase (id 1) instead of the clinker phases a built-in cement
    /// gets by default.
    #[cfg_attr(
        feature = "cli",
        arg(long, conflicts_with_all = ["clinker", "pfc", "correlation"])
    )]
    pub no_clinker: bool,
    /// Add none of the calcium sulfates (gypsum, hemihydrate, anhydrite) that VCCTL adds
    /// to a built-in cement and cempack adds by default (a --phase gypsum, hemihydrate
    /// or anhydrite also replaces them).
    #[cfg_attr(feature = "cli", arg(long))]
    pub no_sulfates: bool,
    /// Clinker phase fractions (.pfc) for the distribution, with --correlation.
    #[cfg_attr(
        feature = "cli",
        arg(long, value_name = "FILE", requires = "correlation")
    )]
    pub pfc: Option<PathBuf>,
    /// Root of the correlation files (ROOT.sil, ROOT.c3s, ROOT.c3a|.c4f ...), with --pfc.
    #[cfg_attr(feature = "cli", arg(long, value_name = "ROOT", requires = "pfc"))]
    pub correlation: Option<PathBuf>,
    /// Also write PNG slices (xy, xz, yz through the centre) and the solid-fraction
    /// profile (SVG) beside the image.
    #[cfg_attr(feature = "cli", arg(long))]
    pub render: bool,
    /// Master seed (recorded in the summary).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1))]
    pub seed: u64,
    /// Output folder.
    #[cfg_attr(
        feature = "cli",
        arg(long, value_name = "DIR", default_value = "cempack-out")
    )]
    pub out: PathBuf,
    /// Stem of the output files.
    #[cfg_attr(feature = "cli", arg(long, default_value = "microstructure"))]
    pub name: String,
    /// Refuse the job if its estimated peak memory exceeds this (e.g. 8G) [default: the
    /// memory available now].
    #[cfg_attr(feature = "cli", arg(long, value_name = "SIZE"))]
    pub max_memory: Option<String>,
    /// Worker threads for the packing engine and the image writers (RSA itself is
    /// sequential; the outputs are the same for any count).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1))]
    pub threads: usize,
    /// Overwrite existing outputs.
    #[cfg_attr(feature = "cli", arg(long))]
    #[serde(skip_serializing)]
    pub force: bool,
}

impl Default for GenerateOptions {
    fn default() -> Self {
        GenerateOptions {
            psd: None,
            psd_model: None,
            diameter_um: None,
            median_um: None,
            sigma: None,
            x0_um: None,
            n: None,
            wc: None,
            solid_fraction: None,
            porosity: None,
            phase: Vec::new(),
            max_diameter_um: None,
            size: "100".into(),
            resolution_um: 1.0,
            digitisation: Digitisation::Genmic,
            shape: None,
            method: Method::Auto,
            protocol: Protocol::Cell,
            cof: None,
            calibration: None,
            calibration_cache: None,
            pack_min_diameter: 5,
            tolerance: 0.005,
            pack_rounds: 6,
            dispersion: 0,
            max_tries: 1_000_000,
            allow_shortfall: false,
            fines_share_id: false,
            order: VoxelOrder::ZFastest,
            ids: IdScheme::Vcctl,
            export: None,
            export_solid: None,
            clinker: None,
            no_clinker: false,
            no_sulfates: false,
            pfc: None,
            correlation: None,
            render: false,
            seed: 1,
            out: PathBuf::from("cempack-out"),
            name: "microstructure".into(),
            max_memory: None,
            threads: 1,
            force: false,
        }
    }
}

/// A box size given as `"100"`, `100` or `"40x40x60"`.
fn string_or_integer<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<String, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Size {
        Text(String),
        Number(u64),
    }
    match Size::deserialize(d) {
        Ok(Size::Text(s)) => Ok(s),
        Ok(Size::Number(n)) => Ok(n.to_string()),
        Err(_) => Err(serde::de::Error::custom(
            "invalid type: expected a size N or \"NXxNYxNZ\" (a positive integer or a string)",
        )),
    }
}

/// An out-of-range value of option `key`: `invalid --key VALUE: what`.
pub(crate) fn bad(key: &str, value: impl std::fmt::Display, what: &str) -> Error {
    Error::invalid(format!("--{key} {value}"), what.to_string())
}

/// Parse `N` or `NXxNYxNZ` (the `size` key).
///
/// ```
/// assert_eq!(cempack::pipeline::parse_size("40x50x60").unwrap(), [40, 50, 60]);
/// assert!(cempack::pipeline::parse_size("10x0x10").is_err());
/// ```
pub fn parse_size(s: &str) -> Result<[usize; 3]> {
    let bad = |what: &str| {
        Error::invalid(
            format!("--size `{}`", crate::error::short_token(s)),
            what.to_string(),
        )
    };
    let nums: Vec<usize> = s
        .split(['x', 'X'])
        .map(|p| p.trim().parse::<usize>().ok().filter(|&n| n > 0))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| bad("expected N or NXxNYxNZ with positive integers"))?;
    let dims = match nums.as_slice() {
        [n] => [*n; 3],
        [a, b, c] => [*a, *b, *c],
        _ => return Err(bad("expected N or NXxNYxNZ")),
    };
    crate::lattice::checked_voxels(dims, &format!("--size `{}`", crate::error::short_token(s)))?;
    Ok(dims)
}

/// Parse a memory size: `800M`, `8G`, `1.5GiB`, or bytes.
///
/// ```
/// assert_eq!(cempack::pipeline::parse_memory("2K").unwrap(), 2048);
/// ```
pub fn parse_memory(s: &str) -> Result<u64> {
    let t = s.trim().to_ascii_uppercase();
    let t = t.trim_end_matches("IB").trim_end_matches('B');
    let (num, mult) = match t.chars().last() {
        Some('K') => (&t[..t.len() - 1], 1u64 << 10),
        Some('M') => (&t[..t.len() - 1], 1 << 20),
        Some('G') => (&t[..t.len() - 1], 1 << 30),
        Some('T') => (&t[..t.len() - 1], 1 << 40),
        _ => (t, 1),
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| Error::invalid(format!("memory size `{s}`"), "expected e.g. 800M, 8G"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(Error::invalid(
            format!("memory size `{s}`"),
            "must be positive",
        ));
    }
    Ok((v * mult as f64) as u64)
}

impl GenerateOptions {
    /// The cement's PSD options.
    pub fn psd_options(&self) -> PsdOptions {
        PsdOptions {
            psd: self.psd.clone(),
            psd_model: self.psd_model,
            diameter_um: self.diameter_um,
            median_um: self.median_um,
            sigma: self.sigma,
            x0_um: self.x0_um,
            n: self.n,
        }
    }

    /// Check every value's range before anything runs. Errors name the key
    /// (`Error::Invalid { field }` with the key as in a config file).
    ///
    /// ```
    /// let mut o = cempack::pipeline::GenerateOptions::default();
    /// o.wc = Some(-0.3);
    /// assert!(o.validate().unwrap_err().to_string().contains("wc"));
    /// ```
    pub fn validate(&self) -> Result<()> {
        let positive = |key: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(key, v, "must be a positive number"))
            }
        };
        if let Some(w) = self.wc {
            if !(w.is_finite() && w > 0.0 && w <= 100.0) {
                return Err(bad(
                    "wc",
                    w,
                    "must be a water/solids mass ratio above 0 and at most 100",
                ));
            }
        }
        for (key, v) in [
            ("solid-fraction", self.solid_fraction),
            ("porosity", self.porosity),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0 && v < 1.0) {
                    return Err(bad(key, v, "must lie between 0 and 1"));
                }
            }
        }
        if let Some(d) = self.max_diameter_um {
            positive("max-diameter-um", d)?;
        }
        crate::lattice::check_resolution(self.resolution_um, "--resolution-um")?;
        if let Some(c) = self.cof {
            if !(c.is_finite() && c >= 0.0) {
                return Err(bad("cof", c, "must be a non-negative number"));
            }
            if self.method == Method::Rsa {
                return Err(bad(
                    "cof",
                    c,
                    "sets the packing engine's friction; it has no effect with --method rsa (use --method pack or auto)",
                ));
            }
        }
        positive("tolerance", self.tolerance)?;
        if self.pack_rounds == 0 {
            return Err(bad("pack-rounds", 0, "must be at least 1"));
        }
        if self.threads == 0 {
            return Err(bad("threads", 0, "must be at least 1"));
        }
        for (key, v) in [
            ("diameter-um", self.diameter_um),
            ("median-um", self.median_um),
            ("sigma", self.sigma),
            ("x0-um", self.x0_um),
            ("n", self.n),
        ] {
            if let Some(v) = v {
                positive(key, v)?;
            }
        }
        if self.no_clinker && (self.clinker.is_some() || self.pfc.is_some()) {
            return Err(Error::invalid(
                "no-clinker",
                "cannot be used with clinker or pfc (--clinker, --pfc)",
            ));
        }
        if self.shape.as_deref().is_some_and(|v| v != "sphere") && self.method == Method::Pack {
            return Err(Error::invalid(
                "--shape",
                "real shapes are placed by RSA (--method rsa or auto); the packing engine takes spheres only in this version",
            ));
        }
        parse_size(&self.size)?;
        if let Some(m) = &self.max_memory {
            parse_memory(m)?;
        }
        Ok(())
    }
}

impl GenerateOptions {
    /// These options (from a file) with the fields that `given` names taken from `flags`
    /// (from the command line); `force` and the cache folder, which summaries do not
    /// record, are taken from `flags` when given there.
    ///
    /// ```
    /// use cempack::pipeline::GenerateOptions;
    /// let file = GenerateOptions { wc: Some(0.45), ..Default::default() };
    /// let flags = GenerateOptions { force: true, seed: 3, ..Default::default() };
    /// let m = file.overridden_by(&flags, |k| k == "seed" || k == "force").unwrap();
    /// assert_eq!((m.wc, m.seed, m.force), (Some(0.45), 3, true));
    /// ```
    pub fn overridden_by(
        &self,
        flags: &GenerateOptions,
        given: impl Fn(&str) -> bool,
    ) -> Result<GenerateOptions> {
        let mut m = super::config::merge(self, flags, &given)?;
        m.force = if given("force") {
            flags.force
        } else {
            self.force
        };
        m.calibration_cache = if given("calibration-cache") {
            flags.calibration_cache.clone()
        } else {
            self.calibration_cache.clone()
        };
        Ok(m)
    }
}
