//! Clinker phases inside the cement grains, from measured volume fractions,
//! surface-area fractions and two-point correlation functions (VCCTL's `distrib3d`).
//!
//! Input: a [`PhaseImage`] whose cement is all phase 1 and a [`ClinkerData`] (a `.pfc`
//! file, `formats/pfc.md`, and correlation files, `formats/correlation.md`). The cement
//! voxels are split hierarchically, each split acting only on the voxels of its parent:
//!
//! | split | parent | measured side (file) | other side |
//! |---|---|---|---|
//! | `silicates` | all clinker | C3S + C2S (`.sil`) | C3A + C4AF + K2SO4 + Na2SO4 |
//! | `c3s` | C3S + C2S | C3S (`.c3s`) | C2S |
//! | `aluminates` (alkali sulfates only) | C3A + C4AF + K2SO4 + Na2SO4 | C3A + C4AF (`.alu`) | K2SO4 + Na2SO4 |
//! | `k2so4` (both alkalis only) | K2SO4 + Na2SO4 | K2SO4 (`.k2o`) or Na2SO4 (`.n2o`) | the other |
//! | `c3a` | C3A + C4AF | C3A (`.c3a`) or C4AF (`.c4f`) | the other |
//!
//! Each split:
//!
//! 1. **Field design.** The file gives `S(r)` of the measured side on a 2D section of
//!    the whole sample; its normalised form `f(r) = (S(r) - S0^2) / (S0 - S0^2)` is the
//!    target. With `phi_P` the parent's volume fraction in the box and `p` the target
//!    fraction of the measured side within the parent, a measured side made as
//!    `I_P * J` from an indicator `J` of fraction `p` independent of the parent has
//!    `S(r) = S_P(r) S_J(r)`, where `S_P` is the parent's two-point function, measured
//!    by FFT on the image itself. `J` is a level cut `{Z > t}` of a Gaussian field `Z`
//!    with correlation `rho(r) = exp(-(r / xi)^alpha)` (positive definite for
//!    `0 < alpha <= 2`), whose indicator covariance follows from `rho` by the exact
//!    level-cut integral. `(xi, alpha)` are fitted by least squares so that the
//!    predicted normalised `S(r)` matches `f(r)` for 1 <= r <= [`FIT_RANGE_UM`].
//!    So the target is met *together with* the particle structure the image already
//!    has, instead of being used as a filter kernel as VCCTL does.
//! 2. **Gaussian random field.** `Z` is white noise filtered by FFT over the periodic
//!    box with the square root of the spectrum of `rho` (rustfft; no 31^3 convolution).
//! 3. **Threshold.** Candidate voxels (the parent's, fines excepted) are ranked by `Z`
//!    (ties by voxel index) and the top ones become the measured side, as many as make
//!    the measured side's voxel count (fines included) `round(p * parent voxels)`.
//! 4. **Surface.** Boundary voxels are swapped by local curvature (see `swap.rs`)
//!    until the measured side's share of the parent's pore faces is within
//!    [`SURFACE_TOLERANCE`] of the `.pfc` ratio.
//! 5. **Second pass.** The normalised S(r) of the result is measured; if it misses the
//!    target by more than [`PASS_TOLERANCE`] for r <= [`ERROR_RANGE_UM`], the fit is
//!    redone against the target corrected by that residual (what fines, swaps and
//!    binning add) with the same noise, and the better of the two passes is kept.
//!
//! **Limits.** The parent structure bounds what any field can reach: with `J`
//! perfectly smooth the measured side's normalised S(1) is
//! `(S_P(1) - p phi_P^2) / (phi_P (1 - p phi_P))`. In RSA pastes with one-voxel fines
//! this is below the SEM value at r = 1 um for the silicates of cement140, so the
//! normalised error there stays near 0.08 while the raw S(r) is within 0.02 at w/c 0.40
//! (see `reports/clinker-bench.md`).
//!
//! **Fines.** When a particle image is given ([`distribute_with_particles`]), the
//! voxels of one-voxel particles are set aside first and given clinker phases in the
//! target volume proportions exactly (largest remainder, shuffled by the seed); the
//! splits then only act on the other voxels, with targets that count the fines. With
//! no particle image ([`distribute`]) every cement voxel is treated alike.
//!
//! Only phase ids change, and only from 1 to 1..=6: pore and every other phase stay.
//! The result depends on the seed only (one stream per split, the FFT on one thread),
//! not on the thread count. rustfft picks SIMD code paths by CPU, so two machines
//! with different instruction sets may round differently and, rarely, threshold one
//! voxel differently.

mod field;
mod files;
mod swap;

