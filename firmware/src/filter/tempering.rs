//! Tempering and recovery: what the filter does when one update would be
//! too much for the cloud or the track is lost. Progressive correction
//! applies the likelihood in stages of the largest fraction `β` that keeps
//! `stage_ess × n` effective particles, resampling and roughening between
//! them; augmented MCL tracks the likelihood's short- and long-term averages
//! and injects random poses when the short falls behind; a collapse of
//! every weight starts over globally.

use super::moments::Moments;
use super::{Arith, ParticleFilter};
use crate::geometry::wrap;
use crate::map::Bounds;
use crate::math::{self, kernel, PI};
use crate::sampling;
use rand_core::Rng;

/// Bounds that settle most of the bisection's comparisons without a pass.
/// Host only: its bins (6 KB) would cost a board's stack more than its
/// passes cost there, and the board's results are the same bits anyway.
#[cfg(not(target_arch = "arm"))]
mod ess_bounds;

/// After this many comparisons in a row the bounds could not settle, the
/// bisection is inside their width: the rest run the pass directly.
#[cfg(not(target_arch = "arm"))]
const BOUND_MISSES: u32 = 2;

/// The known-id lost test's reference: the per-detection likelihood
/// (`exp` of the floored log-likelihood, geometric mean over the step's
/// detections, averaged over the prior) that a cloud at the right pose
/// keeps. There each bearing scores `exp(−e²/2σ²)`, about 0.6 (0.7 for one
/// detection, ~0.4 with 5 % outliers at the floor). A cloud concentrated on
/// a wrong pose scores less (outliers-5's seed 41, 2.4 m off: ~0.1); once
/// the average since the cloud concentrated falls under `ratio ×` this,
/// the filter starts over globally. Averaged per detection at
/// `alpha_fast`, the test needs a few dozen detections to fire.
pub const LOST_REFERENCE: f32 = 0.4;

/// How many of the distinct particles [`ParticleFilter::mode_width`]
/// measures the nearest neighbour of (each against all of them).
const MODE_SAMPLE: usize = 32;

impl<const N: usize, A: Arith> ParticleFilter<N, A> {
    /// The augmented-MCL injection for this update: replaces a fraction of
    /// the particles (chosen at random) by uniformly random poses with the
    /// largest weight, so this update's detections judge them at once.
    ///
    /// A class-only update (`class_only`) uses the camera's lost test
    /// instead ([`Self::camera_lost_fraction`]).
    pub(super) fn inject<R: Rng + ?Sized>(
        &mut self,
        bounds: &Bounds,
        class_only: bool,
        rng: &mut R,
    ) -> u32 {
        let r = self.config.recovery;
        if r.ratio <= 0.0 || self.w_slow <= 0.0 {
            return 0;
        }
        let frac = if class_only {
            self.camera_lost_fraction()
        } else {
            (1.0 - self.w_fast / (r.ratio * self.w_slow)).clamp(0.0, r.max_fraction)
        };
        let count = (frac * self.len as f32) as usize;
        for _ in 0..count {
            let i = sampling::index(rng, self.len);
            self.x[i] = A::pos(sampling::uniform_in(rng, bounds.min_x, bounds.max_x));
            self.y[i] = A::pos(sampling::uniform_in(rng, bounds.min_y, bounds.max_y));
            self.th[i] = A::angle(sampling::uniform_in(rng, -PI, PI));
            self.logw[i] = A::LOGW_ZERO;
        }
        if count > 0 {
            self.cached = None;
            self.mass = self.linear_mass();
        }
        count as u32
    }

    /// `Σ exp(logw)` recomputed (the log-weights' largest is 0, so no
    /// shift is needed).
    pub(super) fn linear_mass(&self) -> f32 {
        A::linear_mass(&self.logw[..self.len])
    }

