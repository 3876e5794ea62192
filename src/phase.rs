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
        cemhyd3d: None,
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

/// The VCCTL 7.0 phases that have a native CEMHYD3D 3.0 id, as `(VCCTL id, CEMHYD3D id,
/// name)`: the two numberings of `vcctl.h` and CEMHYD3D 3.0 matched by phase
/// (`formats/phases.md`). The fresh phases of [`TABLE`] first, then the hydration
/// products a converted image may hold. Silica fume is CEMHYD3D's `POZZ`.
///
/// Every other VCCTL phase has no CEMHYD3D 3.0 id: K2SO4, NA2SO4, AMSIL, FAC3A, FLYASH,
/// BRUCITE, MS, FREELIME, OC3A and the diffusing species. (CEMHYD3D's own generator
/// writes fly ash as 30, but CEMHYD3D's ids 30 and up are diffusing species.)
///
/// ```
/// use cempack::phase::CEMHYD3D_IDS;
/// assert!(CEMHYD3D_IDS.iter().any(|&(v, c, _)| v == 7 && c == 5));
/// assert!(!CEMHYD3D_IDS.iter().any(|&(v, _, _)| v == cempack::phase::FLYASH));
/// ```
pub const CEMHYD3D_IDS: &[(PhaseId, u8, &str)] = &[
    (POROSITY, 0, "POROSITY"),
    (C3S, 1, "C3S"),
    (C2S, 2, "C2S"),
    (C3A, 3, "C3A"),
    (C4AF, 4, "C4AF"),
    (GYPSUM, 5, "GYPSUM"),
    (HEMIHYD, 6, "HEMIHYD"),
    (ANHYDRITE, 7, "ANHYDRITE"),
    (SFUME, 8, "SFUME"),
    (INERT, 9, "INERT"),
    (SLAG, 10, "SLAG"),
    (INERTAGG, 28, "INERTAGG"),
    (CACO3, 26, "CACO3"),
    (14, 11, "ASG"),
    (15, 12, "CAS2"),
    (19, 13, "CH"),
    (20, 14, "CSH"),
    (21, 15, "C3AH6"),
    (22, 16, "ETTR"),
    (23, 17, "ETTRC4AF"),
    (24, 18, "AFM"),
    (25, 19, "FH3"),
    (26, 20, "POZZCSH"),
    (27, 21, "SLAGCSH"),
    (28, 22, "CACL2"),
    (29, 23, "FRIEDEL"),
    (30, 24, "STRAT"),
    (31, 25, "GYPSUMS"),
    (32, 29, "ABSGYP"),
    (34, 27, "AFMC"),
];

/// The names of VCCTL 7.0 ids 0 to 38 as in `vcctl.h`.
const VCCTL_NAMES: [&str; 39] = [
    "POROSITY",
    "C3S",
    "C2S",
    "C3A",
    "C4AF",
    "K2SO4",
    "NA2SO4",
    "GYPSUM",
    "HEMIHYD",
    "ANHYDRITE",
    "SFUME",
    "INERT",
    "SLAG",
    "INERTAGG",
    "ASG",
    "CAS2",
    "AMSIL",
    "FAC3A",
    "FLYASH",
    "CH",
    "CSH",
    "C3AH6",
    "ETTR",
    "ETTRC4AF",
    "AFM",
    "FH3",
    "POZZCSH",
    "SLAGCSH",
    "CACL2",
    "FRIEDEL",
    "STRAT",
    "GYPSUMS",
    "ABSGYP",
    "CACO3",
    "AFMC",
    "BRUCITE",
    "MS",
    "FREELIME",
    "OC3A",
];

