//! An `.img`/`.pimg` pair from one numbering to the other (`cempack convert --to
//! cemhyd3d|vcctl`): VCCTL 7.0 form to the headerless CEMHYD3D 3.0 form (its phase ids,
//! one-voxel fines 0, particles from 100) and back. Specification:
//! `formats/vcctl-img.md` ("Converting between the two forms").

use crate::error::{Error, Result};
use crate::image::{ParticleImage, PhaseImage};
use crate::io::vcctl::{self, HeaderKind, IdScheme, VoxelOrder, WriteOptions};
use std::path::{Path, PathBuf};

/// A conversion of an `.img`/`.pimg` pair between the VCCTL 7.0 and CEMHYD3D 3.0 forms.
#[derive(Debug, Clone)]
pub struct IdConversion {
    /// The phase image read.
    pub input: PathBuf,
    /// Its particle image (default: `input` with the extension `.pimg`).
    pub pimg: Option<PathBuf>,
    /// The phase image written; must end in `.img`. Its particle image goes beside it
    /// with the extension `.pimg`.
    pub output: PathBuf,
    /// The form written: [`IdScheme::Cemhyd3d`] from a VCCTL image (any header but
    /// THAMES's; not headerless), [`IdScheme::Vcctl`] from a headerless CEMHYD3D 3.0
    /// image.
    pub to: IdScheme,
    /// Voxel order of the input when its header does not tell (default: the header's;
    /// z fastest for a headerless CEMHYD3D input, the order its hydration program reads
    /// and cempack writes).
    pub order: Option<VoxelOrder>,
    /// Micrometres per voxel written in the VCCTL header (`to` = vcctl only; default
    /// 1.0, as cempack reads a headerless file).
    pub resolution: Option<f64>,
    /// Replace existing outputs (never an input).
    pub force: bool,
}

/// What an [`IdConversion`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct IdConversionReport {
    /// The phase image and the particle image written.
    pub outputs: [PathBuf; 2],
    /// Particles in the written particle image (one-voxel fines, id 0 in CEMHYD3D form,
    /// not counted there).
    pub particles: usize,
    /// The largest particle id written.
    pub max_particle_id: u32,
    /// Warnings for the user (16-bit ids, all cement as C3S, a resolution the CEMHYD3D
    /// form cannot record).
    pub warnings: Vec<String>,
}

/// Whether two paths name the same existing file.
fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

fn file_error(path: &Path, field: &str, message: String) -> Error {
    Error::Parse {
        path: path.to_path_buf(),
        line: 0,
        field: field.into(),
        message,
    }
}

impl IdConversion {
    /// The particle image read: [`IdConversion::pimg`], or the input with `.pimg`.
    ///
    /// ```
    /// let c = cempack::export::IdConversion {
    ///     input: "a/paste.img".into(), pimg: None, output: "b/c3d.img".into(),
    ///     to: cempack::io::vcctl::IdScheme::Cemhyd3d, order: None, resolution: None, force: false,
    /// };
    /// assert_eq!(c.input_pimg(), std::path::PathBuf::from("a/paste.pimg"));
    /// assert_eq!(c.output_pimg(), std::path::PathBuf::from("b/c3d.pimg"));
    /// ```
    pub fn input_pimg(&self) -> PathBuf {
        self.pimg
            .clone()
            .unwrap_or_else(|| self.input.with_extension("pimg"))
    }

    /// The particle image written: the output with `.pimg`.
    pub fn output_pimg(&self) -> PathBuf {
        self.output.with_extension("pimg")
    }

