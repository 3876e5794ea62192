//! Bond-orientational order (Steinhardt, Nelson & Ronchetti 1983): is a packing
//! crystallising?
//!
//! The global `Q6` of a set of bonds (centre-to-centre vectors of touching grains) is
//! `sqrt(4 pi / 13 sum_m |Q6m|^2)` with `Q6m` the mean of the spherical harmonic
//! `Y6m` over the bond directions. It is 0.575 for the 12 bonds of a face-centred cubic
//! crystal, 0.485 for hexagonal close packing, 0.354 for simple cubic and falls towards
//! 0 (as about `1 / sqrt(bonds)`) for a disordered packing.

/// The global bond-order parameter Q6 of `bonds` (vectors, any length; a zero vector
/// is skipped); 0 for no bond.
///
/// ```
/// use cempack::engine::cell::order::q6_global;
/// // Simple cubic: the 6 axis bonds.
/// let sc = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
/// assert!((q6_global(&sc) - 0.3536).abs() < 1e-3);
/// ```
pub fn q6_global(bonds: &[[f64; 3]]) -> f64 {
    const L: usize = 6;
    let mut re = [0.0f64; L + 1];
    let mut im = [0.0f64; L + 1];
    let mut n = 0usize;
    for b in bonds {
        let r = (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt();
        if r == 0.0 {
            continue;
        }
        n += 1;
        let x = b[2] / r;
        let phi = b[1].atan2(b[0]);
        let p = legendre_l6(x);
        for m in 0..=L {
            let y = norm(L, m) * p[m];
            re[m] += y * (m as f64 * phi).cos();
            im[m] += y * (m as f64 * phi).sin();
        }
    }
    if n == 0 {
        return 0.0;
    }
    let nf = n as f64;
    let mut sum = (re[0] / nf).powi(2) + (im[0] / nf).powi(2);
    for m in 1..=L {
        sum += 2.0 * ((re[m] / nf).powi(2) + (im[m] / nf).powi(2));
    }
    (4.0 * std::f64::consts::PI / 13.0 * sum).sqrt()
}

/// `sqrt((2l + 1) / (4 pi) (l - m)! / (l + m)!)`.
fn norm(l: usize, m: usize) -> f64 {
    let mut ratio = 1.0;
    for k in (l - m + 1)..=(l + m) {
        ratio /= k as f64;
    }
    ((2 * l + 1) as f64 / (4.0 * std::f64::consts::PI) * ratio).sqrt()
}

/// The associated Legendre functions `P_6^m(x)`, m = 0..6 (the usual recurrences).
fn legendre_l6(x: f64) -> [f64; 7] {
    let mut out = [0.0; 7];
    let s = (1.0 - x * x).max(0.0).sqrt();
    for m in 0..=6usize {
        // P_m^m = (-1)^m (2m - 1)!! s^m
        let mut pmm = 1.0;
        for k in 0..m {
            pmm *= -((2 * k + 1) as f64) * s;
        }
        if m == 6 {
            out[m] = pmm;
            continue;
        }
        let mut p_prev = pmm;
        let mut p = x * (2 * m + 1) as f64 * pmm;
        for l in (m + 2)..=6 {
            let next = ((2 * l - 1) as f64 * x * p - (l + m - 1) as f64 * p_prev) / (l - m) as f64;
            p_prev = p;
            p = next;
        }
        out[m] = p;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fcc_and_random() {
        let mut fcc = Vec::new();
        for a in [-1.0, 1.0] {
            for b in [-1.0, 1.0] {
                fcc.push([a, b, 0.0]);
                fcc.push([a, 0.0, b]);
                fcc.push([0.0, a, b]);
            }
        }
        assert!(
            (q6_global(&fcc) - 0.5745).abs() < 1e-3,
            "{}",
            q6_global(&fcc)
        );
        let mut rng = crate::rng::seeded(3);
        use rand::Rng as _;
        let random: Vec<[f64; 3]> = (0..20_000)
            .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
            .filter(|v: &[f64; 3]| v.iter().map(|c| c * c).sum::<f64>() <= 1.0)
            .collect();
        assert!(q6_global(&random) < 0.03, "{}", q6_global(&random));
        assert_eq!(q6_global(&[]), 0.0);
    }
}
