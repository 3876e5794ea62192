//! Phase ids (VCCTL 7.0 and CEMHYD3D 3.0 numbering), names and densities.
//!
//! cempack works in VCCTL 7.0 ids throughout; [`to_cemhyd3d`] maps an id for the
//! CEMHYD3D 3.0 writer. See `formats/phases.md`.

/// A VCCTL 7.0 phase id.
pub type PhaseId = u8;

/// Pore (water-filled) voxel.
pub const POROSITY: PhaseId = 0;
/// Tricalcium silicate; also "cement" before clinker phases are distributed.
pub const C3S: PhaseId = 1;
/// Dicalcium silicate.
pub const C2S: PhaseId = 2;
/// Tricalcium aluminate.
pub const C3A: PhaseId = 3;
/// Tetracalcium aluminoferrite.
pub const C4AF: PhaseId = 4;
/// Potassium sulfate.
pub const K2SO4: PhaseId = 5;
/// Sodium sulfate.
pub const NA2SO4: PhaseId = 6;
/// Gypsum (dihydrate).
pub const GYPSUM: PhaseId = 7;
/// Hemihydrate.
pub const HEMIHYD: PhaseId = 8;
/// Anhydrite.
pub const ANHYDRITE: PhaseId = 9;
/// Silica fume.
pub const SFUME: PhaseId = 10;
/// Inert filler.
pub const INERT: PhaseId = 11;
/// Slag.
pub const SLAG: PhaseId = 12;
/// Inert aggregate.
pub const INERTAGG: PhaseId = 13;
/// Fly ash.
pub const FLYASH: PhaseId = 18;
/// Calcium carbonate (limestone).
pub const CACO3: PhaseId = 33;
/// Free lime.
pub const FREELIME: PhaseId = 37;

/// One row of the phase table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseInfo {
    /// VCCTL 7.0 id.
    pub id: PhaseId,
    /// The name cempack uses on the command line and in summaries.
    pub key: &'static str,
    /// The name in VCCTL's `vcctl.h`.
    pub vcctl_name: &'static str,
    /// Density in g/cm^3 (used to turn mass ratios into volume fractions).
    pub density: f64,
    /// The CEMHYD3D 3.0 id, if that program knows the phase.
    pub cemhyd3d: Option<u8>,
}

/// The solid phases a fresh image can hold, plus pore.
pub const TABLE: &[PhaseInfo] = &[
    PhaseInfo {
        id: POROSITY,
        key: "pore",
        vcctl_name: "POROSITY",
        density: 1.0,
        cemhyd3d: Some(0),
    },
    PhaseInfo {
        id: C3S,
        key: "cement",
        vcctl_name: "C3S",
        density: 3.15,
        cemhyd3d: Some(1),
    },
    PhaseInfo {
        id: C2S,
        key: "c2s",
        vcctl_name: "C2S",
        density: 3.28,
        cemhyd3d: Some(2),
    },
    PhaseInfo {
        id: C3A,
        key: "c3a",
        vcctl_name: "C3A",
        density: 3.03,
        cemhyd3d: Some(3),
    },
    PhaseInfo {
        id: C4AF,
        key: "c4af",
        vcctl_name: "C4AF",
        density: 3.73,
        cemhyd3d: Some(4),
    },
    PhaseInfo {
        id: K2SO4,
        key: "k2so4",
        vcctl_name: "K2SO4",
        density: 2.66,
        cemhyd3d: None,
    },
    PhaseInfo {
        id: NA2SO4,
        key: "na2so4",
        vcctl_name: "NA2SO4",
        density: 2.68,
        cemhyd3d: None,
    },
    PhaseInfo {
        id: GYPSUM,
        key: "gypsum",
        vcctl_name: "GYPSUM",
        density: 2.32,
        cemhyd3d: Some(5),
    },
    PhaseInfo {
        id: HEMIHYD,
        key: "hemihydrate",
        vcctl_name: "HEMIHYD",
        density: 2.74,
        cemhyd3d: Some(6),
    },
    PhaseInfo {
        id: ANHYDRITE,
        key: "anhydrite",
        vcctl_name: "ANHYDRITE",
        density: 2.61,
        cemhyd3d: Some(7),
    },
    PhaseInfo {
        id: SFUME,
        key: "silica-fume",
        vcctl_name: "SFUME",
        density: 2.20,
        cemhyd3d: Some(8),
    },
    PhaseInfo {
        id: INERT,
        key: "inert",
        vcctl_name: "INERT",
        density: 2.65,
        cemhyd3d: Some(9),
    },
    PhaseInfo {
        id: SLAG,
        key: "slag",
        vcctl_name: "SLAG",
        density: 2.87,
        cemhyd3d: Some(10),
    },
    PhaseInfo {
        id: INERTAGG,
        key: "aggregate",
        vcctl_name: "INERTAGG",
        density: 2.65,
        cemhyd3d: Some(28),
    },
    PhaseInfo {
        id: FLYASH,
        key: "fly-ash",
        vcctl_name: "FLYASH",
        density: 2.77,
        cemhyd3d: Some(30),
    },
    PhaseInfo {
        id: CACO3,
        key: "caco3",
        vcctl_name: "CACO3",
        density: 2.71,
        cemhyd3d: Some(26),
    },
    PhaseInfo {
        id: FREELIME,
        key: "free-lime",
        vcctl_name: "FREELIME",
        density: 3.31,
        cemhyd3d: None,
    },
];