use crate::analysis::correlation::{
    autocorrelation, max_radius, radial_average_with, radial_bins, two_point, TwoPoint,
};
use crate::analysis::fft::Fft3;
use crate::analysis::surface::{phase_faces, pore_faces};
use crate::error::{Error, Result};
use crate::image::{ParticleImage, PhaseImage};
use crate::io::correlation::Correlation;
use crate::io::pfc::PhaseFractions;
use crate::phase::{self, PhaseId, C2S, C3A, C3S, C4AF, K2SO4, NA2SO4};
use crate::progress::Progress;
use serde::Serialize;
use std::path::Path;

pub use files::{default_output, distribute_file, summary_path, write_outputs};

/// Tolerance on each split's surface-area fraction (measured side's share of its
/// parent's pore faces).
pub const SURFACE_TOLERANCE: f64 = 0.002;

/// Distances up to which the S(r) error is reported as `max_error_10um`.
pub const ERROR_RANGE_UM: f64 = 10.0;

/// A split's first pass is kept without a second when its normalised S(r) is already
/// this close to the target for r <= [`ERROR_RANGE_UM`].
pub const PASS_TOLERANCE: f64 = 0.02;

/// Distances up to which the Gaussian field's correlation is fitted to the target.
pub const FIT_RANGE_UM: f64 = 20.0;

/// Peak memory of a distribution per voxel of the box, bytes: the FFT buffers, the
/// fields and the masks (`reports/clinker-bench.md`: 81 MB at 100^3, 634 MB at 200^3;
/// the same figure as `distribute --dry-run`'s, `crate::analysis::estimate`).
pub const BYTES_PER_VOXEL: f64 = 80.0;

/// Time of a distribution per voxel of the box on the 2-core reference machine, ns.
pub const NS_PER_VOXEL: f64 = 2000.0;

/// The clinker phases, in `.pfc` order.
pub const CLINKER: [PhaseId; 6] = [C3S, C2S, C3A, C4AF, K2SO4, NA2SO4];

/// The correlation-file extensions cempack reads, in split order.
pub const EXTENSIONS: [&str; 7] = ["sil", "c3s", "alu", "k2o", "n2o", "c3a", "c4f"];

/// What the distribution needs: phase fractions and correlation functions.
#[derive(Debug, Clone, PartialEq)]
pub struct ClinkerData {
    /// A name for summaries (the cement or the file root).
    pub name: String,
    /// Volume and surface-area fractions.
    pub fractions: PhaseFractions,
    /// Correlation functions by file extension (`sil`, `c3s`, ...).
    pub correlations: Vec<(String, Correlation)>,
    /// The cement whose correlation functions these are when they are not this
    /// cement's own (the built-in cement141 and cement152 borrow cement140's), else
    /// `None`.
    pub borrowed_from: Option<String>,
}

/// Names of the cements with built-in correlation files of their own (embedded from
/// `fixtures/`).
pub const BUILTIN: &[&str] = &["cement140"];

/// Names of the cements [`ClinkerData::builtin`] knows: their own `.pfc` fractions, and
/// for those not in [`BUILTIN`] cement140's correlation functions.
pub const BUILTIN_FRACTIONS: &[&str] = &["cement140", "cement141", "cement152"];

impl ClinkerData {
    /// Built-in data for a shared cement: its own `.pfc` volume and surface fractions
    /// and, for cement140, its own measured correlation functions. cement141 and
    /// cement152 have no measured correlation files in the shared data, so they borrow
    /// cement140's (`.sil`, `.c3s`, `.c3a`; cement152's alkali-sulfate splits `.alu`
    /// and `.k2o` take the shape of cement140's `.c3a`), recorded in
    /// [`borrowed_from`](Self::borrowed_from): the phase volumes and surface fractions
    /// are the cement's, the spatial scale of the phase domains is cement140's.
    ///
    /// ```
    /// let d = cempack::clinker::ClinkerData::builtin("cement140").unwrap();
    /// assert!(d.correlation("sil").is_some() && d.borrowed_from.is_none());
    /// let e = cempack::clinker::ClinkerData::builtin("cement152").unwrap();
    /// assert_eq!(e.borrowed_from.as_deref(), Some("cement140"));
    /// assert!(e.correlation("alu").is_some());
    /// let f = cempack::clinker::ClinkerData::builtin("cement999").unwrap_err();
    /// assert!(f.to_string().contains("--correlation"));
    /// ```
    pub fn builtin(name: &str) -> Result<Self> {
        const SIL: &str = include_str!("../../fixtures/cement140.sil");
        const C3S_: &str = include_str!("../../fixtures/cement140.c3s");
        const C3A_: &str = include_str!("../../fixtures/cement140.c3a");
        let (files, borrowed): (&[(&str, &str)], bool) = match name {
            "cement140" => (&[("sil", SIL), ("c3s", C3S_), ("c3a", C3A_)], false),
            "cement141" => (&[("sil", SIL), ("c3s", C3S_), ("c3a", C3A_)], true),
            "cement152" => (
                &[
                    ("sil", SIL),
                    ("c3s", C3S_),
                    ("alu", C3A_),
                    ("k2o", C3A_),
                    ("c3a", C3A_),
                ],
                true,
            ),
            _ => {
                return Err(Error::invalid(
                    "clinker",
                    format!(
                        "no built-in clinker data `{name}` (built in: {}); pass --pfc FILE \
                         --correlation ROOT",
                        BUILTIN_FRACTIONS.join(", ")
                    ),
                ));
            }
        };
        let fractions = crate::io::pfc::builtin(name).expect("built-in pfc parses");
        let correlations = files
            .iter()
            .map(|(e, t)| {
                let c = crate::io::correlation::read(t.as_bytes()).expect("built-in file parses");
                (e.to_string(), c)
            })
            .collect();
        let d = ClinkerData {
            name: name.to_string(),
            fractions,
            correlations,
            borrowed_from: borrowed.then(|| "cement140".to_string()),
        };
        d.check()?;
        Ok(d)
    }

