//! Sums and maxima over particles in [`LANES`] interleaved lanes, added in
//! a fixed order: the loops vectorise on the host, and every target adds
//! the same numbers in the same order, so computes the same bits.
//!
//! Where the host and the Cortex-M want different loops for the same
//! numbers, the target's form is chosen once, here: `lanes/simd.rs`
//! (x86: masks instead of branches, loops the compiler vectorises without a
//! remainder, moments summed moment by moment in a few vector registers)
//! or `lanes/arm.rs` (a scalar FPU with 32 registers and no float select:
//! branches, and moments summed lane by lane with the 13 sums in
//! registers). Both forms have the same functions and compute the same
//! bits; the tests run both on the host and hold them equal.

use crate::math::kernel;

/// The Cortex-M form, compiled on the host too so the tests can hold it
/// to the host's bit for bit.
#[cfg(test)]
#[path = "lanes/arm.rs"]
pub(super) mod arm_form;
#[cfg_attr(target_arch = "arm", path = "lanes/arm.rs")]
#[cfg_attr(not(target_arch = "arm"), path = "lanes/simd.rs")]
pub(super) mod form;

pub(super) use form::{
    lane_sums2_zip, moment_lanes, scaled_penalty, sweep_len, updated_log_weights, PAIRED_SLOTS,
};

/// Particles per block of the weighing pass (its stack arrays).
pub(super) const BLOCK: usize = 64;
/// Interleaved accumulator lanes of the sums over particles (one SSE
/// register's worth); the lanes are added in a fixed order, so every
/// target computes the same bits.
pub(super) const LANES: usize = 4;
/// Moments the estimate accumulates.
pub(super) const MOMENTS: usize = 13;

/// A block's positions and heading unit vectors `[x, y, cos θ, sin θ]`,
/// each cut to `len`: one length the compiler can see, so the sweeps'
/// loops over them carry no bounds checks (and vectorise).
#[inline(always)]
pub(super) fn trim4(len: usize, [xs, ys, cs, sn]: [&[f32]; 4]) -> [&[f32]; 4] {
    [&xs[..len], &ys[..len], &cs[..len], &sn[..len]]
}

/// The largest of `v` (`-inf` for none; NaNs are skipped), in [`LANES`]
/// running maxima so the loop vectorises.
pub(super) fn max_of(v: &[f32]) -> f32 {
    max_of_zip(v, v, |x, _| x)
}

/// The largest `f(xᵢ, yᵢ)` over the pairs of `xs` and `ys` (`-inf` for
/// none; NaNs are skipped), in [`LANES`] running maxima so the loop
/// vectorises. Which of equal values wins depends on the lanes, so the
/// sign of a zero maximum may differ from a running maximum's; its value
/// does not.
#[inline(always)]
pub(super) fn max_of_zip<X: Copy, Y: Copy>(xs: &[X], ys: &[Y], f: impl Fn(X, Y) -> f32) -> f32 {
    let mut m = [f32::NEG_INFINITY; LANES];
    let n = xs.len().min(ys.len());
    let (xc, yc) = (xs[..n].chunks_exact(LANES), ys[..n].chunks_exact(LANES));
    let (xt, yt) = (xc.remainder(), yc.remainder());
    for (x, y) in xc.zip(yc) {
        for l in 0..LANES {
            m[l] = kernel::max(f(x[l], y[l]), m[l]);
        }
    }
    for (l, (x, y)) in xt.iter().zip(yt).enumerate() {
        m[l] = kernel::max(f(*x, *y), m[l]);
    }
    kernel::max(kernel::max(m[0], m[1]), kernel::max(m[2], m[3]))
}

/// `Σ v` for a whole number of [`LANES`] (pad with zeros), in interleaved
/// lanes added in a fixed order.
pub(super) fn lane_sum(v: &[f32]) -> f32 {
    let mut a = [0.0f32; LANES];
    for c in v.chunks_exact(LANES) {
        for l in 0..LANES {
            a[l] += c[l];
        }
    }
    ((a[0] + a[1]) + a[2]) + a[3]
}

/// Effective sample size of `logw + beta × ll` (ll as f32 bits; `None`
/// means none).
///
/// Both passes go lane by lane ([`max_of_zip`], [`lane_sums2_zip`]), so
/// they vectorise. The weights are the bits of a running maximum's: the
/// lanes' maximum has the same value, and where its sign differs (a zero)
/// `v − m` differs only for `v = ±0`, whose `exp_neg` is `1` either way.
pub(super) fn ess(logw: &[f32], ll: Option<&[u32]>, beta: f32) -> f32 {
    let (s1, s2) = match ll {
        Some(ll) => {
            let ll = &ll[..logw.len()];
            let v = |w: f32, l: u32| w + beta * f32::from_bits(l);
            let m = max_of_zip(logw, ll, v);
            if !m.is_finite() {
                return 0.0;
            }
            lane_sums2_zip(logw, ll, |w, l| kernel::exp_neg(v(w, l) - m))
        }
        None => {
            let m = max_of(logw);
            if !m.is_finite() {
                return 0.0;
            }
            lane_sums2(logw, |w| kernel::exp_neg(w - m))
        }
    };
    let e = s1 * s1 / s2;
    if e.is_finite() {
        e
    } else {
        0.0
    }
}

/// `(Σw, Σw²)` over the non-negative weights `weight(vᵢ)`, in [`LANES`]
/// interleaved partial sums added in a fixed order ([`lane_sums2_zip`]):
/// vectorisable, and the same bits everywhere.
#[inline(always)]
pub(super) fn lane_sums2(v: &[f32], weight: impl Fn(f32) -> f32) -> (f32, f32) {
    lane_sums2_zip(v, v, |x, _| weight(x))
}
