//! Two-point correlation functions of phases, by FFT over the periodic box.
//!
//! For the indicator `I(x)` of a set of phases, `S(d) = (1/N) sum_x I(x) I(x + d)` for
//! every lattice offset `d` (periodic in all three axes, whatever the lattice's
//! boundaries say), computed as `IFFT(|FFT(I)|^2) / N`. [`radial_average`] averages it
//! over offsets whose length rounds to the same integer number of voxels. `S(0)` is the
//! volume fraction `phi` of the set, `S(r) -> phi^2` at large `r`; the normalised form
//! `(S(r) - phi^2) / (phi - phi^2)` is 1 at 0 and tends to 0.

use crate::analysis::fft::Fft3;
use crate::image::PhaseImage;
use crate::phase::PhaseId;
use rustfft::num_complex::Complex64;
use serde::Serialize;

/// A radially averaged two-point correlation function.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TwoPoint {
    /// Distances in um (integer voxel distances times the resolution).
    pub r_um: Vec<f64>,
    /// S(r), the probability that two points `r` apart both lie in the phase set.
    pub s: Vec<f64>,
}

impl TwoPoint {
    /// Volume fraction of the set, S(0).
    ///
    /// ```
    /// let t = cempack::analysis::correlation::TwoPoint { r_um: vec![0.0, 1.0], s: vec![0.5, 0.3] };
    /// assert_eq!(t.fraction(), 0.5);
    /// ```
    pub fn fraction(&self) -> f64 {
        self.s.first().copied().unwrap_or(0.0)
    }

    /// The normalised correlation `(S(r) - phi^2) / (phi - phi^2)` (all 0 if phi is 0 or 1).
    ///
    /// ```
    /// let t = cempack::analysis::correlation::TwoPoint { r_um: vec![0.0, 1.0], s: vec![0.5, 0.25] };
    /// assert_eq!(t.normalised(), vec![1.0, 0.0]);
    /// ```
    pub fn normalised(&self) -> Vec<f64> {
        let p = self.fraction();
        let d = p - p * p;
        if d <= 0.0 {
            return vec![0.0; self.s.len()];
        }
        self.s.iter().map(|s| (s - p * p) / d).collect()
    }
}

/// The full 3D autocorrelation `S(d)` of a real field over the periodic box, in lattice
/// order (offset `(dx, dy, dz)` at the index of voxel `(dx, dy, dz)`).
///
/// ```
/// use cempack::analysis::{correlation::autocorrelation, fft::Fft3};
/// let f = Fft3::new([4, 4, 4]);
/// let mut ind = vec![0.0; 64];
/// ind[0] = 1.0;
/// ind[1] = 1.0; // two voxels along z
/// let s = autocorrelation(&f, &ind);
/// assert!((s[0] - 2.0 / 64.0).abs() < 1e-12);
/// assert!((s[1] - 1.0 / 64.0).abs() < 1e-12);
/// assert!(s[4].abs() < 1e-12);
/// ```
pub fn autocorrelation(fft: &Fft3, field: &[f64]) -> Vec<f64> {
    let n = field.len();
    // A real field: half the spectrum holds it all.
    let mut buf = fft.forward_real(field);
    for v in buf.iter_mut() {
        *v = Complex64::new(v.norm_sqr(), 0.0);
    }
    let s = 1.0 / n as f64;
    let mut out = fft.inverse_real(buf);
    for v in out.iter_mut() {
        *v *= s;
    }
    out
}

/// The periodic (minimum-image) length in voxels of the offset stored at index `i`.
///
/// ```
/// let d = cempack::analysis::correlation::offset_length([10, 10, 10], 9 + 10 * (0 + 10 * 3));
/// assert!((d - (1.0f64 + 9.0).sqrt()).abs() < 1e-12);
/// ```
pub fn offset_length(dims: [usize; 3], i: usize) -> f64 {
    let z = i % dims[2];
    let r = i / dims[2];
    let (x, y) = (r / dims[1], r % dims[1]);
    let m = |v: usize, n: usize| -> f64 {
        let v = v as f64;
        let n = n as f64;
        v.min(n - v)
    };
    let (a, b, c) = (m(x, dims[0]), m(y, dims[1]), m(z, dims[2]));
    (a * a + b * b + c * c).sqrt()
}