    /// Read a `.pfc` file (or a built-in name) and every `ROOT.<ext>` correlation file
    /// that exists (`ext` in [`EXTENSIONS`]), then [`check`](Self::check) them.
    ///
    /// ```no_run
    /// let d = cempack::clinker::ClinkerData::from_files("c.pfc".as_ref(), "data/c".as_ref()).unwrap();
    /// ```
    pub fn from_files(pfc: &Path, root: &Path) -> Result<Self> {
        let fractions = match pfc.to_str().and_then(crate::io::pfc::builtin) {
            Some(f) if !pfc.exists() => f,
            _ => crate::io::pfc::read_file(pfc)?,
        };
        let mut correlations = Vec::new();
        for ext in EXTENSIONS {
            let mut name = root.as_os_str().to_owned();
            name.push(".");
            name.push(ext);
            let p = std::path::PathBuf::from(name);
            if p.exists() {
                correlations.push((ext.to_string(), crate::io::correlation::read_file(&p)?));
            }
        }
        let d = ClinkerData {
            name: root
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            fractions,
            correlations,
            borrowed_from: None,
        };
        d.check().map_err(|e| match e {
            Error::Invalid { field, message } => Error::invalid(
                field,
                format!("{message} (looked for {}.<ext>)", root.display()),
            ),
            other => other,
        })?;
        Ok(d)
    }

    /// The correlation function of one extension.
    ///
    /// ```
    /// let d = cempack::clinker::ClinkerData::builtin("cement140").unwrap();
    /// assert!((d.correlation("c3s").unwrap().s0() - 0.257695).abs() < 1e-9);
    /// assert!(d.correlation("alu").is_none());
    /// ```
    pub fn correlation(&self, ext: &str) -> Option<&Correlation> {
        self.correlations
            .iter()
            .find(|(e, _)| e == ext)
            .map(|(_, c)| c)
    }

    /// Check that every split the fractions need has its correlation file.
    ///
    /// ```
    /// let mut d = cempack::clinker::ClinkerData::builtin("cement140").unwrap();
    /// d.correlations.retain(|(e, _)| e != "c3a");
    /// assert!(d.check().unwrap_err().to_string().contains(".c3a or .c4f"));
    /// ```
    pub fn check(&self) -> Result<()> {
        for s in self.splits() {
            if s.trivial {
                continue;
            }
            if s.correlation.is_none() {
                let files = s
                    .files
                    .iter()
                    .map(|f| format!(".{}", f.0))
                    .collect::<Vec<_>>()
                    .join(" or ");
                return Err(Error::invalid(
                    "correlation",
                    format!("the `{}` split needs a {files} file", s.name),
                ));
            }
        }
        Ok(())
    }

