//! The solid phases of a paste and the conversion between w/c, solid fraction and
//! porosity.
//!
//! Phases are given by **volume fraction of the solids**; cement takes what the other
//! phases leave. A water/cement ratio is a mass ratio of water to all solids (the
//! binder), so with solid volume fractions `f_i` and densities `rho_i` (g/cm^3, water
//! 1.0) the solid volume fraction of the saturated paste is
//! `1 / (1 + w/c * sum(f_i * rho_i))`: w/c 0.40 with pure cement (3.15) gives 0.4425.

use crate::error::{Error, Result};
use crate::phase::{self, PhaseId};
use crate::psd::Psd;
use serde::{Deserialize, Serialize};

/// One solid phase of the mix.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseSpec {
    /// VCCTL phase id.
    pub phase: PhaseId,
    /// Volume fraction of the solids.
    pub fraction: f64,
    /// Density in g/cm^3.
    pub density: f64,
    /// Its size distribution.
    pub psd: Psd,
    /// Where the PSD came from (file, built-in name, model, or `cement`).
    pub psd_label: String,
}

/// What the user asks for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Target {
    /// Water/solids mass ratio.
    Wc(f64),
    /// Solid volume fraction of the box.
    SolidFraction(f64),
    /// Pore volume fraction of the box.
    Porosity(f64),
}

/// Mass of solids per unit solid volume, `sum(f_i * rho_i)`.
///
/// ```
/// let m = cempack::mix::solids_density(&[(1.0, 3.15)]);
/// assert!((m - 3.15).abs() < 1e-12);
/// ```
pub fn solids_density(fractions_densities: &[(f64, f64)]) -> f64 {
    fractions_densities.iter().map(|(f, d)| f * d).sum()
}

impl Target {
    /// The solid volume fraction this target means for a mix of the given
    /// `(volume fraction of solids, density)` pairs.
    ///
    /// ```
    /// use cempack::mix::Target;
    /// let s = Target::Wc(0.40).solid_fraction(&[(1.0, 3.15)]).unwrap();
    /// assert!((s - 0.4425).abs() < 1e-4);
    /// assert!(Target::Wc(0.0).solid_fraction(&[(1.0, 3.15)]).is_err());
    /// assert_eq!(Target::Porosity(0.6).solid_fraction(&[]).unwrap(), 1.0 - 0.6);
    /// ```
    pub fn solid_fraction(&self, mix: &[(f64, f64)]) -> Result<f64> {
        match *self {
            Target::Wc(w) => {
                if !(w.is_finite() && w > 0.0) {
                    return Err(Error::invalid(
                        "wc",
                        format!("w/c must be a positive number, got {w}"),
                    ));
                }
                Ok(1.0 / (1.0 + w * solids_density(mix)))
            }
            Target::SolidFraction(s) => {
                if !(s.is_finite() && s > 0.0 && s < 1.0) {
                    return Err(Error::invalid(
                        "solid-fraction",
                        format!("must lie in (0, 1), got {s}"),
                    ));
                }
                Ok(s)
            }
            Target::Porosity(p) => {
                if !(p.is_finite() && p > 0.0 && p < 1.0) {
                    return Err(Error::invalid(
                        "porosity",
                        format!("must lie in (0, 1), got {p}"),
                    ));
                }
                Ok(1.0 - p)
            }
        }
    }
}

/// The w/c (water/solids mass ratio) of a saturated image from its voxel counts per
/// phase (index = id; index 0 = pore).
///
/// ```
/// let mut counts = [0u64; 256];
/// counts[0] = 1260;
/// counts[1] = 1000;
/// assert!((cempack::mix::wc_from_counts(&counts) - 0.4).abs() < 1e-12);
/// ```
pub fn wc_from_counts(counts: &[u64; 256]) -> f64 {
    let mut solid_mass = 0.0;
    for (id, &n) in counts.iter().enumerate().skip(1) {
        if n > 0 {
            let rho = phase::info(id as u8).map(|p| p.density).unwrap_or(3.15);
            solid_mass += n as f64 * rho;
        }
    }
    if solid_mass == 0.0 {
        f64::INFINITY
    } else {
        counts[0] as f64 / solid_mass
    }
}

/// Parse a `--phase` value `NAME:FRACTION[:PSD]` (PSD a file, a built-in name or
/// `cement` for the cement's PSD, the default).
///
/// ```
/// let (id, f, psd) = cempack::mix::parse_phase_arg("gypsum:0.05").unwrap();
/// assert_eq!((id, f, psd.as_str()), (7, 0.05, "cement"));
/// assert!(cempack::mix::parse_phase_arg("unobtainium:0.1").is_err());
/// ```
pub fn parse_phase_arg(s: &str) -> Result<(PhaseId, f64, String)> {
    let parts: Vec<&str> = s.splitn(3, ':').collect();
    if parts.len() < 2 {
        return Err(Error::invalid(
            "phase",
            format!("`{s}`: expected NAME:FRACTION[:PSD]"),
        ));
    }
    let info = phase::by_name(parts[0]).ok_or_else(|| {
        let names: Vec<&str> = phase::TABLE.iter().skip(1).map(|p| p.key).collect();
        Error::invalid(
            "phase",
            format!("`{}` is not a phase; known: {}", parts[0], names.join(", ")),
        )
    })?;
    if info.id == phase::POROSITY {
        return Err(Error::invalid("phase", "pore is not a solid phase"));
    }
    let f: f64 = parts[1]
        .parse()
        .map_err(|_| Error::invalid("phase", format!("`{}` in `{s}` is not a number", parts[1])))?;
    if !(f.is_finite() && f > 0.0 && f < 1.0) {
        return Err(Error::invalid(
            "phase",
            format!("the fraction of {} must lie in (0, 1), got {f}", info.key),
        ));
    }
    Ok((info.id, f, parts.get(2).unwrap_or(&"cement").to_string()))
}
