//! Scalar math for the core: one place where every transcendental function
//! is chosen.
//!
//! By default each function is `libm`'s, which is pure Rust and gives the same
//! bits on every target. With the `micromath` feature the trigonometric,
//! exponential and logarithmic functions use `micromath`'s fast
//! approximations instead (smaller, faster, less accurate); `sqrt` stays
//! exact in both. Nothing here calls `std`.
//!
//! # Examples
//!
//! ```
//! use firmware::math::{wrap_angle, PI};
//! assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-5 || (wrap_angle(3.0 * PI) + PI).abs() < 1e-5);
//! assert!((wrap_angle(0.5) - 0.5).abs() < 1e-7);
//! ```

/// π as `f32`.
pub const PI: f32 = core::f32::consts::PI;
/// 2π as `f32`.
pub const TAU: f32 = core::f32::consts::TAU;

#[cfg(not(feature = "micromath"))]
mod imp {
    /// Sine of `x` radians.
    #[inline]
    pub fn sin(x: f32) -> f32 {
        libm::sinf(x)
    }
    /// Cosine of `x` radians.
    #[inline]
    pub fn cos(x: f32) -> f32 {
        libm::cosf(x)
    }
    /// Four-quadrant arctangent of `y / x`, radians in `[-π, π]`.
    #[inline]
    pub fn atan2(y: f32, x: f32) -> f32 {
        libm::atan2f(y, x)
    }
    /// `e^x`.
    #[inline]
    pub fn exp(x: f32) -> f32 {
        libm::expf(x)
    }
    /// Natural logarithm.
    #[inline]
    pub fn ln(x: f32) -> f32 {
        libm::logf(x)
    }
}

#[cfg(feature = "micromath")]
mod imp {
    use micromath::F32Ext;
    /// Sine of `x` radians.
    #[inline]
    pub fn sin(x: f32) -> f32 {
        F32Ext::sin(x)
    }
    /// Cosine of `x` radians.
    #[inline]
    pub fn cos(x: f32) -> f32 {
        F32Ext::cos(x)
    }
    /// Four-quadrant arctangent of `y / x`, radians in `[-π, π]`.
    #[inline]
    pub fn atan2(y: f32, x: f32) -> f32 {
        F32Ext::atan2(y, x)
    }
    /// `e^x`.
    #[inline]
    pub fn exp(x: f32) -> f32 {
        F32Ext::exp(x)
    }
    /// Natural logarithm.
    #[inline]
    pub fn ln(x: f32) -> f32 {
        F32Ext::ln(x)
    }
}

pub use imp::{atan2, cos, exp, ln, sin};

/// Square root (always `libm`'s correctly rounded `sqrtf`).
#[inline]
pub fn sqrt(x: f32) -> f32 {
    libm::sqrtf(x)
}

/// Wraps an angle in radians to `[-π, π]`.
///
/// Exact for inputs already in range (they are returned unchanged) and for
/// one wrap either way, which is every case the core produces; larger inputs
/// are reduced with `remainderf`.
#[inline]
pub fn wrap_angle(a: f32) -> f32 {
    if (-PI..=PI).contains(&a) {
        a
    } else if a > PI && a <= 3.0 * PI {
        // (PI, 3PI]: one wrap down.
        a - TAU
    } else if (-3.0 * PI..-PI).contains(&a) {
        a + TAU
    } else {
        libm::remainderf(a, TAU)
    }
}

/// The absolute value of `x` (no `std` needed).
#[inline]
pub fn abs(x: f32) -> f32 {
    libm::fabsf(x)
}

/// Branch-free `f32` kernels for the per-particle loops.
///
/// libm's functions handle every input (NaN, huge arguments, subnormals)
/// with branches and calls the compiler cannot vectorise across particles.
/// The loops over particles only ever see headings in `[-π, π]` and
/// log-weights `≤ 0`, so these kernels do the same job with a fixed
/// sequence of IEEE additions and multiplications (Cephes' polynomials,
/// about one ulp): the compiler vectorises them, and since no step is fused
/// or reassociated, every target computes the same bits.
///
/// # Examples
///
/// ```
/// use firmware::math::kernel;
/// let (s, c) = kernel::sin_cos(0.5);
/// assert!((s - 0.5f32.sin()).abs() < 2e-7 && (c - 0.5f32.cos()).abs() < 2e-7);
/// assert!((kernel::exp_neg(-1.0) - (-1.0f32).exp()).abs() < 2e-7);
/// ```
pub mod kernel {
    /// Adding and subtracting this rounds an `f32` of magnitude below 2²²
    /// to the nearest integer (ties to even), without a branch.
    const ROUND: f32 = 12_582_912.0; // 1.5 · 2^23