    fn splits(&self) -> Vec<Split<'_>> {
        let f = &self.fractions;
        let vol = |ps: &[PhaseId]| -> f64 { ps.iter().map(|&p| f.volume(p)).sum() };
        let mut out = Vec::new();
        let all = &CLINKER[..];
        let alu_all = &[C3A, C4AF, K2SO4, NA2SO4][..];
        let mut add = |name: &'static str,
                       parent: &'static [PhaseId],
                       files: &'static [(&'static str, bool)],
                       a: &'static [PhaseId],
                       b: &'static [PhaseId]| {
            let pv = vol(parent);
            let trivial = pv <= 0.0 || vol(a) <= 0.0 || vol(b) <= 0.0;
            let mut chosen = None;
            for &(ext, a_measured) in files {
                if let Some(c) = self.correlation(ext) {
                    chosen = Some((ext, a_measured, c));
                    break;
                }
            }
            let (ext, a_measured, correlation) = match chosen {
                Some((e, am, c)) => (e, am, Some(c)),
                None => (files[0].0, files[0].1, None),
            };
            let (measured, other) = if a_measured { (a, b) } else { (b, a) };
            out.push(Split {
                name,
                files,
                ext,
                parent,
                measured,
                other,
                correlation,
                trivial,
                volume: if pv > 0.0 { vol(measured) / pv } else { 0.0 },
                surface: {
                    let ps: f64 = parent.iter().map(|&p| f.surface(p)).sum();
                    let ms: f64 = measured.iter().map(|&p| f.surface(p)).sum();
                    if ps > 0.0 {
                        ms / ps
                    } else {
                        0.0
                    }
                },
            });
        };
        add(
            "silicates",
            all,
            &[("sil", true)],
            &[C3S, C2S],
            &[C3A, C4AF, K2SO4, NA2SO4],
        );
        add("c3s", &[C3S, C2S], &[("c3s", true)], &[C3S], &[C2S]);
        if f.has_alkali_sulfates() {
            add(
                "aluminates",
                alu_all,
                &[("alu", true)],
                &[C3A, C4AF],
                &[K2SO4, NA2SO4],
            );
            add(
                "k2so4",
                &[K2SO4, NA2SO4],
                &[("k2o", true), ("n2o", false)],
                &[K2SO4],
                &[NA2SO4],
            );
        }
        add(
            "c3a",
            &[C3A, C4AF],
            &[("c3a", true), ("c4f", false)],
            &[C3A],
            &[C4AF],
        );
        out
    }
}

struct Split<'a> {
    name: &'static str,
    files: &'static [(&'static str, bool)],
    ext: &'static str,
    parent: &'static [PhaseId],
    measured: &'static [PhaseId],
    other: &'static [PhaseId],
    correlation: Option<&'a Correlation>,
    /// One side is empty: no field needed.
    trivial: bool,
    /// Target volume fraction of the measured side within the parent.
    volume: f64,
    /// Target surface fraction of the measured side within the parent.
    surface: f64,
}

fn mask(ps: &[PhaseId]) -> [bool; 256] {
    let mut m = [false; 256];
    for &p in ps {
        m[p as usize] = true;
    }
    m
}

/// Per-phase result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PhaseReport {
    /// VCCTL phase id.
    pub id: PhaseId,
    /// VCCTL name.
    pub phase: String,
    /// Voxels of the phase.
    pub voxels: u64,
    /// `.pfc` volume fraction (of clinker).
    pub target_volume: f64,
    /// Achieved volume fraction of clinker.
    pub volume: f64,
    /// `.pfc` surface-area fraction (of the clinker's pore faces).
    pub target_surface: f64,
    /// Achieved surface-area fraction.
    pub surface: f64,
}

/// Per-split result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SplitReport {
    /// Split name (`silicates`, `c3s`, `aluminates`, `k2so4`, `c3a`).
    pub name: String,
    /// Correlation file extension used (`none` for a split with an empty side).
    pub file: String,
    /// Phases of the measured side.
    pub measured: Vec<String>,
    /// Voxels the field was thresholded on (parent voxels, fines excepted).
    pub candidates: u64,
    /// Target fraction of the measured side within the parent.
    pub target_volume: f64,
    /// Achieved fraction.
    pub volume: f64,
    /// Target share of the parent's pore faces.
    pub target_surface: f64,
    /// Achieved share.
    pub surface: f64,
    /// Whether the surface target was met within [`SURFACE_TOLERANCE`].
    pub surface_met: bool,
    /// Voxel pairs swapped to meet it.
    pub swaps: u64,
    /// Field passes run (1, or 2 when the first missed [`PASS_TOLERANCE`]).
    pub passes: u32,
    /// The pass whose result was kept (1 or 2).
    pub kept_pass: u32,
    /// Correlation length (um) of the fitted Gaussian field, `rho(r) = exp(-(r/xi)^alpha)`.
    pub field_length_um: f64,
    /// Exponent `alpha` of the fitted Gaussian field's correlation.
    pub field_exponent: f64,
    /// Distances (um) of the S(r) comparison.
    pub r_um: Vec<f64>,
    /// Target normalised S(r) (from the file).
    pub target_s: Vec<f64>,
    /// Normalised S(r) of the measured side in the result (whole box).
    pub measured_s: Vec<f64>,
    /// Largest |measured - target| for r <= [`ERROR_RANGE_UM`].
    pub max_error_10um: f64,
    /// Root-mean-square difference over all compared distances.
    pub rms_error: f64,
    /// Target S(r) as in the file (not normalised).
    pub target_raw_s: Vec<f64>,
    /// S(r) of the measured side in the result (not normalised).
    pub measured_raw_s: Vec<f64>,
    /// Largest |measured - target| of the raw S(r) for r <= [`ERROR_RANGE_UM`].
    pub max_raw_error_10um: f64,
}

