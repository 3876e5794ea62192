//! Counter-based random numbers for the engine.
//!
//! Every random quantity of particle `id` at iteration `t` is a pure function of
//! (seed, t, id, slot), built on [`crate::rng::splitmix64`]: no generator state is
//! carried between particles, so the results do not depend on the processing order, on
//! the thread count, or on whether a particle's iteration was computed at all (the
//! free-fall skip relies on this). The per-iteration processing order is a
//! Fisher-Yates shuffle driven by a [`crate::rng::Rng`] seeded from (seed, t).

use crate::rng::{derive_seed, splitmix64};

/// Slot of the vibration direction.
pub(crate) const SLOT_VIBRATION: u32 = 64;
/// First slot of the tie-breaking keys (one per move).
pub(crate) const SLOT_TIE: u32 = 128;

/// The engine's noise source.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Noise {
    key: u64,
    order_key: u64,
}

impl Noise {
    pub fn new(seed: u64) -> Self {
        Noise {
            key: derive_seed(seed, "pack-noise"),
            order_key: derive_seed(seed, "pack-order"),
        }
    }

    /// 64 random bits for (t, id, slot).
    #[inline]
    #[cfg(test)]
    pub fn bits(&self, t: u64, id: u32, slot: u32) -> u64 {
        splitmix64(splitmix64(self.key ^ splitmix64(t)) ^ (((id as u64) << 32) | slot as u64))
    }

    /// A uniform in (0, 1].
    #[inline]
    #[cfg(test)]
    fn unit(&self, t: u64, id: u32, slot: u32) -> f64 {
        ((self.bits(t, id, slot) >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal (Box-Muller, cosine branch) for (t, id, k).
    #[inline]
    #[cfg(test)]
    pub fn normal(&self, t: u64, id: u32, k: u32) -> f64 {
        let u1 = self.unit(t, id, 2 * k);
        let u2 = self.unit(t, id, 2 * k + 1);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// The Maxwell speed |v| of a 3-D velocity with N(0, 1) components, for face `face`:
    /// |v|^2 is chi-square with 3 degrees of freedom, drawn exactly as an exponential of
    /// mean 2 (two components, -2 ln u1) plus the square of a Box-Muller normal.
    #[inline]
    #[cfg(test)]
    pub fn speed(&self, t: u64, id: u32, face: usize) -> f64 {
        let b = 4 * face as u32;
        let e = -2.0 * self.unit(t, id, b).ln();
        let n = self.normal(t, id, 2 * face as u32 + 1_000);
        (e + n * n).sqrt()
    }

    /// The noise of iteration `t`: the numbers of the reference definitions
    /// `Noise::bits` and `Noise::speed` (kept for the tests), with the per-iteration
    /// part of the hash done once.
    #[inline]
    pub fn at(&self, t: u64) -> NoiseAt {
        NoiseAt {
            kt: splitmix64(self.key ^ splitmix64(t)),
        }
    }

    /// The generator of the processing order of iteration `t`.
    pub fn order_rng(&self, t: u64) -> crate::rng::Rng {
        crate::rng::seeded(self.order_key ^ splitmix64(t.wrapping_add(1)))
    }
}

/// The noise of one iteration: [`Noise::at`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct NoiseAt {
    kt: u64,
}

impl NoiseAt {
    /// [`Noise::bits`] at this iteration.
    #[inline]
    pub fn bits(&self, id: u32, slot: u32) -> u64 {
        splitmix64(self.kt ^ (((id as u64) << 32) | slot as u64))
    }

    #[inline]
    fn unit(&self, id: u32, slot: u32) -> f64 {
        ((self.bits(id, slot) >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    #[inline]
    fn normal(&self, id: u32, k: u32) -> f64 {
        let u1 = self.unit(id, 2 * k);
        let u2 = self.unit(id, 2 * k + 1);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// [`Noise::speed`] at this iteration.
    #[inline]
    pub fn speed(&self, id: u32, face: usize) -> f64 {
        let b = 4 * face as u32;
        let e = -2.0 * self.unit(id, b).ln();
        let n = self.normal(id, 2 * face as u32 + 1_000);
        (e + n * n).sqrt()
    }
}

/// Fisher-Yates shuffle with a portable bounded draw (multiply-shift).
pub(crate) fn shuffle(v: &mut [u32], rng: &mut crate::rng::Rng) {
    use rand::RngCore;
    for i in (1..v.len()).rev() {
        let j = ((rng.next_u64() as u128 * (i as u128 + 1)) >> 64) as usize;
        v.swap(i, j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_at_matches_noise() {
        let n = Noise::new(7);
        for t in [0u64, 1, 999] {
            let a = n.at(t);
            for id in [0u32, 5, 5999] {
                for slot in [0u32, 64, 130] {
                    assert_eq!(a.bits(id, slot), n.bits(t, id, slot));
                }
                for face in 0..6 {
                    assert_eq!(a.speed(id, face).to_bits(), n.speed(t, id, face).to_bits());
                }
            }
        }
    }
}