    /// `max(a, b)` for a `b` that is never NaN: `b` when `a` is NaN, as
    /// `f32::max`. Unlike `f32::max`, which on a Cortex-M4F (no float max
    /// instruction) is a call to `fmaxf`, this is a compare and a select
    /// (and one `maxps` on x86): the same bits, inline, vectorisable.
    #[inline(always)]
    pub fn max(a: f32, b: f32) -> f32 {
        if a > b {
            a
        } else {
            b
        }
    }

    /// `v` if `keep`, else `+0.0`. On x86 by masking the bits (so loops
    /// stay branch-free and vectorise; LLVM turns a plain `if` around an
    /// expensive `v` into a branch), on the Cortex-M by a conditional move.
    /// The same bits either way.
    #[inline(always)]
    pub fn keep_if(keep: bool, v: f32) -> f32 {
        #[cfg(not(target_arch = "arm"))]
        {
            f32::from_bits(v.to_bits() & u32::from(keep).wrapping_neg())
        }
        #[cfg(target_arch = "arm")]
        {
            if keep {
                v
            } else {
                0.0
            }
        }
    }

    /// `min(a, b)` for a `b` that is never NaN: `b` when `a` is NaN (the
    /// mirror of [`max`]).
    #[inline(always)]
    pub fn min(a: f32, b: f32) -> f32 {
        if a < b {
            a
        } else {
            b
        }
    }

    /// `round(x)` for `|x| < 2²²`.
    #[inline(always)]
    fn round(x: f32) -> f32 {
        (x + ROUND) - ROUND
    }

    /// `round(x)` for `|x| < 2²²`, as a float and as an integer. The integer
    /// is read from the bits of `x + ROUND`, whose last place is worth one,
    /// rather than converted with `as`: Rust's saturating float-to-int
    /// conversion keeps loops from vectorising; a bit cast and an integer
    /// subtraction do not.
    #[inline(always)]
    fn round_int(x: f32) -> (f32, i32) {
        let y = x + ROUND;
        (
            y - ROUND,
            (y.to_bits() as i32).wrapping_sub(ROUND.to_bits() as i32),
        )
    }

    /// Sine and cosine of `x` for `x` in `[-2π, 2π]` (headings, and a
    /// heading plus a bearing).
    #[inline(always)]
    pub fn sin_cos(x: f32) -> (f32, f32) {
        // x = k·π/2 + r with |r| ≤ π/4; π/2 split in three for an exact
        // reduction (Cody–Waite, Cephes' DP1..DP3 doubled).
        let (k, q) = round_int(x * core::f32::consts::FRAC_2_PI);
        let r = ((x - k * 1.570_312_5) - k * 4.837_513e-4) - k * 7.549_79e-8;
        let z = r * r;
        let s = r + r * z * (-1.666_665_5e-1 + z * (8.332_161e-3 + z * -1.951_529_6e-4));
        let c =
            1.0 - 0.5 * z + z * z * (4.166_664_6e-2 + z * (-1.388_731_6e-3 + z * 2.443_315_7e-5));
        // Quadrant q mod 4: sin x is s, c, −s, −c and cos x is c, −s, −c, s.
        quadrant(s, c, q)
    }

    /// `(sin, cos)` from the reduced `s`, `c` and the quadrant `q`: on x86
    /// by sign-bit flips ([`quadrant_by_bits`]), on the Cortex-M by
    /// negations and conditional moves ([`quadrant_by_negation`]). The same
    /// bits: negation is a sign flip.
    #[inline(always)]
    fn quadrant(s: f32, c: f32, q: i32) -> (f32, f32) {
        #[cfg(not(target_arch = "arm"))]
        {
            quadrant_by_bits(s, c, q)
        }
        #[cfg(target_arch = "arm")]
        {
            quadrant_by_negation(s, c, q)
        }
    }

    /// Swap for odd `q`; the signs are bits 1 of `q` and `q + 1`, applied by
    /// flipping the sign bit (one integer op a SIMD lane).
    #[inline(always)]
    #[cfg_attr(target_arch = "arm", allow(dead_code))]
    pub(crate) fn quadrant_by_bits(s: f32, c: f32, q: i32) -> (f32, f32) {
        let (a, b) = if q & 1 == 0 { (s, c) } else { (c, s) };
        let sign = |v: f32, bit: i32| f32::from_bits(v.to_bits() ^ (((bit & 2) as u32) << 30));
        (sign(a, q), sign(b, q.wrapping_add(1)))
    }