/// Average a 3D offset function over shells: bin `k` holds offsets whose periodic
/// length rounds to `k` voxels, `k = 0..=r_max`.
///
/// ```
/// let s = vec![1.0; 27];
/// let r = cempack::analysis::correlation::radial_average([3, 3, 3], &s, 1);
/// assert_eq!(r, vec![1.0, 1.0]);
/// ```
pub fn radial_average(dims: [usize; 3], s3: &[f64], r_max: usize) -> Vec<f64> {
    radial_average_with(&radial_bins(dims), s3, r_max)
}

/// The shell of every offset: its periodic length rounded to whole voxels.
///
/// ```
/// let b = cempack::analysis::correlation::radial_bins([4, 4, 4]);
/// assert_eq!((b[0], b[1], b[2], b[3]), (0, 1, 2, 1));
/// ```
pub fn radial_bins(dims: [usize; 3]) -> Vec<u32> {
    (0..dims.iter().product::<usize>())
        .map(|i| offset_length(dims, i).round() as u32)
        .collect()
}

/// [`radial_average`] with shells precomputed by [`radial_bins`].
///
/// ```
/// use cempack::analysis::correlation::{radial_average_with, radial_bins};
/// assert_eq!(radial_average_with(&radial_bins([2, 2, 2]), &[1.0; 8], 1), vec![1.0, 1.0]);
/// ```
pub fn radial_average_with(bins: &[u32], s3: &[f64], r_max: usize) -> Vec<f64> {
    let mut sum = vec![0.0; r_max + 1];
    let mut cnt = vec![0u64; r_max + 1];
    for (&k, &v) in bins.iter().zip(s3) {
        let k = k as usize;
        if k <= r_max {
            sum[k] += v;
            cnt[k] += 1;
        }
    }
    sum.iter()
        .zip(&cnt)
        .map(|(s, &c)| if c > 0 { s / c as f64 } else { 0.0 })
        .collect()
}

/// The largest distance (voxels) at which a radial average is meaningful: half the
/// smallest box edge.
///
/// ```
/// assert_eq!(cempack::analysis::correlation::max_radius([100, 80, 60]), 30);
/// ```
pub fn max_radius(dims: [usize; 3]) -> usize {
    dims.iter().copied().min().unwrap_or(0) / 2
}

/// The radially averaged two-point correlation of the voxels whose phase is in
/// `phases`, for r = 0 ..= `r_max` voxels (clamped to [`max_radius`]).
///
/// ```
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([8, 8, 8], 1.0));
/// for i in 0..256 { img.voxels[i] = 1; } // half the box, a slab normal to x
/// let t = cempack::analysis::correlation::two_point(&img, &[1], 4);
/// assert!((t.fraction() - 0.5).abs() < 1e-12);
/// assert!(t.s[1] < 0.5 && t.s[1] > 0.25);
/// ```
pub fn two_point(img: &PhaseImage, phases: &[PhaseId], r_max: usize) -> TwoPoint {
    let dims = img.lattice.dims;
    let r_max = r_max.min(max_radius(dims));
    let mut member = [false; 256];
    for &p in phases {
        member[p as usize] = true;
    }
    let ind: Vec<f64> = img
        .voxels
        .iter()
        .map(|&v| if member[v as usize] { 1.0 } else { 0.0 })
        .collect();
    let fft = Fft3::new(dims);
    let s3 = autocorrelation(&fft, &ind);
    let s = radial_average(dims, &s3, r_max);
    TwoPoint {
        r_um: (0..=r_max)
            .map(|k| k as f64 * img.lattice.resolution_um)
            .collect(),
        s,
    }
}

/// Fraction of non-pore voxels in each plane normal to `axis` (0 = x, 1 = y, 2 = z).
///
/// ```
/// let mut img = cempack::PhaseImage::pore(cempack::Lattice::periodic([2, 2, 2], 1.0));
/// img.voxels[1] = 1; // (0,0,1)
/// assert_eq!(cempack::analysis::correlation::solid_fraction_profile(&img, 2), vec![0.0, 0.25]);
/// ```
pub fn solid_fraction_profile(img: &PhaseImage, axis: usize) -> Vec<f64> {
    let dims = img.lattice.dims;
    let mut count = vec![0u64; dims[axis]];
    for (i, &v) in img.voxels.iter().enumerate() {
        if v != 0 {
            count[img.lattice.coords(i)[axis]] += 1;
        }
    }
    let plane = (img.lattice.len() / dims[axis].max(1)).max(1) as f64;
    count.iter().map(|&c| c as f64 / plane).collect()
}
