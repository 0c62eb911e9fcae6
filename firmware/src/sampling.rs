//! Random variates in `f32` from any [`rand_core::Rng`].
//!
//! The core draws every random number through these functions, so a seeded
//! generator fixes a run bit for bit on every target. They are written for
//! `f32` on purpose: the generic samplers in `rand_distr` compute in `f64`,
//! which a Cortex-M4F does in software.
//!
//! # Examples
//!
//! ```
//! use firmware::sampling::{normal, uniform};
//! use rand_core::SeedableRng;
//! let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(3);
//! let u = uniform(&mut rng);
//! assert!((0.0..1.0).contains(&u));
//! let n = normal(&mut rng);
//! assert!(n.is_finite());
//! ```

use crate::math;
use rand_core::Rng;

/// A uniform variate in `[0, 1)` with 24 random bits (every `f32` step of
/// `2^-24` equally likely).
#[inline]
pub fn uniform<R: Rng + ?Sized>(rng: &mut R) -> f32 {
    (rng.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// A uniform variate in `(0, 1]`, safe to take the logarithm of.
#[inline]
pub fn uniform_open0<R: Rng + ?Sized>(rng: &mut R) -> f32 {
    ((rng.next_u32() >> 8) + 1) as f32 * (1.0 / 16_777_216.0)
}

/// A uniform variate in `[lo, hi)`.
#[inline]
pub fn uniform_in<R: Rng + ?Sized>(rng: &mut R, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * uniform(rng)
}

/// A standard normal variate (Marsaglia's polar method).
///
/// Draws two uniforms per try and accepts about 79% of tries; the rejected
/// tries are deterministic too, so the sequence depends on the seed alone.
#[inline]
pub fn normal<R: Rng + ?Sized>(rng: &mut R) -> f32 {
    loop {
        let u = 2.0 * uniform(rng) - 1.0;
        let v = 2.0 * uniform(rng) - 1.0;
        let s = u * u + v * v;
        if s > 0.0 && s < 1.0 {
            return u * math::sqrt(-2.0 * math::ln(s) / s);
        }
    }
}

/// A normal variate with the given standard deviation (zero gives zero
/// without drawing).
#[inline]
pub fn gaussian<R: Rng + ?Sized>(rng: &mut R, sigma: f32) -> f32 {
    if sigma > 0.0 {
        sigma * normal(rng)
    } else {
        0.0
    }
}

/// An index in `0..n` (`n > 0`), by Lemire's multiply-shift (bias below
/// `n / 2^32`, negligible at the sizes the core uses).
#[inline]
pub fn index<R: Rng + ?Sized>(rng: &mut R, n: usize) -> usize {
    ((u64::from(rng.next_u32()) * n as u64) >> 32) as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;

    #[test]
    fn normal_has_unit_moments() {
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(11);
        let n = 200_000;
        let (mut s1, mut s2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let x = f64::from(normal(&mut rng));
            s1 += x;
            s2 += x * x;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "var {var}");
    }

    #[test]
    fn uniform_stays_in_range() {
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(5);
        for _ in 0..100_000 {
            let u = uniform(&mut rng);
            assert!((0.0..1.0).contains(&u));
            let v = uniform_open0(&mut rng);
            assert!(v > 0.0 && v <= 1.0);
            assert!(index(&mut rng, 7) < 7);
        }
    }
}