    /// Swap and negate with float negations (no moves between a scalar
    /// FPU's registers and the integer ones).
    #[inline(always)]
    #[cfg_attr(not(target_arch = "arm"), allow(dead_code))]
    pub(crate) fn quadrant_by_negation(s: f32, c: f32, q: i32) -> (f32, f32) {
        let (sin, cos) = if q & 1 == 0 { (s, c) } else { (c, -s) };
        if q & 2 == 0 {
            (sin, cos)
        } else {
            (-sin, -cos)
        }
    }

    /// `a` wrapped to `[-π, π]`, for `|a| < 3π`; equal to
    /// [`super::wrap_angle`] there.
    #[inline(always)]
    pub fn wrap(a: f32) -> f32 {
        a - core::f32::consts::TAU * round(a * (1.0 / core::f32::consts::TAU))
    }

    /// `e^x` for `x ≤ 0`; `0` below `-87` (where `e^x` would be subnormal).
    #[inline(always)]
    pub fn exp_neg(x: f32) -> f32 {
        // x86 clamps and selects (branch-free, vectorised); the Cortex-M
        // branches: no float select there, and a weight that small is rare
        // and skips the polynomial. The same bits: `0` for `x ≤ −87` and NaN,
        // the same polynomial otherwise.
        // `!(x > -87)`: NaN too, in one compare.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let tiny = !(x > -87.0);
        if cfg!(target_arch = "arm") && tiny {
            return 0.0;
        }
        let x = max(x, -87.0);
        let (n, ni) = round_int(x * core::f32::consts::LOG2_E);
        let r = (x - n * 0.693_359_4) - n * -2.121_944_4e-4;
        let z = r * r;
        let p = (((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r
            + 4.166_579_6e-2)
            * r
            + 1.666_666_5e-1)
            * r
            + 0.5)
            * z
            + r
            + 1.0;
        // p · 2^n, n in [-126, 0]: build 2^n from its exponent bits.
        let scale = f32::from_bits(((ni + 127) as u32) << 23);
        let y = p * scale;
        if cfg!(target_arch = "arm") || x > -87.0 {
            y
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::kernel;
    use super::*;

    #[test]
    fn kernel_sin_cos_is_within_two_ulp_scale_on_two_turns() {
        let mut worst = 0.0f64;
        let n = 200_000;
        for i in 0..=n {
            let x = -2.0 * TAU + 4.0 * TAU * i as f32 / n as f32;
            let (s, c) = kernel::sin_cos(x);
            let (es, ec) = (f64::from(x).sin(), f64::from(x).cos());
            worst = worst
                .max((f64::from(s) - es).abs())
                .max((f64::from(c) - ec).abs());
        }
        assert!(worst < 2.5e-7, "worst error {worst}");
    }

    #[test]
    fn kernel_exp_is_accurate_for_log_weights() {
        let mut worst_rel = 0.0f64;
        for i in 0..=100_000 {
            let x = -86.5 * i as f32 / 100_000.0;
            let e = f64::from(x).exp();
            let got = f64::from(kernel::exp_neg(x));
            worst_rel = worst_rel.max(((got - e) / e).abs());
        }
        assert!(worst_rel < 3e-7, "worst relative error {worst_rel}");
        assert_eq!(kernel::exp_neg(0.0), 1.0);
        assert_eq!(kernel::exp_neg(-100.0), 0.0);
        assert_eq!(kernel::exp_neg(f32::NEG_INFINITY), 0.0);
    }

    #[test]
    fn both_quadrant_forms_give_the_same_bits() {
        for q in -9..9 {
            for (s, c) in [(0.25f32, 0.75f32), (-0.5, 0.125), (0.0, -1.0), (-0.0, 1.0)] {
                let (a, b) = (
                    kernel::quadrant_by_bits(s, c, q),
                    kernel::quadrant_by_negation(s, c, q),
                );
                assert_eq!(
                    (a.0.to_bits(), a.1.to_bits()),
                    (b.0.to_bits(), b.1.to_bits()),
                    "q {q}"
                );
            }
        }
    }

    #[test]
    fn kernel_wrap_matches_wrap_angle() {
        for i in 1..60_000 {
            let a = -3.0 * PI + 6.0 * PI * i as f32 / 60_000.0;
            assert_eq!(kernel::wrap(a), wrap_angle(a), "{a}");
        }
    }
}
