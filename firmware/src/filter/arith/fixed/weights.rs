//! The fixed-point filter's weights in integers: log-weights in Q12 nats
//! (`i32`, the weighing pass's own unit; `i32::MIN` is `-inf`, a particle
//! with no weight), linear weights from an integer `exp` ([`exp_q30`]: a
//! 65-entry table of `2^(−j/64)` and a shift), the moments' sums in `i32`
//! with per-block shifts ([`block_moments`]), and resampling on cumulative
//! sums in `u64` ([`replication_counts`]).
//!
//! The Cortex-M0 multiplies 32 × 32 → 32 bits in one instruction and has
//! no 64-bit multiply (`__aeabi_lmul` is a call), so the per-particle
//! products stay in 32 bits: weights in Q15, offsets shifted per block to
//! under 2¹⁵, each product shifted by 6 bits so 64 of them sum in an `i32`.
//! 64-bit additions (two instructions) hold the cumulative weights of a
//! whole set. What runs once a block (converting its 13 sums to `f32`) or
//! once a step (the estimate from the sums) stays `f32`.

use super::super::super::config::Resampler;
use super::super::super::lanes::MOMENTS;
use super::{pos_bits, turns, I16F16, LL_FRAC};
use crate::math::TAU;
use crate::model::Pose;
use rand_core::Rng;

/// A log-weight or log-likelihood carrying no weight (`-inf`).
pub(super) const NONE: i32 = i32::MIN;

/// `2^(−j/64)` in Q30 for `j` in `0..=64`, computed at compile time.
static EXP2_Q30: [u32; 65] = exp2_table();

const fn exp2_table() -> [u32; 65] {
    let mut t = [0u32; 65];
    let mut j = 0;
    while j < t.len() {
        // e^(−x), x = j·ln 2 / 64 ≤ ln 2: the series converges fast.
        let x = j as f64 * core::f64::consts::LN_2 / 64.0;
        let (mut sum, mut term, mut n) = (0.0f64, 1.0f64, 1);
        while n < 30 {
            sum += term;
            term = -term * x / n as f64;
            n += 1;
        }
        t[j] = (sum * 1_073_741_824.0 + 0.5) as u32;
        j += 1;
    }
    t
}

/// `e^(−d)` in Q30 for `d ≥ 0` in Q12 nats (0 from 31 nats on, where it is
/// below Q30's last place): `d · log₂e` split into octaves (a shift) and
/// 64ths of one (the table, interpolated linearly). Relative error under
/// 3·10⁻⁵, below the Q12 input's own step (2.4·10⁻⁴ nats).
#[inline(always)]
pub fn exp_q30(d: u32) -> u32 {
    if d >= 31 << LL_FRAC {
        return 0;
    }
    // Octaves in Q16: log₂e in Q14 (23 637.1875, the last bits a shift)
    // and d < 2¹⁷, so the sum fits a u32.
    let t = (d * 23_637 + ((d * 3) >> 4) + (1 << 9)) >> 10;
    let (ip, f) = (t >> 16, t & 0xFFFF);
    if ip >= 31 {
        return 0;
    }
    // 64ths of an octave from the table, the last 10 bits interpolated
    // (the step, < 2²⁴, shifted by 4 so its product with them fits).
    let (j, r) = ((f >> 10) as usize, f & 1023);
    let (a, b) = (EXP2_Q30[j], EXP2_Q30[j + 1]);
    let v = a - ((((a - b) >> 4) * r + 32) >> 6);
    (v + ((1 << ip) >> 1)) >> ip
}

/// The weight of log-weight `v` against the largest `m` in Q30 (0 for
/// [`NONE`]).
#[inline(always)]
fn weight_q30(v: i32, m: i32) -> u32 {
    if v == NONE {
        0
    } else {
        exp_q30(m.wrapping_sub(v) as u32)
    }
}

