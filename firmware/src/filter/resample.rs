//! Resampling: a new equally weighted set drawn from the weighted one, in
//! place and in O(n) — how many copies of each particle the scheme keeps
//! ([`replication_counts`]), then the copies laid out over the same arrays
//! ([`copy_by_counts`]); with KLD-sampling the count adapts to the bins the
//! set occupies.

use super::config::{Resampler, KLD_BINS};
use super::{Arith, ParticleFilter};
use crate::math::{self, PI};
use crate::sampling;
use rand_core::Rng;

impl<const N: usize, A: Arith> ParticleFilter<N, A> {
    /// Resamples with the configured scheme, in place, and resets the
    /// weights to equal. With KLD-sampling on, the particle count becomes
    /// the KLD bound for the bins the resampled set occupies.
    pub fn resample<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        let n = self.len;
        if n == 0 {
            return;
        }
        self.linear_weights();
        let kld = self.config.kld;
        let n_out = if kld.enabled {
            // Draw as many as we have (systematic: leaves the weights
            // intact), count the bins the draw occupies, and draw the count
            // those bins call for.
            A::replication_counts(
                Resampler::Systematic,
                &mut self.logw[..n],
                rng,
                &mut self.scratch[..n],
                n,
            );
            let bins = self.occupied_bins();
            let cap = (kld.max_particles as usize).min(N);
            (libm::ceilf(kld.bound(bins)) as usize).clamp(kld.min_particles as usize, cap)
        } else {
            n
        };
        self.draw(n_out, rng);
    }

    /// Resamples to `n_out` particles from the current log-weights; returns
    /// how many distinct particles survived (they are the first ones).
    pub(super) fn resample_to<R: Rng + ?Sized>(&mut self, n_out: usize, rng: &mut R) -> usize {
        self.linear_weights();
        self.draw(n_out, rng)
    }

    /// Draws `n_out` particles (at most the capacity) in place with the
    /// configured scheme from the linear weights held in `logw`; weights
    /// become equal. Returns how many distinct particles survived: they are
    /// the first ones, their copies after them ([`copy_by_counts`]).
    pub(super) fn draw<R: Rng + ?Sized>(&mut self, n_out: usize, rng: &mut R) -> usize {
        let n = self.len;
        let n_out = n_out.clamp(1, N);
        A::replication_counts(
            self.config.resampler,
            &mut self.logw[..n],
            rng,
            &mut self.scratch[..n],
            n_out,
        );
        let (len, distinct) = copy_by_counts(
            &mut self.x,
            &mut self.y,
            &mut self.th,
            &mut self.scratch[..n],
        );
        self.len = len;
        for w in &mut self.logw[..self.len] {
            *w = A::LOGW_ZERO;
        }
        self.mass = self.len as f32;
        distinct
    }

    /// Turns the log-weights into linear weights in place (largest 1).
    pub(super) fn linear_weights(&mut self) {
        let n = self.len;
        A::linear_weights(&mut self.logw[..n]);
    }

    /// Distinct (x, y, θ) bins among the particles with a non-zero count in
    /// `scratch` (saturating at [`KLD_BINS`]).
    ///
    /// Never inlined: its bin set is ~20 KB of stack, which would otherwise
    /// be reserved in every caller's frame (the whole update's) even with
    /// KLD-sampling off — more than the micro:bit's 16 KB of RAM.
    #[inline(never)]
    pub(super) fn occupied_bins(&self) -> usize {
        let kld = &self.config.kld;
        let mut set: heapless::index_set::FnvIndexSet<u64, KLD_BINS> =
            heapless::index_set::FnvIndexSet::new();
        let (ix, ith) = (1.0 / kld.bin_xy_m, 1.0 / kld.bin_theta_rad);
        for i in 0..self.len {
            if self.scratch[i] == 0 {
                continue;
            }
            let (x, y) = (A::pos_f32(self.x[i]), A::pos_f32(self.y[i]));
            let bx = libm::floorf(x * ix) as i32 as u32 as u64;
            let by = libm::floorf(y * ix) as i32 as u32 as u64;
            let bt = libm::floorf((A::angle_f32(self.th[i]) + PI) * ith) as u32 as u64;
            let key = (bx & 0xff_ffff) | ((by & 0xff_ffff) << 24) | ((bt & 0xffff) << 48);
            if set.insert(key).is_err() {
                return KLD_BINS;
            }
        }
        set.len()
    }
}

