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
/// Always computed with `libm` (whatever the math backend): its shape must
/// not depend on a build feature, and it is off the hot paths (the
/// per-particle noise of `predict` is [`hashed_normals`]).
#[inline]
pub fn normal<R: Rng + ?Sized>(rng: &mut R) -> f32 {
    loop {
        let u = 2.0 * uniform(rng) - 1.0;
        let v = 2.0 * uniform(rng) - 1.0;
        let s = u * u + v * v;
        if s > 0.0 && s < 1.0 {
            return u * libm::sqrtf(-2.0 * libm::logf(s) / s);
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

/// Mixes a 32-bit word (Wellons' `lowbias32`: every input bit affects every
/// output bit).
#[inline(always)]
pub fn mix32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^ (x >> 16)
}

/// An approximately standard normal variate from 32 random bits: the
/// Irwin–Hall sum of its four bytes, centred and scaled (mean 0, variance
/// 1, bounded at ±3.45: it models noise, not tail events).
#[inline(always)]
pub fn irwin_hall(h: u32) -> f32 {
    let sum = (h & 0xff) + ((h >> 8) & 0xff) + ((h >> 16) & 0xff) + (h >> 24);
    // Four uniform bytes: mean 4 · 127.5, variance 4 · (256² − 1) / 12.
    (sum as f32 - 510.0) * (1.0 / 147.800_54)
}

/// Two approximately normal variates for item `i` of a batch keyed by
/// `key`: hashes of `(key, 2i)` and `(key, 2i + 1)`, so a loop over items
/// has no serial dependency (the caller draws `key` from its generator once
/// per batch).
#[inline(always)]
pub fn hashed_normals(key: u32, i: u32) -> (f32, f32) {
    const GOLDEN: u32 = 0x9e37_79b9;
    let a = key.wrapping_add(i.wrapping_mul(2).wrapping_mul(GOLDEN));
    (
        irwin_hall(mix32(a)),
        irwin_hall(mix32(a.wrapping_add(GOLDEN))),
    )
}

/// [`hashed_normals`] before scaling: the two centred byte sums
/// (Irwin–Hall, in `[-510, 510]`, standard deviation 147.8), for integer
/// arithmetic.
#[inline(always)]
pub fn hashed_sums(key: u32, i: u32) -> (i32, i32) {
    const GOLDEN: u32 = 0x9e37_79b9;
    let a = key.wrapping_add(i.wrapping_mul(2).wrapping_mul(GOLDEN));
    (
        byte_sum(mix32(a)) - 510,
        byte_sum(mix32(a.wrapping_add(GOLDEN))) - 510,
    )
}

/// The sum of a word's four bytes.
#[inline(always)]
fn byte_sum(h: u32) -> i32 {
    ((h & 0xff) + ((h >> 8) & 0xff) + ((h >> 16) & 0xff) + (h >> 24)) as i32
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
    fn hashed_normals_have_unit_moments_and_no_lag_correlation() {
        let (mut s1, mut s2, mut s4, mut lag) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let n = 200_000u32;
        let mut prev = 0.0f64;
        for i in 0..n {
            let (a, b) = hashed_normals(12345, i);
            for v in [f64::from(a), f64::from(b)] {
                s1 += v;
                s2 += v * v;
                s4 += v * v * v * v;
                lag += v * prev;
                prev = v;
            }
        }
        let m = f64::from(2 * n);
        assert!((s1 / m).abs() < 0.01, "mean {}", s1 / m);
        assert!((s2 / m - 1.0).abs() < 0.01, "var {}", s2 / m);
        // Irwin–Hall(4) kurtosis: 3 − 6/(5·4) = 2.7.
        assert!((s4 / m - 2.7).abs() < 0.05, "kurtosis {}", s4 / m);
        assert!((lag / m).abs() < 0.01, "lag-1 correlation {}", lag / m);
        // Different keys give different streams.
        assert_ne!(hashed_normals(1, 0), hashed_normals(2, 0));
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