/// What [`distribute`] did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClinkerReport {
    /// The data's name.
    pub cement: String,
    /// The seed.
    pub seed: u64,
    /// Clinker voxels (all phase-1 voxels of the input).
    pub clinker_voxels: u64,
    /// Of which one-voxel fines handled apart.
    pub fine_voxels: u64,
    /// Per clinker phase, in `.pfc` order.
    pub phases: Vec<PhaseReport>,
    /// Per split, in the order run.
    pub splits: Vec<SplitReport>,
    /// The cement whose correlation functions were used when not this cement's own
    /// ([`ClinkerData::borrowed_from`]); absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub correlations_borrowed_from: Option<String>,
}

/// Distribute the clinker phases over every phase-1 voxel of `img`, all cement voxels
/// treated alike (see the module doc).
///
/// ```
/// use cempack::{Lattice, PhaseImage, clinker::{distribute, ClinkerData}, progress::Silent};
/// let mut img = PhaseImage::pore(Lattice::periodic([24, 24, 24], 1.0));
/// for (i, v) in img.voxels.iter_mut().enumerate() {
///     let [x, y, z] = [i / 576, (i / 24) % 24, i % 24];
///     if (x / 6 + y / 6 + z / 6) % 2 == 0 { *v = 1; }
/// }
/// let data = ClinkerData::builtin("cement140").unwrap();
/// let r = distribute(&mut img, &data, 7, &Silent).unwrap();
/// assert!((r.phases[0].volume - 0.6865).abs() < 0.001);
/// assert_eq!(img.counts()[0], 24 * 24 * 24 / 2);
/// ```
pub fn distribute(
    img: &mut PhaseImage,
    data: &ClinkerData,
    seed: u64,
    progress: &dyn Progress,
) -> Result<ClinkerReport> {
    run(img, None, data, seed, progress)
}

/// Like [`distribute`], with the particle image: the voxels of one-voxel particles
/// (fines) get clinker phases in the exact target proportions, apart from the fields.
///
/// ```
/// use cempack::{Lattice, PhaseImage, ParticleImage, clinker::*, progress::Silent};
/// let l = Lattice::periodic([16, 16, 16], 1.0);
/// let mut img = PhaseImage::pore(l);
/// let mut p = ParticleImage::empty(l);
/// for i in 0..2048 { img.voxels[i] = 1; p.ids[i] = 2; }
/// for k in 0..100 { img.voxels[2048 + 20 * k] = 1; p.ids[2048 + 20 * k] = 3 + k as u32; }
/// let r = distribute_with_particles(&mut img, &p, &ClinkerData::builtin("cement140").unwrap(), 1, &Silent).unwrap();
/// assert_eq!(r.fine_voxels, 100);
/// ```
pub fn distribute_with_particles(
    img: &mut PhaseImage,
    particles: &ParticleImage,
    data: &ClinkerData,
    seed: u64,
    progress: &dyn Progress,
) -> Result<ClinkerReport> {
    if particles.lattice.dims != img.lattice.dims {
        return Err(Error::invalid(
            "particle image",
            "its size differs from the phase image's",
        ));
    }
    let max = particles.max_id() as usize;
    let mut size = vec![0u32; max + 1];
    for &id in &particles.ids {
        size[id as usize] = size[id as usize].saturating_add(1);
    }
    let fines: Vec<bool> = particles
        .ids
        .iter()
        .zip(&img.voxels)
        .map(|(&id, &v)| id != 0 && size[id as usize] == 1 && v == C3S)
        .collect();
    run(img, Some(fines), data, seed, progress)
}

