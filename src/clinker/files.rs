//! Clinker phases for an image on disk (`cempack distribute`): the data from a built-in
//! name or `.pfc` and correlation files, the distributed image, and the JSON summary
//! (`formats/clinker-summary.md`) and S(r) plots beside it.

use super::{ClinkerData, ClinkerReport, ERROR_RANGE_UM, SURFACE_TOLERANCE};
use crate::error::{Error, Result};
use crate::io::{atomic, vcctl};
use crate::progress::Progress;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

impl ClinkerData {
    /// The data of a built-in `name` (which wins), or of a `.pfc` file (or built-in name)
    /// with the correlation files at `root`; `None` when neither is given in full.
    ///
    /// ```
    /// use cempack::clinker::ClinkerData;
    /// assert!(ClinkerData::select(Some("cement140"), None, None).unwrap().is_some());
    /// assert!(ClinkerData::select(None, None, None).unwrap().is_none());
    /// ```
    pub fn select(
        name: Option<&str>,
        pfc: Option<&Path>,
        root: Option<&Path>,
    ) -> Result<Option<ClinkerData>> {
        match (name, pfc, root) {
            (Some(n), _, _) => ClinkerData::builtin(n).map(Some),
            (None, Some(p), Some(r)) => ClinkerData::from_files(p, r).map(Some),
            _ => Ok(None),
        }
    }
}

/// `path` with its extension replaced by `suffix` (`a/b.img`, `-x.img` -> `a/b-x.img`).
fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!("{stem}{suffix}"))
}

/// The summary written beside a distribution's output `out`: `<stem>.clinker.json`.
///
/// ```
/// let p = cempack::clinker::summary_path("out/a-clinker.img".as_ref());
/// assert_eq!(p, std::path::PathBuf::from("out/a-clinker.clinker.json"));
/// ```
pub fn summary_path(out: &Path) -> PathBuf {
    with_suffix(out, ".clinker.json")
}

/// The default output of a distribution: `image` with `-clinker` before `.img`.
///
/// ```
/// let out = cempack::clinker::default_output("run/m.img".as_ref());
/// assert_eq!(out, std::path::Path::new("run/m-clinker.img"));
/// ```
pub fn default_output(image: &Path) -> PathBuf {
    with_suffix(image, "-clinker.img")
}

/// Distribute the clinker phases over the cement of the image at `image` (with the
/// particle image `pimg`: the one-voxel particles in exact proportions) and write the
/// result to `out` (atomically; its folder must exist).
pub fn distribute_file(
    image: &Path,
    pimg: Option<&Path>,
    data: &ClinkerData,
    seed: u64,
    out: &Path,
    progress: &dyn Progress,
) -> Result<ClinkerReport> {
    let (_, mut img) = vcctl::read_img_file(image, None)?;
    let report = match pimg {
        Some(p) => {
            let (_, pimg) = vcctl::read_pimg_file(p, None)?;
            vcctl::check_pair(p, &img.lattice, &pimg.lattice)?;
            super::distribute_with_particles(&mut img, &pimg, data, seed, progress)?
        }
        None => super::distribute(&mut img, data, seed, progress)?,
    };
    atomic::write_file(out, |w| {
        vcctl::write_img(w, &img, vcctl::WriteOptions::default())
    })?;
    Ok(report)
}

/// The JSON summary of a distribution.
#[derive(serde::Serialize)]
struct Summary<'a> {
    cempack: &'a str,
    input: String,
    output: String,
    pimg: Option<String>,
    surface_tolerance: f64,
    error_range_um: f64,
    clinker: &'a ClinkerReport,
}

/// Write `<stem>.clinker.json` and, with `plots`, one S(r) SVG per split,
/// `<stem>-sr-<split>.svg`, next to `out`; returns the files written.
pub fn write_outputs(
    out: &Path,
    input: &Path,
    pimg: Option<&Path>,
    report: &ClinkerReport,
    plots: bool,
) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let json = summary_path(out);
    let summary = Summary {
        cempack: crate::VERSION,
        input: input.display().to_string(),
        output: out.display().to_string(),
        pimg: pimg.map(|p| p.display().to_string()),
        surface_tolerance: SURFACE_TOLERANCE,
        error_range_um: ERROR_RANGE_UM,
        clinker: report,
    };
    atomic::write_file(&json, |w| {
        serde_json::to_writer_pretty(&mut *w, &summary)
            .map_err(|e| Error::invalid("summary", e.to_string()))?;
        use std::io::Write;
        writeln!(w)?;
        Ok(())
    })?;
    written.push(json);
    if plots {
        for s in report.splits.iter().filter(|s| !s.r_um.is_empty()) {
            let p = with_suffix(out, &format!("-sr-{}.svg", s.name));
            let svg =
                crate::render::svg::correlation_plot(&s.name, &s.r_um, &s.target_s, &s.measured_s);
            crate::render::write_svg(&p, &svg)?;
            written.push(p);
        }
    }
    Ok(written)
}

impl ClinkerReport {
    /// One line per phase (volume and surface fractions against their targets) and per
    /// split (the S(r) error), as `cempack distribute` prints them.
    pub fn to_text(&self) -> String {
        let mut t = String::new();
        for p in &self.phases {
            let _ = writeln!(
                t,
                "{:>7}: volume {:.4} (target {:.4}), surface {:.4} (target {:.4})",
                p.phase, p.volume, p.target_volume, p.surface, p.target_surface
            );
        }
        for s in &self.splits {
            let _ = writeln!(
                t,
                "{:>10}: S(r) max error r<=10um {:.4} normalised, {:.4} raw",
                s.name, s.max_error_10um, s.max_raw_error_10um
            );
        }
        t
    }
}