/// How many copies of each particle a resampling of `n_out` draws keeps,
/// from linear (unnormalised, non-negative) `weights`; `counts` has one
/// entry per weight and sums to `n_out`.
///
/// `weights` may be overwritten (the residual scheme keeps its residuals
/// there; the others leave them). Exposed for tests and for tools that
/// resample their own sets.
pub fn replication_counts<R: Rng + ?Sized>(
    scheme: Resampler,
    weights: &mut [f32],
    rng: &mut R,
    counts: &mut [u32],
    n_out: usize,
) {
    let n = weights.len();
    debug_assert_eq!(counts.len(), n);
    for c in counts.iter_mut() {
        *c = 0;
    }
    if n == 0 || n_out == 0 {
        return;
    }
    let total: f32 = weights.iter().sum();
    let m = n_out as f32;
    match scheme {
        Resampler::Systematic => {
            let u0 = sampling::uniform(rng);
            counts_from_pointers(weights, total, n_out, counts, |k| (k as f32 + u0) / m);
        }
        Resampler::Stratified => {
            counts_from_pointers(weights, total, n_out, counts, |k| {
                (k as f32 + sampling::uniform(rng)) / m
            });
        }
        Resampler::Multinomial => {
            // n_out sorted uniforms, generated in descending order without
            // storage: u_(k) = u_(k+1) · V^(1/k) (order statistics of the
            // uniform distribution), merged against the cumulative weights
            // from the top.
            let mut u = 1.0f32;
            let mut i = n - 1;
            let mut cum_hi = total;
            for k in (1..=n_out).rev() {
                u *= math::exp(math::ln(sampling::uniform_open0(rng)) / k as f32);
                let p = u * total;
                while i > 0 && cum_hi - weights[i] > p {
                    cum_hi -= weights[i];
                    i -= 1;
                }
                counts[i] += 1;
            }
        }
        Resampler::Residual => {
            let mut assigned = 0usize;
            let mut resid_total = 0.0f32;
            for i in 0..n {
                let share = weights[i] / total * m;
                let whole = libm::floorf(share);
                counts[i] = whole as u32;
                assigned += counts[i] as usize;
                weights[i] = share - whole;
                resid_total += weights[i];
            }
            let rest = n_out.saturating_sub(assigned);
            if rest > 0 {
                if resid_total > 0.0 {
                    let u0 = sampling::uniform(rng);
                    let mut cum = 0.0f32;
                    let mut i = 0usize;
                    for k in 0..rest {
                        let u = (k as f32 + u0) / rest as f32 * resid_total;
                        while i + 1 < n && cum + weights[i] <= u {
                            cum += weights[i];
                            i += 1;
                        }
                        counts[i] += 1;
                    }
                } else {
                    // Rounding left no residual: give the rest to the first.
                    counts[0] += rest as u32;
                }
            }
        }
    }
}

/// Counts for pointer-based schemes: pointer `k` of `n_out` (in `[0, 1)`,
/// increasing) selects the particle whose cumulative-weight interval
/// contains it.
pub(super) fn counts_from_pointers(
    weights: &[f32],
    total: f32,
    n_out: usize,
    counts: &mut [u32],
    mut pointer: impl FnMut(usize) -> f32,
) {
    let n = weights.len();
    let mut cum = 0.0f32;
    let mut i = 0usize;
    for k in 0..n_out {
        let u = pointer(k) * total;
        while i + 1 < n && cum + weights[i] <= u {
            cum += weights[i];
            i += 1;
        }
        counts[i] += 1;
    }
}

/// Rearranges the particle arrays in place so particle `i` of the first
/// `counts.len()` appears `counts[i]` times, and returns the new count
/// `Σ counts` (at most the arrays' length) and how many distinct particles
/// survived. O(n), no extra storage: the survivors move to the front in
/// order, then their extra copies fill the slots after them.
pub(super) fn copy_by_counts<P: Copy, T: Copy>(
    x: &mut [P],
    y: &mut [P],
    th: &mut [T],
    counts: &mut [u32],
) -> (usize, usize) {
    let cap = x.len();
    // Compact the survivors to the front, keeping their counts beside them.
    let mut kept = 0usize;
    for i in 0..counts.len() {
        let c = counts[i];
        if c > 0 {
            x[kept] = x[i];
            y[kept] = y[i];
            th[kept] = th[i];
            counts[kept] = c;
            kept += 1;
        }
    }
    // Extra copies go after the survivors.
    let mut next = kept;
    for i in 0..kept {
        for _ in 1..counts[i] {
            if next == cap {
                return (next, kept);
            }
            x[next] = x[i];
            y[next] = y[i];
            th[next] = th[i];
            next += 1;
        }
    }
    (next, kept)
}