    /// Check the paths (the outputs end in `.img`/`.pimg`, are no input, exist only with
    /// `force`), read the pair, convert it and write both files atomically (a
    /// temporary file renamed when complete). Nothing is printed: the warnings are in
    /// the report. Errors for bad input name the file.
    ///
    /// ```
    /// use cempack::io::vcctl::IdScheme;
    /// let dir = std::env::temp_dir().join(format!("cempack-doc-ids-{}", std::process::id()));
    /// std::fs::create_dir_all(&dir).unwrap();
    /// let l = cempack::Lattice::periodic([100, 100, 100], 1.0);
    /// let mut img = cempack::PhaseImage::pore(l);
    /// let mut pimg = cempack::ParticleImage::empty(l);
    /// for i in 0..8 { img.voxels[i] = 7; pimg.ids[i] = 2; }
    /// let w = Default::default();
    /// cempack::io::atomic::write_file(&dir.join("p.img"), |f| cempack::io::vcctl::write_img(f, &img, w)).unwrap();
    /// cempack::io::atomic::write_file(&dir.join("p.pimg"), |f| cempack::io::vcctl::write_pimg(f, &pimg, w)).unwrap();
    /// let c = cempack::export::IdConversion {
    ///     input: dir.join("p.img"), pimg: None, output: dir.join("c.img"),
    ///     to: IdScheme::Cemhyd3d, order: None, resolution: None, force: true,
    /// };
    /// let r = c.run().unwrap();
    /// assert_eq!((r.particles, r.max_particle_id), (1, 100));
    /// assert!(std::fs::read_to_string(dir.join("c.img")).unwrap().starts_with("5\n"));
    /// # std::fs::remove_dir_all(&dir).unwrap();
    /// ```
    pub fn run(&self) -> Result<IdConversionReport> {
        let in_pimg = self.input_pimg();
        let out_pimg = self.output_pimg();
        self.check_paths(&in_pimg, &out_pimg)?;
        let order = self.order_for(vcctl::read_header_file(&self.input)?.kind);
        let (h, img) = vcctl::read_img_file(&self.input, order)?;
        let (ph, pimg) = vcctl::read_pimg_file(&in_pimg, order)?;
        vcctl::check_pair(&in_pimg, &img.lattice, &pimg.lattice)?;
        let mut warnings = Vec::new();
        let (img, pimg, particles) = match self.to {
            IdScheme::Cemhyd3d => {
                self.check_vcctl_input(&self.input, h.kind)?;
                self.check_vcctl_input(&in_pimg, ph.kind)?;
                if img.lattice.dims != [100, 100, 100] {
                    return Err(file_error(
                        &self.input,
                        "X_Size/Y_Size/Z_Size",
                        format!(
                            "CEMHYD3D 3.0 reads only 100x100x100 images (its size is fixed at compile time); this image is {}x{}x{}",
                            h.dims[0], h.dims[1], h.dims[2]
                        ),
                    ));
                }
                vcctl::check_cemhyd3d_phases(&img).map_err(|e| match e {
                    Error::Invalid { message, .. } => file_error(&self.input, "phase id", message),
                    other => other,
                })?;
                if let Some(m) = vcctl::all_c3s_warning(&img.counts()) {
                    warnings.push(format!(
                        "{m}; lay the clinker phases out first (cempack distribute {} --pimg {} --clinker NAME, or --pfc FILE --correlation ROOT) and convert its output with --pimg {}",
                        self.input.display(),
                        in_pimg.display(),
                        in_pimg.display()
                    ));
                }
                warnings.extend(vcctl::cemhyd3d_resolution_warning(h.resolution_um));
                let fine = vcctl::one_voxel_ids(&pimg);
                let out = vcctl::cemhyd3d_particle_ids(&pimg, |id| fine[id as usize]);
                let n = distinct_nonzero(&out);
                (img, out, n)
            }
            IdScheme::Vcctl => {
                for (path, kind) in [(&self.input, h.kind), (&in_pimg, ph.kind)] {
                    if kind != HeaderKind::Headerless {
                        return Err(file_error(
                            path,
                            "header",
                            "the file has a header, so it is not in the headerless CEMHYD3D 3.0 form that --to vcctl reads".into(),
                        ));
                    }
                }
                let (mut v, p) =
                    vcctl::from_cemhyd3d_form(&img, &pimg).map_err(|e| e.in_file(&self.input))?;
                if let Some(r) = self.resolution {
                    v.lattice.resolution_um = r;
                }
                let p = ParticleImage {
                    lattice: v.lattice,
                    ids: p.ids,
                };
                let n = distinct_nonzero(&p);
                (v, p, n)
            }
        };
        let max = pimg.max_id();
        warnings.extend(vcctl::particle_id_warning(max));
        self.write(&img, &pimg, &out_pimg)?;
        Ok(IdConversionReport {
            outputs: [self.output.clone(), out_pimg],
            particles,
            max_particle_id: max,
            warnings,
        })
    }

