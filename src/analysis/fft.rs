//! A 3D complex FFT over a periodic box, in the lattice's memory order (z fastest).
//!
//! Built from rustfft's one-dimensional transforms along z, then y and x on transposed
//! copies (the `transpose` crate), so every pass runs on contiguous lines. Called inside
//! a rayon pool (`ThreadPool::install`), the lines are shared among its threads; else
//! they run on the calling thread. Each line is transformed on its own, so the result
//! does not depend on the thread count;
//! rustfft chooses AVX/SSE/NEON code by CPU at run time, so the last bits may differ
//! between machines with different instruction sets.

use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// Forward and inverse 3D transforms for one box size.
pub struct Fft3 {
    dims: [usize; 3],
    forward: [Arc<dyn Fft<f64>>; 3],
    inverse: [Arc<dyn Fft<f64>>; 3],
    /// Real-to-complex and back along z (the `realfft` crate) for real fields.
    r2c: Arc<dyn realfft::RealToComplex<f64>>,
    c2r: Arc<dyn realfft::ComplexToReal<f64>>,
}

impl std::fmt::Debug for Fft3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fft3").field("dims", &self.dims).finish()
    }
}

impl Fft3 {
    /// Plan the transforms for a box of `dims` (x, y, z).
    ///
    /// ```
    /// let f = cempack::analysis::fft::Fft3::new([4, 3, 2]);
    /// assert_eq!(f.len(), 24);
    /// ```
    pub fn new(dims: [usize; 3]) -> Self {
        let mut p = FftPlanner::new();
        let forward = [
            p.plan_fft_forward(dims[0].max(1)),
            p.plan_fft_forward(dims[1].max(1)),
            p.plan_fft_forward(dims[2].max(1)),
        ];
        let inverse = [
            p.plan_fft_inverse(dims[0].max(1)),
            p.plan_fft_inverse(dims[1].max(1)),
            p.plan_fft_inverse(dims[2].max(1)),
        ];
        let mut rp = realfft::RealFftPlanner::<f64>::new();
        Fft3 {
            dims,
            forward,
            inverse,
            r2c: rp.plan_fft_forward(dims[2].max(1)),
            c2r: rp.plan_fft_inverse(dims[2].max(1)),
        }
    }

    /// Number of points.
    ///
    /// ```
    /// assert_eq!(cempack::analysis::fft::Fft3::new([2, 2, 2]).len(), 8);
    /// ```
    pub fn len(&self) -> usize {
        self.dims.iter().product()
    }

    /// True for an empty box.
    ///
    /// ```
    /// assert!(!cempack::analysis::fft::Fft3::new([1, 1, 1]).is_empty());
    /// ```
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Forward transform in place (no scaling).
    ///
    /// ```
    /// use rustfft::num_complex::Complex64;
    /// let f = cempack::analysis::fft::Fft3::new([2, 2, 2]);
    /// let mut d = vec![Complex64::new(1.0, 0.0); 8];
    /// f.forward(&mut d);
    /// assert!((d[0].re - 8.0).abs() < 1e-12 && d[1].norm() < 1e-12);
    /// ```
    pub fn forward(&self, data: &mut [Complex64]) {
        self.run(data, &self.forward);
    }

    /// Inverse transform in place, scaled by 1/N so that `inverse(forward(x)) == x`.
    ///
    /// ```
    /// use rustfft::num_complex::Complex64;
    /// let f = cempack::analysis::fft::Fft3::new([3, 4, 5]);
    /// let x: Vec<Complex64> = (0..60).map(|i| Complex64::new(i as f64, 0.0)).collect();
    /// let mut d = x.clone();
    /// f.forward(&mut d);
    /// f.inverse(&mut d);
    /// assert!(d.iter().zip(&x).all(|(a, b)| (a - b).norm() < 1e-9));
    /// ```
    pub fn inverse(&self, data: &mut [Complex64]) {
        self.run(data, &self.inverse);
        let s = 1.0 / self.len() as f64;
        for v in data.iter_mut() {
            *v *= s;
        }
    }

    /// Length of the half spectrum of a real field: `nx * ny * (nz / 2 + 1)`.
    ///
    /// ```
    /// assert_eq!(cempack::analysis::fft::Fft3::new([4, 3, 6]).half_len(), 4 * 3 * 4);
    /// ```
    pub fn half_len(&self) -> usize {
        self.dims[0] * self.dims[1] * (self.dims[2] / 2 + 1)
    }

    /// Forward transform of a real field (no scaling): the half spectrum, the
    /// non-negative z frequencies `0..=nz/2` of every (x, y) frequency, z fastest. The
    /// other half is the complex conjugate at the opposite frequency. About half the
    /// work of [`Fft3::forward`].
    ///
    /// ```
    /// use rustfft::num_complex::Complex64;
    /// let f = cempack::analysis::fft::Fft3::new([3, 4, 5]);
    /// let x: Vec<f64> = (0..60).map(|i| (i * i % 7) as f64).collect();
    /// let h = f.forward_real(&x);
    /// let mut c: Vec<Complex64> = x.iter().map(|&v| Complex64::new(v, 0.0)).collect();
    /// f.forward(&mut c);
    /// // (x, y, kz) of the half spectrum is (x, y, kz) of the full one.
    /// assert!((h[(1 * 4 + 2) * 3 + 2] - c[(1 * 4 + 2) * 5 + 2]).norm() < 1e-9);
    /// ```
    pub fn forward_real(&self, data: &[f64]) -> Vec<Complex64> {
        assert_eq!(data.len(), self.len(), "FFT buffer of the wrong size");
        let [_, _, nz] = self.dims;
        let h = nz / 2 + 1;
        let mut out = vec![Complex64::default(); self.half_len()];
        if self.is_empty() {
            return out;
        }
        each_chunk(
            &mut out,
            h,
            || (vec![0.0f64; nz], self.r2c.make_scratch_vec()),
            |(line, s), k, o| {
                line.copy_from_slice(&data[k * nz..(k + 1) * nz]);
                self.r2c
                    .process_with_scratch(line, o, s)
                    .expect("r2c lengths");
            },
        );
        self.yx(&mut out, h, &self.forward);
        out
    }