fn run(
    img: &mut PhaseImage,
    fines: Option<Vec<bool>>,
    data: &ClinkerData,
    seed: u64,
    progress: &dyn Progress,
) -> Result<ClinkerReport> {
    data.check()?;
    let counts = img.counts();
    for p in [C2S, C3A, C4AF, K2SO4, NA2SO4] {
        if counts[p as usize] > 0 {
            return Err(Error::invalid(
                "image",
                format!(
                    "it already holds {} {} voxels; distribute expects all cement as phase 1",
                    counts[p as usize],
                    phase::name(p)
                ),
            ));
        }
    }
    let clinker = counts[C3S as usize];
    if clinker == 0 {
        return Err(Error::invalid(
            "image",
            "it holds no cement (phase 1) voxel",
        ));
    }
    let n = img.voxels.len();
    let fines = fines.unwrap_or_else(|| vec![false; n]);
    let fine_idx: Vec<usize> = (0..n).filter(|&i| fines[i]).collect();
    assign_fines(img, &fine_idx, &data.fractions, seed);

    let dims = img.lattice.dims;
    let fft = Fft3::new(dims);
    let bins = radial_bins(dims);
    let splits = data.splits();
    let mut pf_all: Vec<u8> = vec![0; n];
    for (i, v) in pf_all.iter_mut().enumerate() {
        if img.voxels[i] != 0 {
            *v = pore_faces(img, i);
        }
    }
    let mut reports = Vec::new();
    for (k, s) in splits.iter().enumerate() {
        progress.update("clinker", k as u64, splits.len() as u64, s.name);
        let r = run_split(img, &fines, &pf_all, s, &fft, &bins, seed)?;
        reports.push(r);
    }
    progress.update("clinker", splits.len() as u64, splits.len() as u64, "done");

    // Measure.
    let counts = img.counts();
    let faces = phase_faces(img);
    let total_faces: u64 = CLINKER.iter().map(|&p| faces[p as usize]).sum();
    let phases = data
        .fractions
        .rows
        .iter()
        .map(|&(p, v, s)| PhaseReport {
            id: p,
            phase: phase::name(p),
            voxels: counts[p as usize],
            target_volume: v,
            volume: counts[p as usize] as f64 / clinker as f64,
            target_surface: s,
            surface: if total_faces > 0 {
                faces[p as usize] as f64 / total_faces as f64
            } else {
                0.0
            },
        })
        .collect();
    for (s, rep) in splits.iter().zip(reports.iter_mut()) {
        let Some(c) = s.correlation.filter(|_| !s.trivial) else {
            continue;
        };
        let res = img.lattice.resolution_um;
        let r_max = ((c.max_r_um() / res).floor() as usize).min(max_radius(dims));
        let t = if rep.measured_raw_s.len() > r_max {
            TwoPoint {
                r_um: (0..=r_max).map(|k| k as f64 * res).collect(),
                s: rep.measured_raw_s[..=r_max].to_vec(),
            }
        } else {
            two_point(img, s.measured, r_max)
        };
        let meas = t.normalised();
        let target: Vec<f64> = t.r_um.iter().map(|&r| c.normalised(r)).collect();
        let mut max10: f64 = 0.0;
        let mut ss = 0.0;
        for ((&r, &m), &g) in t.r_um.iter().zip(&meas).zip(&target) {
            let e = (m - g).abs();
            if r <= ERROR_RANGE_UM + 1e-9 {
                max10 = max10.max(e);
            }
            ss += e * e;
        }
        rep.rms_error = (ss / meas.len().max(1) as f64).sqrt();
        let raw: Vec<f64> = t
            .r_um
            .iter()
            .map(|&r| c.interpolate(r).unwrap_or(0.0))
            .collect();
        rep.max_raw_error_10um = t
            .r_um
            .iter()
            .zip(t.s.iter().zip(&raw))
            .filter(|(&r, _)| r <= ERROR_RANGE_UM + 1e-9)
            .map(|(_, (m, g))| (m - g).abs())
            .fold(0.0, f64::max);
        rep.target_raw_s = raw;
        rep.measured_raw_s = t.s.clone();
        rep.max_error_10um = max10;
        rep.r_um = t.r_um;
        rep.target_s = target;
        rep.measured_s = meas;
    }
    Ok(ClinkerReport {
        cement: data.name.clone(),
        seed,
        clinker_voxels: clinker,
        fine_voxels: fine_idx.len() as u64,
        phases,
        splits: reports,
        correlations_borrowed_from: data.borrowed_from.clone(),
    })
}

/// Give the fines their final phases: counts by largest remainder of the volume
/// fractions, voxels shuffled by the seed.
fn assign_fines(img: &mut PhaseImage, idx: &[usize], f: &PhaseFractions, seed: u64) {
    if idx.is_empty() {
        return;
    }
    let n = idx.len();
    let total: f64 = f.rows.iter().map(|r| r.1).sum();
    let exact: Vec<f64> = f.rows.iter().map(|r| r.1 / total * n as f64).collect();
    let mut cnt: Vec<usize> = exact.iter().map(|e| e.floor() as usize).collect();
    let mut left = n - cnt.iter().sum::<usize>();
    let mut order: Vec<usize> = (0..cnt.len()).collect();
    order.sort_by(|&a, &b| {
        let ra = exact[a] - exact[a].floor();
        let rb = exact[b] - exact[b].floor();
        rb.total_cmp(&ra).then(a.cmp(&b))
    });
    for &k in &order {
        if left == 0 {
            break;
        }
        cnt[k] += 1;
        left -= 1;
    }
    let mut shuffled = idx.to_vec();
    let mut rng = crate::rng::stream(seed, "clinker/fines");
    for i in (1..n).rev() {
        let j = rand::Rng::random_range(&mut rng, 0..=i);
        shuffled.swap(i, j);
    }
    let mut pos = 0;
    for (k, &c) in cnt.iter().enumerate() {
        for &i in &shuffled[pos..pos + c] {
            img.voxels[i] = f.rows[k].0;
        }
        pos += c;
    }
}

