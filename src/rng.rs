//! The one portable seeded generator of cempack.
//!
//! All randomness comes from [`Rng`] (xoshiro256++), seeded through SplitMix64 so that
//! any `u64` seed, including 0, gives a well-mixed state. Independent streams (one per
//! phase, per split, per job) are derived with [`stream`] from the master seed and a
//! label, never from execution order, so results do not depend on the thread count.

use rand::SeedableRng;

/// The generator used everywhere in the library.
pub type Rng = rand_xoshiro::Xoshiro256PlusPlus;

/// SplitMix64 step: a bijective mixer of 64-bit values.
///
/// ```
/// assert_ne!(cempack::rng::splitmix64(1), cempack::rng::splitmix64(2));
/// ```
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A generator seeded from a master seed.
///
/// ```
/// use rand::Rng as _;
/// let a: u64 = cempack::rng::seeded(7).random();
/// let b: u64 = cempack::rng::seeded(7).random();
/// assert_eq!(a, b);
/// ```
pub fn seeded(seed: u64) -> Rng {
    Rng::seed_from_u64(splitmix64(seed))
}

/// Derive the seed of an independent stream from a master seed and a label.
///
/// The label is hashed with FNV-1a, so the same (seed, label) always gives the same
/// stream on every platform.
///
/// ```
/// assert_ne!(cempack::rng::derive_seed(1, "rsa"), cempack::rng::derive_seed(1, "fines"));
/// assert_eq!(cempack::rng::derive_seed(1, "rsa"), cempack::rng::derive_seed(1, "rsa"));
/// ```
pub fn derive_seed(seed: u64, label: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in label.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    splitmix64(seed ^ splitmix64(h))
}

/// A generator for the stream `label` of master seed `seed`.
///
/// ```
/// let _ = cempack::rng::stream(42, "place");
/// ```
pub fn stream(seed: u64, label: &str) -> Rng {
    seeded(derive_seed(seed, label))
}
