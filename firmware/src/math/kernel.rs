//! Branch-free `f32` kernels for the per-particle loops.
//!
//! libm's functions handle every input (NaN, huge arguments, subnormals)
//! with branches and calls the compiler cannot vectorise across particles.
//! The loops over particles only ever see headings in `[-π, π]` and
//! log-weights `≤ 0`, so these kernels do the same job with a fixed
//! sequence of IEEE additions and multiplications (Cephes' polynomials,
//! about one ulp): the compiler vectorises them, and since no step is fused
//! or reassociated, every target computes the same bits.
//!
//! Where the host and the Cortex-M want different instructions for the same
//! value (a bit mask or a branch, a sign-bit flip or a negation), the
//! target's form is chosen once, here, from `kernel/simd.rs` (x86 and other
//! SIMD hosts) or `kernel/arm.rs` (the Cortex-M's scalar FPU: no float
//! select, 32 registers): the same functions, the same bits, which the
//! tests hold by running both forms on the host.
//!
//! # Examples
//!
//! ```
//! use firmware::math::kernel;
//! let (s, c) = kernel::sin_cos(0.5);
//! assert!((s - 0.5f32.sin()).abs() < 2e-7 && (c - 0.5f32.cos()).abs() < 2e-7);
//! assert!((kernel::exp_neg(-1.0) - (-1.0f32).exp()).abs() < 2e-7);
//! ```

/// The Cortex-M form, compiled on the host too so the tests can hold it
/// to the host's bit for bit.
#[cfg(test)]
#[path = "kernel/arm.rs"]
mod arm_form;
#[cfg_attr(target_arch = "arm", path = "kernel/arm.rs")]
#[cfg_attr(not(target_arch = "arm"), path = "kernel/simd.rs")]
mod form;

pub use form::keep_if;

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
    let c = 1.0 - 0.5 * z + z * z * (4.166_664_6e-2 + z * (-1.388_731_6e-3 + z * 2.443_315_7e-5));
    // Quadrant q mod 4: sin x is s, c, −s, −c and cos x is c, −s, −c, s.
    form::quadrant(s, c, q)
}

/// `a` wrapped to `[-π, π]`, for `|a| < 3π`; equal to
/// [`crate::geometry::wrap`] there.
#[inline(always)]
pub fn wrap(a: f32) -> f32 {
    a - core::f32::consts::TAU * round(a * (1.0 / core::f32::consts::TAU))
}

/// `e^x` for `x ≤ 0`; `0` below `-87` (where `e^x` would be subnormal) and
/// for NaN. The host clamps and selects (branch-free, vectorised); the
/// Cortex-M branches (no float select there, and a weight that small is
/// rare and skips the polynomial): the same bits.
#[inline(always)]
pub fn exp_neg(x: f32) -> f32 {
    form::exp_neg(x)
}

/// `e^x` for `x` clamped to `[-87, 0]` (NaN to `-87`), by the polynomial:
/// what [`exp_neg`] computes wherever its result is not `0`.
#[inline(always)]
fn exp_neg_clamped(x: f32) -> f32 {
    let x = max(x, -87.0);
    let (n, ni) = round_int(x * core::f32::consts::LOG2_E);
    let r = (x - n * 0.693_359_4) - n * -2.121_944_4e-4;
    let z = r * r;
    let p = (((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2)
        * r
        + 1.666_666_5e-1)
        * r
        + 0.5)
        * z
        + r
        + 1.0;
    // p · 2^n, n in [-126, 0]: build 2^n from its exponent bits.
    let scale = f32::from_bits(((ni + 127) as u32) << 23);
    p * scale
}

#[cfg(test)]
mod tests {
    use super::{arm_form, form};

    #[test]
    fn both_quadrant_forms_give_the_same_bits() {
        for q in -9..9 {
            for (s, c) in [(0.25f32, 0.75f32), (-0.5, 0.125), (0.0, -1.0), (-0.0, 1.0)] {
                let (a, b) = (form::quadrant(s, c, q), arm_form::quadrant(s, c, q));
                assert_eq!(
                    (a.0.to_bits(), a.1.to_bits()),
                    (b.0.to_bits(), b.1.to_bits()),
                    "q {q}"
                );
            }
        }
    }

    #[test]
    fn both_exp_and_keep_forms_give_the_same_bits() {
        let specials = [
            f32::NAN,
            f32::NEG_INFINITY,
            -87.0,
            -86.999_99,
            -87.000_01,
            -0.0,
            0.0,
        ];
        let sweep = (0..=20_000).map(|i| -90.0 * i as f32 / 20_000.0);
        for x in specials.into_iter().chain(sweep) {
            let (a, b) = (form::exp_neg(x), arm_form::exp_neg(x));
            assert_eq!(a.to_bits(), b.to_bits(), "exp_neg({x})");
            for keep in [false, true] {
                let (a, b) = (form::keep_if(keep, x), arm_form::keep_if(keep, x));
                assert_eq!(a.to_bits(), b.to_bits(), "keep_if({keep}, {x})");
            }
        }
    }
}