fn run_split(
    img: &mut PhaseImage,
    fines: &[bool],
    pf_all: &[u8],
    s: &Split,
    fft: &Fft3,
    bins: &[u32],
    seed: u64,
) -> Result<SplitReport> {
    let parent = mask(s.parent);
    let measured = mask(s.measured);
    let parent_rep = s.parent[0];
    let (m_rep, o_rep) = (s.measured[0], s.other[0]);
    let n = img.voxels.len();
    let candidates: Vec<usize> = (0..n)
        .filter(|&i| !fines[i] && img.voxels[i] == parent_rep)
        .collect();
    let parent_total = img.voxels.iter().filter(|&&v| parent[v as usize]).count();
    let fines_m = (0..n)
        .filter(|&i| fines[i] && measured[img.voxels[i] as usize])
        .count();
    let target_m = (s.volume * parent_total as f64).round() as usize;
    let n_m = target_m.saturating_sub(fines_m).min(candidates.len());
    let mut report = SplitReport {
        name: s.name.to_string(),
        file: if s.trivial {
            "none".into()
        } else {
            s.ext.into()
        },
        measured: s.measured.iter().map(|&p| phase::name(p)).collect(),
        candidates: candidates.len() as u64,
        target_volume: s.volume,
        volume: 0.0,
        target_surface: s.surface,
        surface: 0.0,
        surface_met: true,
        swaps: 0,
        passes: 0,
        kept_pass: 0,
        field_length_um: 0.0,
        field_exponent: 0.0,
        r_um: vec![],
        target_s: vec![],
        measured_s: vec![],
        max_error_10um: 0.0,
        rms_error: 0.0,
        target_raw_s: vec![],
        measured_raw_s: vec![],
        max_raw_error_10um: 0.0,
    };
    if candidates.is_empty() {
        return Ok(report);
    }
    let dims = img.lattice.dims;
    let res = img.lattice.resolution_um;
    let mut fm0 = 0u64;
    let mut fp = 0u64;
    for (i, &v) in img.voxels.iter().enumerate() {
        if parent[v as usize] {
            fp += pf_all[i] as u64;
            if measured[v as usize] && fines[i] {
                fm0 += pf_all[i] as u64;
            }
        }
    }
    let cand_pf: Vec<u8> = candidates.iter().map(|&i| pf_all[i]).collect();
    // Threshold in `order` (first n_m measured), then swap for the surface target.
    let place = |img: &mut PhaseImage, order: &[usize]| -> swap::SwapOutcome {
        let mut fm = fm0;
        for (k, &i) in order.iter().enumerate() {
            if k < n_m {
                img.voxels[i] = m_rep;
                fm += pf_all[i] as u64;
            } else {
                img.voxels[i] = o_rep;
            }
        }
        if s.trivial {
            return swap::SwapOutcome {
                swaps: 0,
                achieved: if fp > 0 { fm as f64 / fp as f64 } else { 0.0 },
                met: true,
            };
        }
        swap::adjust(
            img,
            &swap::SwapJob {
                candidates: &candidates,
                pore_faces: &cand_pf,
                measured: &measured,
                parent: &parent,
                measured_rep: m_rep,
                other_rep: o_rep,
                measured_faces: fm,
                parent_faces: fp,
                target: s.surface,
                tolerance: SURFACE_TOLERANCE,
            },
        )
    };
    let outcome = match (s.trivial, s.correlation) {
        (false, Some(c)) => {
            // Parent two-point function on this image.
            let ind: Vec<f64> = img
                .voxels
                .iter()
                .map(|&v| if parent[v as usize] { 1.0 } else { 0.0 })
                .collect();
            let rmax = max_radius(dims);
            let sp = radial_average_with(bins, &autocorrelation(fft, &ind), rmax);
            drop(ind);
            let p = s.volume.clamp(1e-6, 1.0 - 1e-6);
            let lc = field::LevelCut::new(p);
            let target: Vec<f64> = (0..=rmax).map(|k| c.normalised(k as f64 * res)).collect();
            let r_fit = ((c.max_r_um() / res)
                .min(FIT_RANGE_UM / res)
                .min(rmax as f64) as usize)
                .max(2)
                .min(rmax);
            let mut rng = crate::rng::stream(seed, &format!("clinker/{}", s.name));
            let noise = field::noise_spectrum(fft, &mut rng);
            let r_err = ((ERROR_RANGE_UM / res) as usize).min(rmax);
            // Later splits only subdivide this split's sides, so the kept pass's S(r) of
            // the measured side is final: it goes to the report as is.
            let r_cmp = ((c.max_r_um() / res).floor() as usize)
                .min(rmax)
                .max(r_fit)
                .max(r_err);
            // Pass 1 fits the model; pass 2 refits to the target corrected by pass 1's
            // residual (fines, swaps and binning the model does not see). Keep the better.
            let mut aim = target.clone();
            let mut best: Option<Pass> = None;
            for pass in 1..=2u32 {
                report.passes = pass;
                let (xi, alpha) = fit_field(&lc, &sp, &aim, p, r_fit);
                let z = field::filtered(fft, dims, |d| (-(d / xi).powf(alpha)).exp(), &noise);
                let mut ord = candidates.clone();
                // A total order (ties by index): the same for any thread count.
                // On the pool's threads inside one (`generate --threads N`), else here.
                let by_z = |a: &usize, b: &usize| z[*b].total_cmp(&z[*a]).then(a.cmp(b));
                if rayon::current_thread_index().is_some() {
                    use rayon::slice::ParallelSliceMut as _;
                    ord.par_sort_unstable_by(by_z);
                } else {
                    ord.sort_unstable_by(by_z);
                }
                drop(z);
                let out = place(img, &ord);
                let m_ind: Vec<f64> = img
                    .voxels
                    .iter()
                    .map(|&v| if measured[v as usize] { 1.0 } else { 0.0 })
                    .collect();
                let sm = radial_average_with(bins, &autocorrelation(fft, &m_ind), r_cmp);
                let phi = sm[0];
                let f: Vec<f64> = sm
                    .iter()
                    .map(|x| (x - phi * phi) / (phi - phi * phi))
                    .collect();
                let err = (1..=r_err)
                    .map(|k| (f[k] - target[k]).abs())
                    .fold(0.0, f64::max);
                if best.as_ref().is_none_or(|b| err < b.error) {
                    let state: Vec<u8> = candidates.iter().map(|&i| img.voxels[i]).collect();
                    best = Some(Pass {
                        error: err,
                        state,
                        outcome: out,
                        xi,
                        alpha,
                        s: sm.clone(),
                    });
                    report.kept_pass = pass;
                }
                if err <= PASS_TOLERANCE {
                    break;
                }
                for k in 1..=r_fit {
                    aim[k] += target[k] - f[k];
                }
            }
            let Pass {
                state,
                outcome: out,
                xi,
                alpha,
                s: sm,
                ..
            } = best.expect("two passes ran");
            report.measured_raw_s = sm;
            for (&i, &v) in candidates.iter().zip(&state) {
                img.voxels[i] = v;
            }
            report.field_length_um = xi * res;
            report.field_exponent = alpha;
            out
        }
        _ => place(img, &candidates),
    };
    let m_count = img.voxels.iter().filter(|&&v| measured[v as usize]).count();
    report.volume = m_count as f64 / parent_total.max(1) as f64;
    report.surface = outcome.achieved;
    report.surface_met = outcome.met;
    report.swaps = outcome.swaps as u64;
    Ok(report)
}