/// Q30 to Q15, rounded.
#[inline(always)]
fn q15(w: u32) -> u32 {
    (w + (1 << 14)) >> 15
}

/// `a + b` for log-weights, [`NONE`] if either is.
#[inline(always)]
pub(super) fn add(a: i32, b: i32) -> i32 {
    if a == NONE || b == NONE {
        NONE
    } else {
        a.saturating_add(b).max(NONE + 1)
    }
}

/// The largest of `v` ([`NONE`] for none).
#[inline(always)]
fn max_of(v: impl Iterator<Item = i32>) -> i32 {
    v.fold(NONE, i32::max)
}

/// `2^e` as an `f32` (`e` in `[-126, 127]`).
#[inline(always)]
fn pow2(e: i32) -> f32 {
    f32::from_bits(((e + 127) as u32) << 23)
}

/// `v · 2^e` (`e` in `[-126, 127]`), the bits of `v * pow2(e)`: for a
/// normal `v` and result, `e` added to the exponent field (the product is
/// exact there), else the product itself.
#[inline(always)]
fn times_pow2(v: f32, e: i32) -> f32 {
    let b = v.to_bits();
    let biased = ((b >> 23) & 0xFF) as i32 + e;
    if (b >> 23) & 0xFF != 0 && (1..255).contains(&biased) {
        f32::from_bits(b.wrapping_add((e as u32) << 23))
    } else {
        v * pow2(e)
    }
}

/// The shift that brings offsets whose magnitudes OR to `m` under 2¹⁵.
#[inline(always)]
fn shift_for(m: u32) -> u32 {
    (32 - m.leading_zeros()).saturating_sub(15)
}

/// A block's largest log-weight of `v` and the estimate's 13 sums of the
/// weights `exp(v − max)` (as `moments::block_moments` orders them) about
/// `origin`, for the fixed lanes of the same block and their headings'
/// unit vectors `(sin, cos)` in Q14 ([`sin_cos_q14_fine`](super::sin_cos_q14_fine), which the
/// kernel has computed once a block already).
///
/// Weights in Q15; x, y offsets (I16F16 bits) and heading offsets (binary
/// angles, wrapped for free) each shifted right by the least that brings
/// the block's largest under 2¹⁵, so every product of a weight and up to
/// two offsets fits 31 bits; each term is shifted right by 6 bits, so a
/// block of 64 sums in an `i32`. The sums go to `f32` with their scales at
/// the block's end.
pub(super) fn block_moments(
    v: &[i32],
    (xs, ys, ts): (&[I16F16], &[I16F16], &[u32]),
    (ss, cs): (&[i32], &[i32]),
    origin: Pose,
) -> (i32, [f32; MOMENTS]) {
    let len = v.len().min(xs.len()).min(ys.len()).min(ts.len());
    let len = len.min(ss.len()).min(cs.len());
    let (v, xs, ys, ts) = (&v[..len], &xs[..len], &ys[..len], &ts[..len]);
    let (ss, cs) = (&ss[..len], &cs[..len]);
    let bmax = max_of(v.iter().copied());
    let mut out = [0.0f32; MOMENTS];
    if bmax == NONE {
        return (bmax, out);
    }
    let (x0, y0, t0) = (pos_bits(origin.x), pos_bits(origin.y), turns(origin.theta));
    let (mut mx, mut my, mut mt) = (0u32, 0u32, 0u32);
    for k in 0..len {
        mx |= xs[k].to_bits().wrapping_sub(x0).unsigned_abs();
        my |= ys[k].to_bits().wrapping_sub(y0).unsigned_abs();
        mt |= (ts[k].wrapping_sub(t0) as i32).unsigned_abs();
    }
    let (shx, shy, sht) = (shift_for(mx), shift_for(my), shift_for(mt));
    let mut a = [0i32; MOMENTS];
    for k in 0..len {
        let w = q15(weight_q30(v[k], bmax)) as i32;
        if w == 0 {
            continue;
        }
        let dx = xs[k].to_bits().wrapping_sub(x0) >> shx;
        let dy = ys[k].to_bits().wrapping_sub(y0) >> shy;
        let dt = (ts[k].wrapping_sub(t0) as i32) >> sht;
        let (s, c) = (ss[k], cs[k]);
        let (wx, wy, wt) = (w * dx, w * dy, w * dt);
        let (hx, hy, ht) = (wx >> 15, wy >> 15, wt >> 15);
        a[0] += w;
        a[1] += (w * w) >> 6;
        a[2] += wx >> 6;
        a[3] += wy >> 6;
        a[4] += wt >> 6;
        a[5] += (hx * dx) >> 6;
        a[6] += (hx * dy) >> 6;
        a[7] += (hx * dt) >> 6;
        a[8] += (hy * dy) >> 6;
        a[9] += (hy * dt) >> 6;
        a[10] += (ht * dt) >> 6;
        a[11] += (w * c) >> 6;
        a[12] += (w * s) >> 6;
    }
    // Units: a weight 2⁻¹⁵; an offset 2^(sh − 16) m or 2^(sh − 32) turns.
    let (ex, ey, et) = (shx as i32 - 16, shy as i32 - 16, sht as i32 - 32);
    // Each sum's scale, 2^e times (2π)^turns: the powers of two by adding
    // to the exponent ([`times_pow2`]), not a soft-float multiply each.
    let e = [
        -15,
        6 - 30,
        6 - 15 + ex,
        6 - 15 + ey,
        6 - 15 + et,
        6 + 2 * ex,
        6 + ex + ey,
        6 + ex + et,
        6 + 2 * ey,
        6 + ey + et,
        6 + 2 * et,
        6 - 15 - 14,
        6 - 15 - 14,
    ];
    let turns = [0, 0, 0, 0, 1, 0, 0, 1, 0, 1, 2, 0, 0];
    let tau2 = TAU * TAU;
    for j in 0..MOMENTS {
        let v = a[j] as f32;
        out[j] = match turns[j] {
            0 => times_pow2(v, e[j]),
            1 => v * (pow2(e[j]) * TAU),
            _ => v * (pow2(e[j]) * tau2),
        };
    }
    (bmax, out)
}