    /// Inverse of [`Fft3::forward_real`], scaled by 1/N: the real field of a half
    /// spectrum (the imaginary parts that a real field's spectrum has as zero, at z
    /// frequency 0 and nz/2, are taken as zero).
    ///
    /// ```
    /// let f = cempack::analysis::fft::Fft3::new([3, 4, 6]);
    /// let x: Vec<f64> = (0..72).map(|i| (i * 5 % 11) as f64).collect();
    /// let back = f.inverse_real(f.forward_real(&x));
    /// assert!(back.iter().zip(&x).all(|(a, b)| (a - b).abs() < 1e-9));
    /// ```
    pub fn inverse_real(&self, mut spec: Vec<Complex64>) -> Vec<f64> {
        assert_eq!(
            spec.len(),
            self.half_len(),
            "half spectrum of the wrong size"
        );
        let [_, _, nz] = self.dims;
        let h = nz / 2 + 1;
        let mut out = vec![0.0f64; self.len()];
        if self.is_empty() {
            return out;
        }
        self.yx(&mut spec, h, &self.inverse);
        let scale = 1.0 / self.len() as f64;
        let spec = &spec;
        each_chunk(
            &mut out,
            nz,
            || (vec![Complex64::default(); h], self.c2r.make_scratch_vec()),
            |(line, s), k, o| {
                line.copy_from_slice(&spec[k * h..(k + 1) * h]);
                line[0].im = 0.0;
                if nz % 2 == 0 {
                    line[h - 1].im = 0.0;
                }
                self.c2r
                    .process_with_scratch(line, o, s)
                    .expect("c2r lengths");
                for v in o.iter_mut() {
                    *v *= scale;
                }
            },
        );
        out
    }

    fn run(&self, data: &mut [Complex64], plans: &[Arc<dyn Fft<f64>>; 3]) {
        assert_eq!(data.len(), self.len(), "FFT buffer of the wrong size");
        let [_, ny, nz] = self.dims;
        if self.is_empty() {
            return;
        }
        // z: contiguous lines, a plane of them per task.
        each_chunk(
            data,
            ny * nz,
            || scratch(&plans[2]),
            |s, _, plane| plans[2].process_with_scratch(plane, s),
        );
        self.yx(data, nz, plans);
    }

    /// The y and x passes over a box of `nx x ny x inner` (inner fastest).
    fn yx(&self, data: &mut [Complex64], inner: usize, plans: &[Arc<dyn Fft<f64>>; 3]) {
        let [nx, ny, _] = self.dims;
        // y: transpose each x plane (ny x inner) so that y lines are contiguous.
        each_chunk(
            data,
            ny * inner,
            || (vec![Complex64::default(); ny * inner], scratch(&plans[1])),
            |(block, s), _, plane| {
                transpose::transpose(plane, block, inner, ny);
                plans[1].process_with_scratch(block, s);
                transpose::transpose(block, plane, ny, inner);
            },
        );
        // x: lines of stride ny*inner, gathered a batch of neighbouring ones at a time
        // (each x row of the batch is contiguous in memory) into one contiguous buffer.
        const BATCH: usize = 32;
        let stride = ny * inner;
        let mut buf = vec![Complex64::default(); BATCH * nx];
        let mut s = scratch(&plans[0]);
        let mut j0 = 0;
        while j0 < stride {
            let b = BATCH.min(stride - j0);
            for x in 0..nx {
                let row = &data[x * stride + j0..x * stride + j0 + b];
                for (k, v) in row.iter().enumerate() {
                    buf[k * nx + x] = *v;
                }
            }
            plans[0].process_with_scratch(&mut buf[..b * nx], &mut s);
            for x in 0..nx {
                let row = &mut data[x * stride + j0..x * stride + j0 + b];
                for (k, v) in row.iter_mut().enumerate() {
                    *v = buf[k * nx + x];
                }
            }
            j0 += b;
        }
    }
}

/// Scratch space of one plan.
fn scratch(p: &Arc<dyn Fft<f64>>) -> Vec<Complex64> {
    vec![Complex64::default(); p.get_inplace_scratch_len()]
}

/// Run `f(state, k, chunk)` over the `size`-long chunks of `data` (`k` the chunk's
/// index): on the threads of the current rayon pool when called inside one
/// (`ThreadPool::install`), else in order on this thread. Each chunk is processed on its
/// own, so the result is the same either way and for any thread count.
fn each_chunk<T, S, I, F>(data: &mut [T], size: usize, init: I, f: F)
where
    T: Send,
    I: Fn() -> S + Sync + Send,
    F: Fn(&mut S, usize, &mut [T]) + Sync + Send,
{
    use rayon::prelude::*;
    if rayon::current_thread_index().is_some() {
        data.par_chunks_mut(size)
            .enumerate()
            .for_each_init(init, |s, (k, c)| f(s, k, c));
    } else {
        let mut s = init();
        for (k, c) in data.chunks_mut(size).enumerate() {
            f(&mut s, k, c);
        }
    }
}