/// One field pass of a split: its S(r) error, the candidates' phases, the swap outcome,
/// the fitted field and the measured side's radial S(r).
struct Pass {
    error: f64,
    state: Vec<u8>,
    outcome: swap::SwapOutcome,
    xi: f64,
    alpha: f64,
    s: Vec<f64>,
}

/// Predicted normalised S(r) of the measured side for a field `exp(-(r/xi)^alpha)`.
fn predict(lc: &field::LevelCut, sp: &[f64], p: f64, xi: f64, alpha: f64, k: usize) -> f64 {
    let phi = p * sp[0];
    let rho = (-(k as f64 / xi).powf(alpha)).exp();
    let sj = p * p + lc.g_of(rho) * (p - p * p);
    (sp[k] * sj - phi * phi) / (phi - phi * phi)
}

/// Least-squares fit of `(xi, alpha)` over r = 1..=r_fit voxels: a coarse grid
/// (xi log-spaced in [0.3, 80] voxels, alpha in [0.5, 2]) refined once around its best.
fn fit_field(lc: &field::LevelCut, sp: &[f64], target: &[f64], p: f64, r_fit: usize) -> (f64, f64) {
    let cost = |xi: f64, alpha: f64| -> f64 {
        (1..=r_fit)
            .map(|k| {
                let e = predict(lc, sp, p, xi, alpha, k) - target[k];
                e * e
            })
            .sum()
    };
    let mut best = (f64::INFINITY, 1.0, 1.0);
    let (lo, hi) = (0.3f64.ln(), 80f64.ln());
    for i in 0..=80 {
        let xi = (lo + (hi - lo) * i as f64 / 80.0).exp();
        for j in 0..=15 {
            let alpha = 0.5 + 0.1 * j as f64;
            let c = cost(xi, alpha);
            if c < best.0 {
                best = (c, xi, alpha);
            }
        }
    }
    let (_, xi0, a0) = best;
    let step = ((hi - lo) / 80.0).exp();
    for i in 0..=20 {
        let xi = xi0 * step.powf(-1.0 + i as f64 / 10.0);
        for j in 0..=20 {
            let alpha = (a0 - 0.1 + 0.01 * j as f64).clamp(0.3, 2.0);
            let c = cost(xi, alpha);
            if c < best.0 {
                best = (c, xi, alpha);
            }
        }
    }
    (best.1, best.2)
}
