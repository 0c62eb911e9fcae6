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

/// A bound on the magnitude [`hashed_normals3`] returns: its radius
/// `√(−2 ln u)` is largest at the smallest uniform, `u = 2⁻²⁵`
/// (`√(50 ln 2) = 5.887`), times a cosine or sine of at most one.
pub const HASHED_NORMAL_MAX: f32 = 5.9;

/// Three standard normal variates for item `i` of a batch keyed by `key`,
/// by Box–Muller: the hashes of `(key, 3i)`, `(key, 3i + 1)` and
/// `(key, 3i + 2)` (all distinct inputs for `i < 2³²/3`, the step being
/// odd, so no two items share a hash) give 96 bits, four uniforms of 24
/// bits: two radii `√(−2 ln u)`, `u` in `(0, 1)`, and two angles, whose
/// cosine and sine make the first pair's two normals and the second's one.
///
/// Unlike [`irwin_hall`]'s sums, bounded at 3.45 σ, the tails reach
/// [`HASHED_NORMAL_MAX`] (5.89 σ): roughening re-seeds a kidnapped cloud
/// from its rare far particles (issue 11, round 8: with the Irwin–Hall
/// kernel the slowest kidnap recovery went 11 → 77 steps). Every step is
/// an IEEE operation with no branch ([`kernel::ln_unit`],
/// [`kernel::sqrt_pos`], [`kernel::sin_cos`]): the loop over items
/// vectorises on the host, and every target computes the same bits.
///
/// [`kernel::ln_unit`]: crate::math::kernel::ln_unit
/// [`kernel::sqrt_pos`]: crate::math::kernel::sqrt_pos
/// [`kernel::sin_cos`]: crate::math::kernel::sin_cos
#[inline(always)]
pub fn hashed_normals3(key: u32, i: u32) -> (f32, f32, f32) {
    use crate::math::kernel;
    const GOLDEN: u32 = 0x9e37_79b9;
    const ULP: f32 = 1.0 / 16_777_216.0;
    // 2π / 2²⁴.
    const TURN: f32 = 3.745_070_3e-7;
    let a = key.wrapping_add(i.wrapping_mul(3).wrapping_mul(GOLDEN));
    let (h1, h2, h3) = (
        mix32(a),
        mix32(a.wrapping_add(GOLDEN)),
        mix32(a.wrapping_add(GOLDEN.wrapping_mul(2))),
    );
    let low = (h1 & 0xff) | ((h2 & 0xff) << 8) | ((h3 & 0xff) << 16);
    // `(k + ½) 2⁻²⁴` for a 24-bit `k`: exact, in (0, 1), never 0 or 1.
    // (Through `i32`, exact below 2²⁴: a signed conversion vectorises.)
    let unit = |k: u32| (k as i32 as f32 + 0.5) * ULP;
    let radius = |k: u32| kernel::sqrt_pos(-2.0 * kernel::ln_unit(unit(k)));
    // `k · 2π / 2²⁴ − π`, in [−π, π).
    let angle = |k: u32| k as i32 as f32 * TURN - core::f32::consts::PI;
    let (r1, r2) = (radius(h1 >> 8), radius(h3 >> 8));
    let (s1, c1) = kernel::sin_cos(angle(h2 >> 8));
    let (_, c2) = kernel::sin_cos(angle(low));
    (r1 * c1, r1 * s1, r2 * c2)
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
    fn hashed_normals3_are_unit_normals_with_tails_past_four_sigma() {
        // 2²¹ items, three variates each: a normal's rate beyond 3 σ is
        // 2.70·10⁻³ and beyond 4 σ 6.33·10⁻⁵ (≈ 17 000 and ≈ 400 here, σ
        // of the counts 130 and 20); Irwin–Hall's kernel, bounded at
        // 3.45 σ, has none beyond 4.
        let items = 1u32 << 21;
        let n = f64::from(items);
        let (mut s1, mut s2) = ([0.0f64; 3], [0.0f64; 3]);
        let (mut past3, mut past4, mut top) = (0u32, 0u32, 0.0f32);
        for i in 0..items {
            let (a, b, c) = hashed_normals3(0x1234_5678, i);
            for (k, z) in [a, b, c].into_iter().enumerate() {
                assert!(z.is_finite());
                let x = f64::from(z);
                s1[k] += x;
                s2[k] += x * x;
                past3 += u32::from(z.abs() > 3.0);
                past4 += u32::from(z.abs() > 4.0);
                top = top.max(z.abs());
            }
        }
        for k in 0..3 {
            let (m, v) = (s1[k] / n, s2[k] / n - (s1[k] / n).powi(2));
            // σ of the mean 7·10⁻⁴, of the variance 10⁻³.
            assert!(m.abs() < 4e-3, "variate {k}: mean {m}");
            assert!((v - 1.0).abs() < 6e-3, "variate {k}: variance {v}");
        }
        let draws = 3.0 * n;
        let e3 = draws * 2.699_8e-3;
        let e4 = draws * 6.334e-5;
        assert!(
            (f64::from(past3) - e3).abs() < 5.0 * e3.sqrt(),
            "{past3} past 3 σ, expected {e3}"
        );
        assert!(
            (f64::from(past4) - e4).abs() < 5.0 * e4.sqrt(),
            "{past4} past 4 σ, expected {e4}"
        );
        assert!(top <= HASHED_NORMAL_MAX && top > 4.5, "largest {top}");
    }

    #[test]
    fn hashed_normals3_are_independent_within_an_item_and_across_items() {
        let items = 1u32 << 18;
        let n = f64::from(items);
        let v: std::vec::Vec<[f64; 3]> = (0..items)
            .map(|i| {
                let (a, b, c) = hashed_normals3(99, i);
                [f64::from(a), f64::from(b), f64::from(c)]
            })
            .collect();
        // σ of a correlation over 2¹⁸ pairs: 0.002; of the squares' too
        // (a shared radius would correlate them).
        for (j, k) in [(0, 1), (0, 2), (1, 2)] {
            let r = v.iter().map(|z| z[j] * z[k]).sum::<f64>() / n;
            let r2 = v
                .iter()
                .map(|z| (z[j] * z[j] - 1.0) * (z[k] * z[k] - 1.0))
                .sum::<f64>()
                / (2.0 * n);
            assert!(r.abs() < 0.01, "variates {j}, {k}: correlation {r}");
            assert!(
                r2.abs() < 0.012,
                "variates {j}, {k}: squares' correlation {r2}"
            );
        }
        for k in 0..3 {
            let lag = v.windows(2).map(|w| w[0][k] * w[1][k]).sum::<f64>() / n;
            assert!(lag.abs() < 0.01, "variate {k}: lag-1 correlation {lag}");
        }
    }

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