/// `a · b` in 64 bits from four 16 × 16-bit products: the Cortex-M0 has
/// no 32 × 32 → 64-bit multiply, and a `u64` product is a call to
/// `__aeabi_lmul` (64 × 64 bits, ~40 instructions).
#[inline(always)]
fn wide_mul(a: u32, b: u32) -> u64 {
    let (a0, a1) = (a & 0xFFFF, a >> 16);
    let (b0, b1) = (b & 0xFFFF, b >> 16);
    let mid = u64::from(a0 * b1) + u64::from(a1 * b0);
    u64::from(a0 * b0) + (mid << 16) + (u64::from(a1 * b1) << 32)
}

/// `(v · m) >> shift` of the exact 64-bit product (`shift < 64`), as
/// `(i64::from(v) * i64::from(m)) >> shift` gives it, by [`wide_mul`].
#[inline(always)]
fn mul_shr(v: i32, m: u32, shift: u32) -> i64 {
    let mag = wide_mul(v.unsigned_abs(), m) as i64;
    (if v < 0 { mag.wrapping_neg() } else { mag }) >> shift
}

/// `β` as `m · 2^−shift` (`m` the 24-bit significand): `β · ll` in one
/// 64-bit product ([`mul_shr`]) and a shift.
#[derive(Clone, Copy)]
struct Beta {
    m: u32,
    shift: u32,
}