    /// Updates the long- and short-term averages of the per-detection
    /// likelihood `Σ w̄ᵢ exp(llᵢ / D)` (the prior weights `w̄` normalised)
    /// from the weighing pass's `Σ exp(logwᵢ + llᵢ / D)` and the prior mass.
    ///
    /// In a class-only update (`class_only`) a first average starts at least
    /// at the camera's `lik_reference`: the lost test must be driven down by
    /// evidence (`filter::camera`).
    pub(super) fn track_likelihood(
        &mut self,
        detections: usize,
        moments: &Moments,
        class_only: bool,
    ) {
        let avg = moments.track / self.mass;
        if !avg.is_finite() {
            return;
        }
        let r = self.config.recovery;
        if self.w_slow <= 0.0 {
            let avg = if class_only {
                avg.max(self.config.camera.lik_reference)
            } else {
                avg
            };
            self.w_slow = avg;
            self.w_fast = avg;
        } else {
            // 1 − (1 − α)^D = −expm1(D · log1p(−α)): for α of 10⁻⁴ the
            // plain exp(D · ln(1 − α)) loses most of its digits, and with a
            // fast-math ln nearly all. Always libm: two calls an update.
            let per = |alpha: f32| -libm::expm1f(detections as f32 * libm::log1pf(-alpha));
            self.w_slow += per(r.alpha_slow) * (avg - self.w_slow);
            self.w_fast += per(r.alpha_fast) * (avg - self.w_fast);
        }
    }

    /// Follows the known-id lost test's average (see [`LOST_REFERENCE`])
    /// with this update's per-detection likelihood: reset to the reference
    /// while the cloud is spread (as it was before this update), then
    /// smoothed per detection at `alpha_fast`.
    pub(super) fn follow_lost(&mut self, detections: usize, moments: &Moments) {
        let avg = moments.track / self.mass;
        if !avg.is_finite() {
            return;
        }
        if self.spread.is_nan() || self.spread >= self.config.robust_stages_below_m {
            self.w_lost = LOST_REFERENCE;
            return;
        }
        let alpha = self.config.recovery.alpha_fast;
        let per = -libm::expm1f(detections as f32 * libm::log1pf(-alpha));
        self.w_lost += per * (avg - self.w_lost);
    }

    /// The known-id lost test: the cloud is concentrated (position σ under
    /// `robust_stages_below_m`) but its per-detection likelihood has
    /// averaged under `ratio ×` [`LOST_REFERENCE`] since it concentrated.
    pub(super) fn is_lost_known(&self) -> bool {
        let ratio = self.config.recovery.ratio;
        ratio > 0.0
            && self.spread < self.config.robust_stages_below_m
            && self.w_lost < ratio * LOST_REFERENCE
    }

    /// The long- and short-term likelihood averages of augmented MCL.
    pub fn likelihood_averages(&self) -> (f32, f32) {
        (self.w_slow, self.w_fast)
    }

    pub(super) fn reinit_global<R: Rng + ?Sized>(&mut self, bounds: &Bounds, rng: &mut R) {
        let n = self.len;
        // Cannot fail: n is the current (valid) count and the map's bounds
        // were checked when the map was made.
        let _ = self.init_global(bounds, n, rng);
    }

    /// Applies the whole update the weighing pass measured:
    /// `logw ← (logw + ll) − m`, so the largest is 0; the estimate the pass
    /// computed stays.
    pub(super) fn apply_full(&mut self, moments: &Moments) {
        let n = self.len;
        A::apply_full(&mut self.logw[..n], &self.scratch[..n], moments.m);
        self.mass = moments.s[0];
    }

    pub(super) fn ess_with(&self, beta: f32) -> f32 {
        A::ess(
            &self.logw[..self.len],
            Some(&self.scratch[..self.len]),
            beta,
        )
    }