/// The CEMHYD3D 3.0 id of a VCCTL id, if CEMHYD3D 3.0 has a native id for the phase
/// ([`CEMHYD3D_IDS`]).
///
/// ```
/// assert_eq!(cempack::phase::to_cemhyd3d(7), Some(5));
/// assert_eq!(cempack::phase::to_cemhyd3d(5), None);
/// assert_eq!(cempack::phase::to_cemhyd3d(cempack::phase::FLYASH), None);
/// ```
pub fn to_cemhyd3d(id: PhaseId) -> Option<u8> {
    CEMHYD3D_IDS.iter().find(|p| p.0 == id).map(|p| p.1)
}

/// The VCCTL id of a CEMHYD3D 3.0 id (inverse of [`to_cemhyd3d`]).
///
/// ```
/// assert_eq!(cempack::phase::from_cemhyd3d(5), Some(7));
/// assert_eq!(cempack::phase::from_cemhyd3d(30), None);
/// ```
pub fn from_cemhyd3d(id: u8) -> Option<PhaseId> {
    CEMHYD3D_IDS.iter().find(|p| p.1 == id).map(|p| p.0)
}

/// The phases CEMHYD3D 3.0 accepts, for messages: the fresh phases by their `--phase`
/// keys, then the hydration products by their VCCTL names.
///
/// ```
/// let s = cempack::phase::cemhyd3d_accepted();
/// assert!(s.starts_with("pore, cement (C3S), c2s, c3a, c4af, gypsum"));
/// assert!(!s.contains("fly-ash"));
/// ```
pub fn cemhyd3d_accepted() -> String {
    let fresh: Vec<String> = TABLE
        .iter()
        .filter(|p| to_cemhyd3d(p.id).is_some())
        .map(|p| match p.id {
            C3S => "cement (C3S)".to_string(),
            _ => p.key.to_string(),
        })
        .collect();
    let products: Vec<&str> = CEMHYD3D_IDS
        .iter()
        .filter(|p| info(p.0).is_none())
        .map(|p| p.2)
        .collect();
    format!(
        "{} (and, in a converted image, the hydration products {})",
        fresh.join(", "),
        products.join(", ")
    )
}

/// Why a phase cannot be written in CEMHYD3D 3.0 form: names the phase (and the voxels
/// that hold it, when given) and says which phases CEMHYD3D 3.0 accepts. `None` when
/// the phase has a CEMHYD3D 3.0 id.
///
/// ```
/// use cempack::phase::{cemhyd3d_refusal, FLYASH};
/// let m = cemhyd3d_refusal(FLYASH, None).unwrap();
/// assert!(m.starts_with("fly-ash (FLYASH, VCCTL id 18) has no CEMHYD3D 3.0 id"));
/// let m = cemhyd3d_refusal(FLYASH, Some(12)).unwrap();
/// assert!(m.starts_with("fly-ash (FLYASH, VCCTL id 18; 12 voxels in the image) has no"));
/// assert!(cemhyd3d_refusal(7, None).is_none());
/// ```
pub fn cemhyd3d_refusal(id: PhaseId, voxels: Option<u64>) -> Option<String> {
    if to_cemhyd3d(id).is_some() {
        return None;
    }
    let vcctl = VCCTL_NAMES
        .get(id as usize)
        .map(|s| s.to_string())
        .unwrap_or_else(|| name(id));
    let count = voxels
        .map(|n| format!("; {n} voxels in the image"))
        .unwrap_or_default();
    let shown = match info(id) {
        Some(p) => format!("{} ({vcctl}, VCCTL id {id}{count})", p.key),
        None => format!("{vcctl} (VCCTL id {id}{count})"),
    };
    let why = if id == FLYASH {
        ": CEMHYD3D's generator writes fly ash as 30, but its ids 30 and up are diffusing \
         species, so its disrealnew would not read the voxels as fly ash"
    } else {
        ""
    };
    Some(format!(
        "{shown} has no CEMHYD3D 3.0 id{why}. CEMHYD3D 3.0 accepts {}; the VCCTL 7.0 form \
         (cempack's default output, for VCCTL's disrealnew) has an id for every phase cempack \
         writes",
        cemhyd3d_accepted()
    ))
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