impl Beta {
    /// `beta` in `(0, 1]` (0 or less: nothing; NaN: nothing).
    fn new(beta: f32) -> Option<Beta> {
        if beta.is_nan() || beta <= 0.0 {
            return None;
        }
        let b = beta.min(1.0).to_bits();
        let e = ((b >> 23) & 0xFF) as i32 - 127;
        let m = (b & 0x7F_FFFF) | 0x80_0000;
        // Subnormals are below any log-likelihood's last place.
        if e < -126 {
            return None;
        }
        Some(Beta {
            m,
            shift: (23 - e) as u32,
        })
    }

    /// `β · ll`, rounded down; [`NONE`] stays.
    #[inline(always)]
    fn of(self, ll: i32) -> i32 {
        if ll == NONE {
            return NONE;
        }
        mul_shr(ll, self.m, self.shift.min(63)) as i32
    }
}

/// `logw + β · ll` ([`NONE`] if either is; `β` of `None`: `logw`).
#[inline(always)]
fn tempered(w: i32, ll: i32, beta: Option<Beta>) -> i32 {
    match beta {
        Some(b) => add(w, b.of(ll)),
        None => w,
    }
}

/// Effective sample size `(Σw)² / Σw²` of `logw + β · ll` (weights in Q15,
/// sums in `u64`); 0 when nothing has weight.
pub(super) fn ess(logw: &[i32], ll: Option<&[u32]>, beta: f32) -> f32 {
    let (beta, ll) = match ll {
        Some(ll) => (Beta::new(beta), &ll[..logw.len()]),
        None => (None, &[][..]),
    };
    let v = |i: usize| match ll.get(i) {
        Some(l) => tempered(logw[i], *l as i32, beta),
        None => logw[i],
    };
    let m = max_of((0..logw.len()).map(v));
    if m == NONE {
        return 0.0;
    }
    let (mut s1, mut s2) = (0u64, 0u64);
    for i in 0..logw.len() {
        let w = q15(weight_q30(v(i), m));
        s1 += u64::from(w);
        s2 += u64::from(w * w);
    }
    let (s1, s2) = (s1 as f32, s2 as f32);
    let e = s1 * s1 / s2;
    if e.is_finite() {
        e
    } else {
        0.0
    }
}

/// `Σ exp(logw)` (the largest is 0), from Q30 weights summed in `u64`.
pub(super) fn linear_mass(logw: &[i32]) -> f32 {
    let s: u64 = logw.iter().map(|w| u64::from(weight_q30(*w, 0))).sum();
    s as f32 * pow2(-30)
}

/// `Σ exp(ws + ll / D)` for `inv_d = 1 / D` (the weighing pass's
/// likelihood average; `ws ≤ 0`, `ll ≤ 0`).
pub(super) fn track_sum(ws: &[i32], ll: &[u32], inv_d: f32) -> f32 {
    // 1/D in Q32 (D ≥ 2 here: ≤ 2³¹); ll / D by one 64-bit product.
    let r = (inv_d.min(0.5) * 4_294_967_296.0) as u32;
    let mut s = 0u64;
    for (w, l) in ws.iter().zip(ll) {
        let l = *l as i32;
        let v = if l == NONE {
            NONE
        } else {
            add(*w, mul_shr(l, r, 32) as i32)
        };
        s += u64::from(weight_q30(v, 0));
    }
    s as f32 * pow2(-30)
}

/// `logw ← (logw + ll) − max`, so the largest is 0.
pub(super) fn apply_full(logw: &mut [i32], ll: &[u32]) {
    for (w, l) in logw.iter_mut().zip(ll) {
        *w = add(*w, *l as i32);
    }
    shift_to_zero(logw);
}

/// `logw ← logw + β · ll`, then shifted so the largest is 0.
pub(super) fn apply(logw: &mut [i32], ll: &[u32], beta: f32) {
    let beta = Beta::new(beta);
    for (w, l) in logw.iter_mut().zip(ll) {
        *w = tempered(*w, *l as i32, beta);
    }
    shift_to_zero(logw);
}