    /// The order the input is read in: `--order`, else z fastest for a headerless
    /// input to `--to vcctl`, else the header's (`None`).
    fn order_for(&self, kind: HeaderKind) -> Option<VoxelOrder> {
        match (self.order, self.to, kind) {
            (Some(o), _, _) => Some(o),
            (None, IdScheme::Vcctl, HeaderKind::Headerless) => Some(VoxelOrder::ZFastest),
            _ => None,
        }
    }

    fn check_vcctl_input(&self, path: &Path, kind: HeaderKind) -> Result<()> {
        let why = match kind {
            HeaderKind::Headerless => "the file has no header: it is in CEMHYD3D 3.0 form already (convert it back with --to vcctl)",
            HeaderKind::Thames => "a THAMES image holds THAMES's own phase ids, which cempack does not map to CEMHYD3D 3.0",
            HeaderKind::V7 | HeaderKind::ImageSize => return Ok(()),
        };
        Err(file_error(path, "header", why.into()))
    }

    fn check_paths(&self, in_pimg: &Path, out_pimg: &Path) -> Result<()> {
        let is_img = self
            .output
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("img"));
        if !is_img {
            return Err(Error::invalid(
                "OUT",
                format!(
                    "`{}` must end in .img: it names the phase image, and the particle image goes beside it as .pimg",
                    self.output.display()
                ),
            ));
        }
        if let Some(r) = self.resolution {
            if self.to != IdScheme::Vcctl {
                return Err(Error::invalid(
                    "--resolution-um",
                    "only --to vcctl writes a header to record it",
                ));
            }
            if !(r.is_finite() && r > 0.0) {
                return Err(Error::invalid(
                    "--resolution-um",
                    format!("{r} must be a positive number of micrometres"),
                ));
            }
        }
        for input in [&self.input, in_pimg] {
            if !input.is_file() {
                return Err(Error::io(
                    input,
                    std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        if input == in_pimg && self.pimg.is_none() {
                            "no such file (the particle image is the input with .pimg unless --pimg names it)"
                        } else {
                            "no such file"
                        },
                    ),
                ));
            }
        }
        for out in [&self.output, &out_pimg.to_path_buf()] {
            for input in [&self.input, &in_pimg.to_path_buf()] {
                if same_file(out, input) {
                    return Err(Error::invalid(
                        "OUT",
                        format!(
                            "`{}` is an input of the conversion; choose another output (--force never replaces an input)",
                            out.display()
                        ),
                    ));
                }
            }
            super::check_writable(out, self.force)?;
        }
        Ok(())
    }

    fn write(&self, img: &PhaseImage, pimg: &ParticleImage, out_pimg: &Path) -> Result<()> {
        let w = WriteOptions {
            order: VoxelOrder::ZFastest,
            ids: self.to,
        };
        crate::io::atomic::write_file(out_pimg, |f| vcctl::write_pimg(f, pimg, w))?;
        crate::io::atomic::write_file(&self.output, |f| vcctl::write_img(f, img, w))
    }
}

/// Distinct nonzero ids of a particle image.
fn distinct_nonzero(p: &ParticleImage) -> usize {
    let mut seen = vec![false; p.max_id() as usize + 1];
    for &id in &p.ids {
        seen[id as usize] = true;
    }
    seen.iter().skip(1).filter(|&&s| s).count()
}
