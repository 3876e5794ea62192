//! The phase colour table of every cempack picture (`formats/colours.md`).
//!
//! Fixed: the same phase always has the same colour, in every slice and legend.
//! Ids not in the table are drawn in [`UNKNOWN`] (magenta).

use crate::phase::PhaseId;

/// Colour of ids missing from [`TABLE`].
pub const UNKNOWN: [u8; 3] = [255, 0, 255];

/// `(VCCTL id, sRGB)` of every phase with a fixed colour.
pub const TABLE: &[(PhaseId, [u8; 3])] = &[
    (0, [24, 24, 32]),     // POROSITY: near black
    (1, [178, 86, 46]),    // C3S: brown
    (2, [66, 146, 222]),   // C2S: blue
    (3, [150, 150, 150]),  // C3A: grey
    (4, [238, 238, 238]),  // C4AF: white
    (5, [222, 88, 200]),   // K2SO4: pink
    (6, [140, 60, 200]),   // NA2SO4: purple
    (7, [242, 218, 56]),   // GYPSUM: yellow
    (8, [250, 156, 36]),   // HEMIHYD: orange
    (9, [196, 176, 100]),  // ANHYDRITE: khaki
    (10, [96, 204, 204]),  // SFUME: cyan
    (11, [112, 112, 56]),  // INERT: olive
    (12, [56, 160, 80]),   // SLAG: green
    (13, [124, 92, 70]),   // INERTAGG: dark brown
    (18, [232, 128, 128]), // FLYASH: salmon
    (33, [176, 230, 160]), // CACO3: pale green
    (37, [255, 250, 170]), // FREELIME: cream
];

/// The colour of a phase.
///
/// ```
/// assert_eq!(cempack::render::colours::colour(7), [242, 218, 56]);
/// assert_eq!(cempack::render::colours::colour(99), cempack::render::colours::UNKNOWN);
/// ```
pub fn colour(id: PhaseId) -> [u8; 3] {
    TABLE
        .iter()
        .find(|c| c.0 == id)
        .map(|c| c.1)
        .unwrap_or(UNKNOWN)
}

/// The table as Markdown rows (`| id | name | #rrggbb |`), as in `formats/colours.md`.
///
/// ```
/// let t = cempack::render::colours::markdown();
/// assert!(t.contains("| 1 | C3S | #b2562e |"));
/// ```
pub fn markdown() -> String {
    let mut s = String::from("| id | name | colour |\n|---|---|---|\n");
    for &(id, [r, g, b]) in TABLE {
        s.push_str(&format!(
            "| {id} | {} | #{r:02x}{g:02x}{b:02x} |\n",
            crate::phase::name(id)
        ));
    }
    s
}

/// Hex form `#rrggbb` of a phase's colour (for SVG).
///
/// ```
/// assert_eq!(cempack::render::colours::hex(0), "#181820");
/// ```
pub fn hex(id: PhaseId) -> String {
    let [r, g, b] = colour(id);
    format!("#{r:02x}{g:02x}{b:02x}")
}