/// Subtracts the largest log-weight from each ([`NONE`] stays).
fn shift_to_zero(logw: &mut [i32]) {
    let m = max_of(logw.iter().copied());
    if m == NONE {
        return;
    }
    for w in logw.iter_mut() {
        if *w != NONE {
            *w = w.saturating_sub(m).max(NONE + 1);
        }
    }
}

/// The log-weights as linear Q30 weights in place (largest 2³⁰).
pub(super) fn linear_weights(logw: &mut [i32]) {
    let m = max_of(logw.iter().copied());
    for w in logw.iter_mut() {
        *w = weight_q30(*w, m) as i32;
    }
}

/// Counts for pointer-based schemes over integer weights: pointer `k` of
/// `n_out` (in `[0, total)`, increasing) selects the particle whose
/// cumulative-weight interval contains it (the float scheme's merge, on
/// `u64` sums). `pointer` is called once for each `k`, in order (so the
/// strides add up rather than multiply: a `u64` product is a library call
/// on the Cortex-M0).
fn counts_from_pointers(
    w: &[i32],
    n_out: usize,
    counts: &mut [u32],
    mut pointer: impl FnMut(usize) -> u64,
) {
    let n = w.len();
    let mut cum = 0u64;
    let mut i = 0usize;
    for k in 0..n_out {
        let u = pointer(k);
        while i + 1 < n && cum + w[i] as u32 as u64 <= u {
            cum += w[i] as u32 as u64;
            i += 1;
        }
        counts[i] += 1;
    }
}

/// 16 random bits, as a fraction of 2¹⁶ (a pointer's offset within its
/// stride: `(u · step) >> 16` stays within 64 bits for any set).
#[inline(always)]
fn u16_of<R: Rng + ?Sized>(rng: &mut R) -> u64 {
    u64::from(rng.next_u32() >> 16)
}