/// Look a phase up by its VCCTL id.
///
/// ```
/// assert_eq!(cempack::phase::info(7).unwrap().key, "gypsum");
/// assert!(cempack::phase::info(200).is_none());
/// ```
pub fn info(id: PhaseId) -> Option<&'static PhaseInfo> {
    TABLE.iter().find(|p| p.id == id)
}

/// Look a phase up by its key (`cement`, `gypsum`, ...), its VCCTL name or its id.
///
/// ```
/// assert_eq!(cempack::phase::by_name("GYPSUM").unwrap().id, 7);
/// assert_eq!(cempack::phase::by_name("fly-ash").unwrap().id, 18);
/// assert_eq!(cempack::phase::by_name("12").unwrap().key, "slag");
/// ```
pub fn by_name(name: &str) -> Option<&'static PhaseInfo> {
    if let Ok(id) = name.parse::<u8>() {
        return info(id);
    }
    let n = name.trim().to_ascii_lowercase().replace('_', "-");
    TABLE
        .iter()
        .find(|p| p.key == n || p.vcctl_name.eq_ignore_ascii_case(&n))
        .or(match n.as_str() {
            "c3s" | "opc" => info(C3S),
            "hemihydrate" | "hemihyd" => info(HEMIHYD),
            "silicafume" | "sfume" => info(SFUME),
            "flyash" => info(FLYASH),
            "limestone" | "calcite" => info(CACO3),
            "freelime" | "cao" => info(FREELIME),
            "filler" => info(INERT),
            _ => None,
        })
}

/// The CEMHYD3D 3.0 id of a VCCTL id, if CEMHYD3D 3.0 has the phase.
///
/// ```
/// assert_eq!(cempack::phase::to_cemhyd3d(7), Some(5));
/// assert_eq!(cempack::phase::to_cemhyd3d(5), None);
/// ```
pub fn to_cemhyd3d(id: PhaseId) -> Option<u8> {
    info(id).and_then(|p| p.cemhyd3d)
}

/// The VCCTL id of a CEMHYD3D 3.0 id (inverse of [`to_cemhyd3d`]).
///
/// ```
/// assert_eq!(cempack::phase::from_cemhyd3d(5), Some(7));
/// ```
pub fn from_cemhyd3d(id: u8) -> Option<PhaseId> {
    TABLE.iter().find(|p| p.cemhyd3d == Some(id)).map(|p| p.id)
}

/// Display name of an id: the VCCTL name when known, else `phase<id>`.
///
/// ```
/// assert_eq!(cempack::phase::name(0), "POROSITY");
/// assert_eq!(cempack::phase::name(99), "phase99");
/// ```
pub fn name(id: PhaseId) -> String {
    info(id)
        .map(|p| p.vcctl_name.to_string())
        .unwrap_or_else(|| format!("phase{id}"))
}
