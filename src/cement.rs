//! The built-in cements as a whole: what VCCTL's cement database says about each of
//! them beside its PSD (`crate::io::psd_table::builtin`) and clinker phases
//! (`crate::io::pfc::builtin`): specific gravity, Blaine fineness and the calcium
//! sulfates VCCTL adds to it.
//!
//! The values are those of the NIST VCCTL database (public data), the same as
//! `fixtures/cements.csv` (a test checks the two agree). The sulfates are **mass
//! fractions of the cement**, the cement being clinker plus sulfates: VCCTL's
//! microstructure form takes the sulfates' volume fractions as fractions of the cement's
//! volume and gives the clinker the rest (`clinker = cement - sulfates`). cempack keeps
//! the masses and converts them to volumes with its own densities
//! ([`crate::mix::cement_volume_fractions`]); see `docs/guide.md`.

use crate::phase::{PhaseId, ANHYDRITE, GYPSUM, HEMIHYD};

/// One built-in cement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cement {
    /// Name (`cement140`), as `--psd` and `--clinker` take it.
    pub name: &'static str,
    /// Specific gravity of the cement (g/cm^3).
    pub specific_gravity: f64,
    /// Blaine fineness in m^2/kg, when the database has it.
    pub blaine_m2_per_kg: Option<f64>,
    /// Calcium sulfates added to the cement: `(phase, mass fraction of the cement)`,
    /// gypsum (dihydrate), hemihydrate, anhydrite in that order (zeros kept).
    pub sulfates: [(PhaseId, f64); 3],
}

/// The built-in cements (CCRL cements 140, 141 and 152).
pub const BUILTIN: &[Cement] = &[
    Cement {
        name: "cement140",
        specific_gravity: 3.15,
        blaine_m2_per_kg: Some(402.0),
        sulfates: [(GYPSUM, 0.0039), (HEMIHYD, 0.022), (ANHYDRITE, 0.016)],
    },
    Cement {
        name: "cement141",
        specific_gravity: 3.15,
        blaine_m2_per_kg: Some(397.0),
        sulfates: [(GYPSUM, 0.019), (HEMIHYD, 0.041), (ANHYDRITE, 0.0)],
    },
    Cement {
        name: "cement152",
        specific_gravity: 3.15,
        blaine_m2_per_kg: None,
        sulfates: [(GYPSUM, 0.0194), (HEMIHYD, 0.0265), (ANHYDRITE, 0.002)],
    },
];

/// A built-in cement by name.
///
/// ```
/// let c = cempack::cement::builtin("cement140").unwrap();
/// assert_eq!(c.sulfates[1], (cempack::phase::HEMIHYD, 0.022));
/// assert!(cempack::cement::builtin("cement999").is_none());
/// ```
pub fn builtin(name: &str) -> Option<&'static Cement> {
    BUILTIN.iter().find(|c| c.name == name)
}

impl Cement {
    /// The sulfates with a non-zero mass fraction.
    ///
    /// ```
    /// let c = cempack::cement::builtin("cement141").unwrap();
    /// assert_eq!(c.present_sulfates().count(), 2);
    /// ```
    pub fn present_sulfates(&self) -> impl Iterator<Item = (PhaseId, f64)> + '_ {
        self.sulfates.iter().copied().filter(|&(_, m)| m > 0.0)
    }
}