/// [`replication_counts`](crate::filter::replication_counts) on linear
/// integer weights (non-negative; [`linear_weights`]'s), with the schemes'
/// pointers in integers: each of `n_out` strides is `⌊total / n_out⌋`.
/// The residual scheme leaves its residuals in `w`.
pub(super) fn replication_counts<R: Rng + ?Sized>(
    scheme: Resampler,
    w: &mut [i32],
    rng: &mut R,
    counts: &mut [u32],
    n_out: usize,
) {
    let n = w.len();
    for c in counts.iter_mut() {
        *c = 0;
    }
    if n == 0 || n_out == 0 {
        return;
    }
    let total: u64 = w.iter().map(|v| u64::from(*v as u32)).sum();
    let m = n_out as u64;
    match scheme {
        Resampler::Systematic => {
            let step = total / m;
            let mut next = (u16_of(rng) * step) >> 16;
            counts_from_pointers(w, n_out, counts, |_| {
                let u = next;
                next += step;
                u
            });
        }
        Resampler::Stratified => {
            let step = total / m;
            let mut base = 0u64;
            counts_from_pointers(w, n_out, counts, |_| {
                let u = base + ((u16_of(rng) * step) >> 16);
                base += step;
                u
            });
        }
        Resampler::Multinomial => {
            // As the float scheme: sorted uniforms from the top by order
            // statistics, each a fraction of the total in Q16.
            let mut u = 1.0f32;
            let mut i = n - 1;
            let mut cum_hi = total;
            for k in (1..=n_out).rev() {
                u *= crate::math::exp(
                    crate::math::ln(crate::sampling::uniform_open0(rng)) / k as f32,
                );
                let p = (((u * 65_536.0) as u64) * total) >> 16;
                while i > 0 && cum_hi - u64::from(w[i] as u32) > p {
                    cum_hi -= u64::from(w[i] as u32);
                    i -= 1;
                }
                counts[i] += 1;
            }
        }
        Resampler::Residual => {
            // Whole copies ⌊w · m / total⌋; the residuals, shifted to fit
            // an i32, go to a systematic draw of the rest.
            let s = (64 - total.leading_zeros()).saturating_sub(31);
            let mut assigned = 0u64;
            let mut resid_total = 0u64;
            for i in 0..n {
                let share = u64::from(w[i] as u32) * m;
                let whole = share / total;
                counts[i] = whole as u32;
                assigned += whole;
                let r = ((share - whole * total) >> s) as i32;
                w[i] = r;
                resid_total += r as u64;
            }
            let rest = m.saturating_sub(assigned);
            // `None`: no draw left.
            if let Some(step) = resid_total.checked_div(rest) {
                if resid_total > 0 {
                    let off = (u16_of(rng) * step) >> 16;
                    let mut cum = 0u64;
                    let mut i = 0usize;
                    for k in 0..rest {
                        let p = off + k * step;
                        while i + 1 < n && cum + w[i] as u64 <= p {
                            cum += w[i] as u64;
                            i += 1;
                        }
                        counts[i] += 1;
                    }
                } else {
                    counts[0] += rest as u32;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_pow2_is_the_product_bit_for_bit() {
        let vs = [
            0.0f32,
            -0.0,
            1.0,
            -3.0,
            12_345.0,
            -2_147_483_648.0,
            2_147_483_520.0,
            1.0e-30,
            f32::MIN_POSITIVE,
            3.0e38,
            -7.5e-39,
        ];
        for v in vs {
            for e in -126..=127 {
                let (got, want) = (times_pow2(v, e), v * pow2(e));
                assert_eq!(got.to_bits(), want.to_bits(), "{v} * 2^{e}");
            }
        }
    }

    #[test]
    fn the_integer_exp_is_within_its_input_step() {
        for i in 0..40_000u32 {
            let d = i * 3; // up to 29 nats in Q12
            let want = (-(f64::from(d) / 4096.0)).exp() * 1_073_741_824.0;
            let got = f64::from(exp_q30(d));
            assert!(
                (got - want).abs() <= 3e-5 * want + 1.0,
                "d {d}: {got} vs {want}"
            );
        }
        assert_eq!(exp_q30(0), 1 << 30);
        assert_eq!(exp_q30(31 << LL_FRAC), 0);
        assert_eq!(exp_q30(u32::MAX), 0);
    }

    #[test]
    fn systematic_counts_follow_the_weights() {
        // Weights 1 : 2 : 1 of 400 draws: 100, 200, 100 within a draw.
        let mut w = [1 << 28, 1 << 29, 1 << 28];
        let mut counts = [0u32; 3];
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(3);
        use rand_core::SeedableRng;
        for scheme in [
            Resampler::Systematic,
            Resampler::Stratified,
            Resampler::Residual,
            Resampler::Multinomial,
        ] {
            let mut ww = w;
            replication_counts(scheme, &mut ww, &mut rng, &mut counts, 400);
            assert_eq!(counts.iter().sum::<u32>(), 400, "{scheme:?}");
            let tol = if scheme == Resampler::Multinomial {
                40
            } else {
                1
            };
            for (c, want) in counts.iter().zip([100u32, 200, 100]) {
                assert!(c.abs_diff(want) <= tol, "{scheme:?}: {counts:?}");
            }
        }
        // A weightless particle is never drawn.
        w[1] = 0;
        replication_counts(Resampler::Systematic, &mut w, &mut rng, &mut counts, 10);
        assert_eq!(counts[1], 0);
    }

    #[test]
    fn tempering_scales_log_likelihoods() {
        let b = Beta::new(0.25).unwrap();
        assert_eq!(b.of(-4096), -1024);
        assert_eq!(b.of(NONE), NONE);
        let tiny = Beta::new(1e-30).unwrap();
        assert_eq!(tiny.of(-4096), -1);
        assert!(Beta::new(0.0).is_none());
        let mut w = [0, -100, NONE];
        apply(&mut w, &[(-4096i32) as u32, 0, 0], 0.5);
        assert_eq!(w, [-1948, 0, NONE]);
    }
}