    /// The largest `β ≤ remaining` whose tempered update keeps
    /// `stage_ess × n` effective particles (bisection in log β).
    ///
    /// On the host an equally weighted cloud's comparisons are settled by
    /// rigorous bounds on the pass's result where they can be
    /// ([`ess_bounds`]), the pass run only where they cannot: the same
    /// comparisons, so the same β.
    pub(super) fn stage_beta(&self, remaining: f32) -> f32 {
        let target = self.config.stage_ess * self.len as f32;
        if self.ess_with(remaining) >= target {
            return remaining;
        }
        #[cfg(not(target_arch = "arm"))]
        let (bins, mut misses) = (
            A::float_log_weights(&self.logw[..self.len])
                .and_then(|w| ess_bounds::DepthBins::new(w, &self.scratch[..self.len], remaining)),
            0u32,
        );
        let (mut lo, mut hi) = (math::ln(remaining) - 30.0, math::ln(remaining));
        for _ in 0..24 {
            let mid = 0.5 * (lo + hi);
            let beta = math::exp(mid);
            #[cfg(not(target_arch = "arm"))]
            let settled = match bins.as_ref().filter(|_| misses < BOUND_MISSES) {
                Some(b) => {
                    let d = b.decide(beta, target);
                    misses = if d.is_some() { 0 } else { misses + 1 };
                    d
                }
                None => None,
            };
            #[cfg(target_arch = "arm")]
            let settled = None;
            if settled.unwrap_or_else(|| self.ess_with(beta) >= target) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        math::exp(lo)
    }

    /// Adds `beta ×` the scratch log-likelihoods to the log-weights and
    /// shifts them so the largest is 0 (a progressive-correction stage).
    pub(super) fn apply(&mut self, beta: f32) {
        let n = self.len;
        A::apply(&mut self.logw[..n], &self.scratch[..n], beta);
        self.cached = None;
        self.mass = self.linear_mass();
    }

    /// Weighted standard deviation of the particle positions, metres.
    pub(super) fn position_spread(&self) -> f32 {
        let e = self.fresh_estimate();
        e.position_sigma()
    }

    /// The width of the cloud's modes as a fraction (at most 1) of its
    /// overall spread (position variances `vx`, `vy`), from the first
    /// `distinct` particles (the distinct points of a resampled set): the
    /// mean distance from a subsample of them to the nearest other, in units
    /// of the overall σ per axis, times `√distinct / √(2π)`, which makes it
    /// about 1 for a single Gaussian mode (of `m` points at density `p` the
    /// nearest is about `½ / √(m p)` away, and `E[p^(−½)]` over a 2-D
    /// Gaussian of unit σ is `2√(2π)`); `k` equal modes far apart give about
    /// `√k ×` their width over their distance. A cloud already under
    /// `robust_stages_below_m` gives 1: its resampled copies, spread only by
    /// the motion noise, are clumps, not modes.
    pub(super) fn mode_width(&self, distinct: usize, vx: f32, vy: f32) -> f32 {
        let m = distinct.min(self.len);
        let wide = self.config.robust_stages_below_m;
        if m < 2 || !(vx > 0.0 && vy > 0.0) || vx + vy < wide * wide {
            return 1.0;
        }
        let (ix, iy) = (1.0 / vx, 1.0 / vy);
        let step = (m / MODE_SAMPLE).max(1);
        let (mut sum, mut count) = (0.0f32, 0u32);
        for i in (0..m).step_by(step) {
            let (xi, yi) = (A::pos_f32(self.x[i]), A::pos_f32(self.y[i]));
            let mut best = f32::INFINITY;
            for j in 0..m {
                let (dx, dy) = (A::pos_f32(self.x[j]) - xi, A::pos_f32(self.y[j]) - yi);
                let d2 = dx * dx * ix + dy * dy * iy;
                if j != i && d2 < best {
                    best = d2;
                }
            }
            sum += math::sqrt(best);
            count += 1;
        }
        let width = sum / count as f32 * math::sqrt(m as f32) / 2.506_628;
        if width.is_finite() {
            width.min(1.0)
        } else {
            1.0
        }
    }

    /// Jitters equally weighted particles with a Gaussian kernel of
    /// Silverman's width for the cloud's spread in x, y and θ, divided by
    /// `√stage` (so the stages of one update together widen the cloud by a
    /// bounded factor, about `1 + h²·ln(stages)`, not `(1 + h²)^stages`), and
    /// keeps them inside the map grown by a tenth on each side: a single
    /// bearing cannot narrow the cloud along its line of sight, and stage
    /// after stage of jitter must not blow it up.
    ///
    /// A cloud split into modes far apart (a class-only cloud between
    /// look-alike places, a re-seeded one) has an overall spread set by the
    /// modes' distances, not their widths: a kernel that wide throws every
    /// particle off the mode the stage found, the next stage can take only
    /// a sliver of the likelihood, and the update is dropped, step after
    /// step (confusion-10's seed 1091: 28 steps of eight stages, 85 %
    /// dropped, the cloud 5–6 m wide). So the kernel is also held to the
    /// modes' own width ([`Self::mode_width`] of the `distinct` survivors
    /// at the front), as a fraction of the overall spread.
    pub(super) fn roughen<R: Rng + ?Sized>(
        &mut self,
        bounds: &Bounds,
        stage: u8,
        distinct: Option<usize>,
        rng: &mut R,
    ) {
        let n = self.len;
        if n < 2 || self.config.roughening <= 0.0 {
            return;
        }
        self.cached = None;
        let nf = n as f32;
        let (x0, y0) = (A::pos_f32(self.x[0]), A::pos_f32(self.y[0]));
        let (mut sx, mut sy, mut sxx, mut syy, mut sc, mut ss) = (0.0f32, 0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let (dx, dy) = (A::pos_f32(self.x[i]) - x0, A::pos_f32(self.y[i]) - y0);
            sx += dx;
            sy += dy;
            sxx += dx * dx;
            syy += dy * dy;
            // The branch-free kernel, not `libm`: a heading is in [−π, π],
            // and `libm::sinf`/`cosf` reduce and evaluate in `f64`, which a
            // Cortex-M4F's single-precision FPU does in software (~2 300
            // instructions the pair in QEMU: half of a stage's cost there).
            let (s, c) = kernel::sin_cos(A::angle_f32(self.th[i]));
            sc += c;
            ss += s;
        }
        let var = |s: f32, s2: f32| (s2 / nf - (s / nf) * (s / nf)).max(0.0);
        // Circular standard deviation from the mean resultant length.
        let r = (math::sqrt(sc * sc + ss * ss) / nf).clamp(1e-6, 1.0);
        let sth = math::sqrt(-2.0 * math::ln(r)).min(PI);
        // Silverman, d = 3: (4 / (d + 2))^(1 / (d + 4)) n^(-1 / (d + 4)).
        let (vx, vy) = (var(sx, sxx), var(sy, syy));
        let h = self.config.roughening * 0.968_627 * math::exp(-math::ln(nf) / 7.0)
            / math::sqrt(f32::from(stage.max(1)))
            * distinct.map_or(1.0, |m| self.mode_width(m, vx, vy));
        let (hx, hy, hth) = (h * math::sqrt(vx), h * math::sqrt(vy), h * sth);
        let (gx, gy) = (0.1 * bounds.width(), 0.1 * bounds.height());
        let (lo_x, hi_x) = (bounds.min_x - gx, bounds.max_x + gx);
        let (lo_y, hi_y) = (bounds.min_y - gy, bounds.max_y + gy);
        for i in 0..n {
            let (x, y) = (A::pos_f32(self.x[i]), A::pos_f32(self.y[i]));
            self.x[i] = A::pos((x + sampling::gaussian(rng, hx)).clamp(lo_x, hi_x));
            self.y[i] = A::pos((y + sampling::gaussian(rng, hy)).clamp(lo_y, hi_y));
            self.th[i] = A::angle(wrap(
                A::angle_f32(self.th[i]) + sampling::gaussian(rng, hth),
            ));
        }
    }
}
