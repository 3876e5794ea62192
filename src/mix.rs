//! The solid phases of a paste and the conversion between w/c, solid fraction and
//! porosity.
//!
//! Phases are given by **volume fraction of the solids**; cement takes what the other
//! phases leave. A water/cement ratio is a mass ratio of water to all solids (the
//! binder), so with solid volume fractions `f_i` and densities `rho_i` (g/cm^3, water
//! 1.0) the solid volume fraction of the saturated paste is
//! `1 / (1 + w/c * sum(f_i * rho_i))`: w/c 0.40 with pure cement (3.15) gives 0.4425.

use crate::error::{Error, Result};
use crate::io::pfc::PhaseFractions;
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
    wc_from_counts_with(counts, density)
}

/// cempack's density of a phase id: the phase table's ([`crate::phase::TABLE`]), 3.15 for
/// an unknown id. Id 1 is 3.15 whether it stands for all the cement or, after the
/// clinker split, for C3S alone.
///
/// ```
/// assert_eq!(cempack::mix::density(4), 3.73);
/// assert_eq!(cempack::mix::density(200), 3.15);
/// ```
pub fn density(id: PhaseId) -> f64 {
    phase::info(id).map(|p| p.density).unwrap_or(3.15)
}

/// The w/c of a saturated image from its voxel counts with the densities `rho(id)` of
/// the solid phases: pore voxels (water, 1.0) over `sum(voxels_i rho_i)`.
///
/// ```
/// let mut counts = [0u64; 256];
/// counts[0] = 321;
/// counts[1] = 250;
/// let wc = cempack::mix::wc_from_counts_with(&counts, cempack::mix::cemhyd3d_specific_gravity);
/// assert!((wc - 0.4).abs() < 1e-12);
/// ```
pub fn wc_from_counts_with(counts: &[u64; 256], rho: impl Fn(PhaseId) -> f64) -> f64 {
    let mut solid_mass = 0.0;
    for (id, &n) in counts.iter().enumerate().skip(1) {
        if n > 0 {
            solid_mass += n as f64 * rho(id as PhaseId);
        }
    }
    if solid_mass == 0.0 {
        f64::INFINITY
    } else {
        counts[0] as f64 / solid_mass
    }
}

/// The specific gravity CEMHYD3D 3.0's `disrealnew` gives a phase (its `specgrav`
/// table): C3S 3.21, C2S 3.28, C3A 3.038, C4AF 3.73, gypsum 2.32, hemihydrate 2.74,
/// anhydrite 2.61, silica fume (its POZZ) 2.22, inert filler 2.2, CaCO3 2.71, slag 2.87
/// (disrealnew reads slag's from `slagchar.dat`; 2.87 is cempack's); every other phase,
/// which disrealnew 3.0 has no fresh-paste gravity for, takes cempack's [`density`].
/// Id 1 is taken as C3S (3.21), as disrealnew reads it.
///
/// ```
/// use cempack::mix::cemhyd3d_specific_gravity as sg;
/// assert_eq!((sg(1), sg(3), sg(7)), (3.21, 3.038, 2.32));
/// assert_eq!(sg(5), cempack::mix::density(5));
/// ```
pub fn cemhyd3d_specific_gravity(id: PhaseId) -> f64 {
    match id {
        phase::C3S => 3.21,
        phase::C2S => 3.28,
        phase::C3A => 3.038,
        phase::C4AF => 3.73,
        phase::GYPSUM => 2.32,
        phase::HEMIHYD => 2.74,
        phase::ANHYDRITE => 2.61,
        phase::SFUME => 2.22,
        phase::INERT => 2.2,
        phase::CACO3 => 2.71,
        phase::SLAG => 2.87,
        other => density(other),
    }
}

/// The density of a clinker of the given phase volume fractions (a `.pfc`), with
/// cempack's densities ([`density`]): `sum(v_i rho_i) / sum(v_i)`. The fractions are
/// normalised because the clinker split gives each phase `v_i / sum(v)` of the cement
/// voxels, so this is the density of the cement voxels once split: a plan made with it
/// gives the image the target w/c.
///
/// ```
/// let f = cempack::io::pfc::builtin("cement140").unwrap();
/// let rho = cempack::mix::clinker_density(&f);
/// assert!((rho - 3.2024).abs() < 1e-3);
/// ```
pub fn clinker_density(f: &PhaseFractions) -> f64 {
    let total: f64 = f.rows.iter().map(|r| r.1).sum();
    if total <= 0.0 {
        return density(phase::C3S);
    }
    f.rows.iter().map(|r| r.1 * density(r.0)).sum::<f64>() / total
}

/// Volume fractions of the cement (clinker plus calcium sulfates) from the sulfates'
/// mass fractions of the cement: the clinker (density `clinker_density`) has the mass
/// the sulfates leave, and each part's volume is its mass over its density
/// ([`density`]). Returns the clinker's volume fraction and each sulfate's, in the
/// order given.
///
/// ```
/// use cempack::phase::{GYPSUM, HEMIHYD};
/// let (c, s) = cempack::mix::cement_volume_fractions(3.15, &[(GYPSUM, 0.05), (HEMIHYD, 0.0)]).unwrap();
/// let v = 0.05 / 2.32 / (0.95 / 3.15 + 0.05 / 2.32);
/// assert!((s[0].1 - v).abs() < 1e-12 && s[1].1 == 0.0);
/// assert!((c + s[0].1 - 1.0).abs() < 1e-12);
/// assert!(cempack::mix::cement_volume_fractions(3.15, &[(GYPSUM, 1.0)]).is_err());
/// ```
pub fn cement_volume_fractions(
    clinker_density: f64,
    sulfates: &[(PhaseId, f64)],
) -> Result<(f64, Vec<(PhaseId, f64)>)> {
    let sum: f64 = sulfates.iter().map(|s| s.1).sum();
    if !(0.0..1.0).contains(&sum) || sulfates.iter().any(|s| s.1 < 0.0) {
        return Err(Error::invalid(
            "sulfates",
            format!("the sulfates' mass fractions of the cement sum to {sum}: each must be >= 0 and the sum below 1"),
        ));
    }
    let clinker_vol = (1.0 - sum) / clinker_density;
    let vols: Vec<f64> = sulfates.iter().map(|&(p, m)| m / density(p)).collect();
    let total = clinker_vol + vols.iter().sum::<f64>();
    Ok((
        clinker_vol / total,
        sulfates
            .iter()
            .zip(&vols)
            .map(|(&(p, _), v)| (p, v / total))
            .collect(),
    ))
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
