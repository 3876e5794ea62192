//! Gaussian random fields over the periodic box and the level-cut relation between a
//! Gaussian correlation and the correlation of its thresholded indicator.

use crate::analysis::correlation::offset_length;
use crate::analysis::fft::Fft3;
use crate::rng::Rng;
use rand_distr::{Distribution, StandardNormal};
use rustfft::num_complex::Complex64;

/// The standard normal quantile (Acklam's rational approximation, |rel. error| < 1.2e-9).
pub(crate) fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    let lo = 0.02425;
    if p < lo {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - lo {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -normal_quantile(1.0 - p)
    }
}

/// The indicator of `{Z > t}` for a standard Gaussian field `Z` with correlation `rho`
/// between two points has normalised covariance `g(rho)`:
/// `g = (1 / (2 pi p (1-p))) * integral_0^asin(rho) exp(-t^2 / (1 + sin u)) du`,
/// `p = P(Z > t)`. Tabulated on 2001 values of rho in [-1, 1] and inverted by
/// interpolation ([`LevelCut::g_of`]).
pub(crate) struct LevelCut {
    g: Vec<f64>,
}

impl LevelCut {
    pub(crate) fn new(p: f64) -> Self {
        let t = normal_quantile(1.0 - p);
        let var = p * (1.0 - p);
        let steps = 64;
        let n = 2001;
        let mut g = Vec::with_capacity(n);
        for i in 0..n {
            let r = -1.0 + 2.0 * i as f64 / (n - 1) as f64;
            let a = r.clamp(-1.0, 1.0).asin();
            let f = |u: f64| (-t * t / (1.0 + u.sin()).max(1e-300)).exp();
            let h = a / steps as f64;
            let mut s = f(0.0) + f(a);
            for k in 1..steps {
                s += f(k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
            }
            let c = s * h / 3.0 / (2.0 * std::f64::consts::PI);
            g.push(c / var);
        }
        LevelCut { g }
    }

    /// The normalised indicator covariance of correlation `rho` (interpolated).
    pub(crate) fn g_of(&self, rho: f64) -> f64 {
        let n = self.g.len();
        let x = (rho.clamp(-1.0, 1.0) + 1.0) / 2.0 * (n - 1) as f64;
        let k = (x.floor() as usize).min(n - 2);
        let t = x - k as f64;
        self.g[k] * (1.0 - t) + self.g[k + 1] * t
    }
}

/// The FFT of white Gaussian noise over the box (its half spectrum, [`Fft3::forward_real`]).
pub(crate) fn noise_spectrum(fft: &Fft3, rng: &mut Rng) -> Vec<Complex64> {
    let w: Vec<f64> = (0..fft.len()).map(|_| StandardNormal.sample(rng)).collect();
    fft.forward_real(&w)
}

/// A zero-mean Gaussian field over the periodic box whose covariance is
/// `rho(|d|)` (`|d|` the periodic length of the offset in voxels): the white noise of
/// `noise` (its spectrum) filtered with the square root of the non-negative part of the
/// spectrum of `rho`.
pub(crate) fn filtered(
    fft: &Fft3,
    dims: [usize; 3],
    rho: impl Fn(f64) -> f64,
    noise: &[Complex64],
) -> Vec<f64> {
    let n: usize = dims.iter().product();
    // rho depends on the squared length only: evaluate it once per value.
    let mut cache: Vec<f64> =
        vec![f64::NAN; (dims[0] * dims[0] + dims[1] * dims[1] + dims[2] * dims[2]) / 4 + 1];
    let cov: Vec<f64> = (0..n)
        .map(|i| {
            let d = offset_length(dims, i);
            let k = (d * d).round() as usize;
            if cache[k].is_nan() {
                cache[k] = rho(d);
            }
            cache[k]
        })
        .collect();
    // Real fields throughout: half spectra (`Fft3::forward_real`).
    let mut spec = fft.forward_real(&cov);
    drop(cov);
    for (v, w) in spec.iter_mut().zip(noise) {
        *v = *w * v.re.max(0.0).sqrt();
    }
    fft.inverse_real(spec)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_matches_known_values() {
        assert!((normal_quantile(0.5)).abs() < 1e-9);
        assert!((normal_quantile(0.975) - 1.959_963_985).abs() < 1e-6);
        assert!((normal_quantile(0.01) + 2.326_347_874).abs() < 1e-6);
    }

    #[test]
    fn level_cut_ends() {
        for p in [0.1, 0.5, 0.85] {
            let l = LevelCut::new(p);
            assert!((l.g[2000] - 1.0).abs() < 1e-4, "g(1) = {}", l.g[2000]);
            assert!(l.g[1000].abs() < 1e-12);
            assert!(l.g_of(0.0).abs() < 1e-3);
            // monotone
            assert!(l.g.windows(2).all(|w| w[1] >= w[0] - 1e-9));
        }
        // p = 0.5: g = (2/pi) asin(rho)
        let l = LevelCut::new(0.5);
        let g = l.g_of((std::f64::consts::PI / 4.0).sin());
        assert!((g - 0.5).abs() < 1e-3);
    }
}
