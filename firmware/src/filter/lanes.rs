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

pub(super) use form::{moment_lanes, scaled_penalty, sweep_len, updated_log_weights};

/// Particles per block of the weighing pass (its stack arrays).
pub(super) const BLOCK: usize = 64;
/// Interleaved accumulator lanes of the sums over particles (one SSE
/// register's worth); the lanes are added in a fixed order, so every
/// target computes the same bits.
pub(super) const LANES: usize = 4;
/// Moments the estimate accumulates.
pub(super) const MOMENTS: usize = 13;

/// The largest of `v` (`-inf` for none; NaNs are skipped), in [`LANES`]
/// running maxima so the loop vectorises.
pub(super) fn max_of(v: &[f32]) -> f32 {
    let mut m = [f32::NEG_INFINITY; LANES];
    let chunks = v.chunks_exact(LANES);
    let tail = chunks.remainder();
    for c in chunks {
        for l in 0..LANES {
            m[l] = kernel::max(c[l], m[l]);
        }
    }
    for (l, x) in tail.iter().enumerate() {
        m[l] = kernel::max(*x, m[l]);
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
pub(super) fn ess(logw: &[f32], ll: Option<&[u32]>, beta: f32) -> f32 {
    // Two specialised loops (no branch inside), each vectorisable.
    let (s1, s2) = match ll {
        Some(ll) => {
            let ll = &ll[..logw.len()];
            let v = |(w, l): (&f32, &u32)| *w + beta * f32::from_bits(*l);
            let m = logw
                .iter()
                .zip(ll)
                .map(v)
                .fold(f32::NEG_INFINITY, |m, x| kernel::max(x, m));
            if !m.is_finite() {
                return 0.0;
            }
            lane_sums2(logw.iter().zip(ll).map(|p| kernel::exp_neg(v(p) - m)))
        }
        None => {
            let m = max_of(logw);
            if !m.is_finite() {
                return 0.0;
            }
            lane_sums2(logw.iter().map(|w| kernel::exp_neg(*w - m)))
        }
    };
    let e = s1 * s1 / s2;
    if e.is_finite() {
        e
    } else {
        0.0
    }
}

/// `(Σw, Σw²)` over the weights, in [`LANES`] interleaved partial sums
/// added in a fixed order: vectorisable, and the same bits everywhere.
pub(super) fn lane_sums2(weights: impl Iterator<Item = f32>) -> (f32, f32) {
    let (mut a, mut b) = ([0.0f32; LANES], [0.0f32; LANES]);
    for (i, w) in weights.enumerate() {
        a[i % LANES] += w;
        b[i % LANES] += w * w;
    }
    (a.iter().sum(), b.iter().sum())
}
