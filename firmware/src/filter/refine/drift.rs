//! Whether the refined track's covariance is honest, judged by the pull its
//! own updates leave unabsorbed, and the covariance reported when it is not.
//!
//! A track started from a cloud short of distinct particles can sit half a
//! metre off with a σ of a few centimetres (obs-one seed 92: a σ 0.45 m
//! spread hiding a σ 0.02 m core that resampling kept), and its updates
//! then move it only by what that tight prior lets them; more often, in the
//! noisy narrow camera views, it sits two to four σ off for hundreds of
//! steps (camera-90-noisy seed 129: 0.15–0.3 m at σ 0.05–0.15 m). A
//! single step cannot tell: its bearings fit the offset pose about as well
//! as the true one. A window of steps can, because their innovations keep
//! pointing the same way. Each update at the prior mean `m` gives the
//! gradient `gₖ = Σ w Hᵀ ν / σ²` and the information `Iₖ = Σ w Hᵀ H / σ²`
//! of its matches. For a consistent track the innovations are white, with
//! covariance `H P Hᵀ + R`, so over a window (exponentially weighted,
//! [`DRIFT_WINDOW`] updates) `G = Σ λᵏ gₖ` has covariance
//! `C = Σ λ²ᵏ (Iₖ + Iₖ Pₖ Iₖ)`, and `Gᵀ C⁻¹ G` is χ² with 3 degrees of
//! freedom. A track off by a steady `b` gives `G ≈ J b` with
//! `J = Σ λᵏ Iₖ`: the statistic grows with the window's information,
//! where a per-step normalised innovation squared (χ² with as many degrees
//! of freedom as detections) hardly moves, and one bearing a step (obs-one)
//! counts as much as five.
//!
//! The window also sums the updates' normalised innovation squared,
//! `νᵀ (H P Hᵀ + R)⁻¹ ν`, against its expectation `Σ w` (each match
//! counting by the chance it is right): their ratio, where above one, is
//! the factor by which the innovations say the model understates the
//! spread (confused colours and outliers that pass the gate, a prior too
//! tight all round), the a-posteriori variance factor of a least-squares
//! fit. The reported covariance is `s P`, and the pull's test is against
//! `s C`.
//!
//! The offset the window points to is `δ = J⁻¹ G`; for a consistent
//! track its covariance is `V = s J⁻¹ C J⁻¹`, and the test's statistic is
//! `T = δᵀ V⁻¹ δ = Gᵀ (s C)⁻¹ G`. The offset joins the *reported*
//! covariance, `s P + Δ` (the second moment about the track's mean if the
//! track is off by `b`, `Δ` the estimate of `b bᵀ`), in one of two ways
//! (see [`Offset`]). For a track updated by ids, `Δ = δ δᵀ` beyond
//! [`DRIFT_LIMIT`], until the test falls below [`DRIFT_CLEAR`]. For one
//! updated by colours only, `Δ = (1 − 3 / T)₊ δ δᵀ` at every update. A
//! restart from the cloud starts from the reported covariance, and the
//! window starts again with the track. The track's own `P`, which weighs
//! each update against its prior, is left as it is: widening it makes the
//! track follow each step's detections, a less smoothed estimate (widened
//! by the per-step statistic, fov-60's pooled ratio went from 1.16 to 1.42
//! and landmarks-10's from 1.03 to 1.22). So the estimate is the
//! smoother's, and the covariance the user gets is the smoother's widened
//! by what its own innovations say about it: the honest one for the error
//! of that estimate.

use super::{congruent, full, inverse, mul_vec, nees, outer, Sym};

/// The window of the test, in updates: each update's pull weighs
/// `1 − 1 / DRIFT_WINDOW` less per update since.
pub const DRIFT_WINDOW: f32 = 150.0;

/// The χ² (3 degrees of freedom) the window's pull must exceed before its
/// offset is reported, for a track updated by detections with ids: the
/// 99 % point.
pub const DRIFT_LIMIT: f32 = 11.34;

/// How the window's offset joins the reported covariance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Offset {
    /// Detections with ids: `δ δᵀ` once the χ² test fails
    /// ([`DRIFT_LIMIT`], [`DRIFT_CLEAR`]). Their matches are certain, an
    /// offset is rare and, once there, plain in the test; below the limit
    /// the window's `δ` is mostly its own noise, and reporting it made the
    /// covariance noisier: the limit at the 95 % point cost fov-60 97.4 →
    /// 97.0 % of its steps inside the 99 % ellipse on seeds 1001–1200, and
    /// [`Offset::Estimated`] its pooled ratio 1.20 → 1.22 there (obs-one
    /// 1.18 → 1.21), through the driver's look-arounds and the restarts.
    Tested,
    /// Colours only: the window's estimate of `b bᵀ`, `(1 − 3 / T)₊ δ δᵀ`,
    /// at every update. `δ` is `b` plus a noise of covariance `V`, so
    /// `E[T] = bᵀ V⁻¹ b + 3`: along `δ`, `T − 3` estimates `b`'s part of
    /// `δ`'s (whitened) square, and `(T − 3) / T` the share of `δ δᵀ` that
    /// is `b bᵀ` (the moment estimate, positive part). Confused colours and
    /// outliers that pass the gate leave such a track two to three σ off
    /// for whole stretches (camera-90-noisy seed 9: 0.16 m at σ 0.05 m for
    /// 300 steps) with the test about its limit, where a yes/no test
    /// reports nothing, or all of `δ δᵀ` by chance (camera-90-noisy inside
    /// the 99 % ellipse: 94.3 / 93.5 % at the 99 % point, 95.1 / 94.6 % at
    /// the 95 % point, 95.8 / 96.3 % with this, seeds 1–200 / 1001–1200).
    Estimated,
}

/// The χ² below which a reported offset is dropped again (with ids, see
/// [`Offset::Tested`]): the 90 % point.
/// (A track a little too sure of itself hovers about the limit, and the
/// widening would come and go every few updates.)
pub const DRIFT_CLEAR: f32 = 6.25;

/// One update's gradient and information at the prior mean (see the module
/// docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pull {
    /// `Σ w Hᵀ ν / σ²`.
    pub gradient: [f32; 3],
    /// `Σ w Hᵀ H / σ²`.
    pub info: Sym,
    /// The normalised innovation squared, `νᵀ (H P Hᵀ + R)⁻¹ ν`, with
    /// `R = σ² / w` per match.
    pub nis: f32,
    /// `Σ w`, its expectation for a consistent track (each match counting
    /// by the chance it is right).
    pub matches: f32,
}

/// The window's sums since the track started, and the widening they give.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drift {
    /// `G = Σ λᵏ gₖ`.
    pull: [f32; 3],
    /// `J = Σ λᵏ Iₖ`.
    info: Sym,
    /// `C = Σ λ²ᵏ (Iₖ + Iₖ Pₖ Iₖ)`.
    var: Sym,
    /// `Σ λᵏ NISₖ` and `Σ λᵏ Σ w`.
    nis: f32,
    matches: f32,
    /// The scale of the innovations against their expectation, at least 1.
    scale: f32,
    /// `Δ`, the estimate of `b bᵀ` (see [`Offset`]); zero if none.
    widen: Sym,
}

impl Drift {
    /// A track just started: no evidence against it.
    pub const NONE: Drift = Drift {
        pull: [0.0; 3],
        info: [0.0; 6],
        var: [0.0; 6],
        nis: 0.0,
        matches: 0.0,
        scale: 1.0,
        widen: [0.0; 6],
    };

    /// Adds an update's pull at the prior mean, whose covariance was
    /// `prior`, and estimates the window's offset again, as `offset` says.
    pub fn add(&mut self, p: &Pull, prior: &Sym, offset: Offset) {
        let l = 1.0 - 1.0 / DRIFT_WINDOW;
        let ipi = congruent(&full(&p.info), prior);
        for (s, g) in self.pull.iter_mut().zip(&p.gradient) {
            *s = l * *s + *g;
        }
        for (((j, c), i), q) in self
            .info
            .iter_mut()
            .zip(self.var.iter_mut())
            .zip(&p.info)
            .zip(&ipi)
        {
            *j = l * *j + *i;
            *c = (l * l) * *c + (*i + *q);
        }
        self.nis = l * self.nis + p.nis;
        self.matches = l * self.matches + p.matches;
        let scale = self.nis / self.matches;
        self.scale = if scale > 1.0 && scale.is_finite() {
            scale
        } else {
            1.0
        };
        // A NaN statistic fails both comparisons: no widening.
        let t = nees(&self.var, self.pull);
        let share = match offset {
            Offset::Tested => {
                let limit = if self.widen == [0.0; 6] {
                    DRIFT_LIMIT
                } else {
                    DRIFT_CLEAR
                };
                if t > limit * self.scale {
                    1.0
                } else {
                    0.0
                }
            }
            Offset::Estimated => 1.0 - 3.0 / (t / self.scale),
        };
        self.widen = [0.0; 6];
        if share.is_nan() || share <= 0.0 {
            return;
        }
        if let Some(ji) = inverse(&self.info) {
            let d = mul_vec(&ji, self.pull);
            if d.iter().all(|v| v.is_finite()) {
                self.widen = outer(d).map(|w| share * w);
            }
        }
    }

    /// `cov` scaled by the innovations' scale, with the offset the window
    /// points to if the test fails.
    pub fn widened(&self, cov: &Sym) -> Sym {
        let mut out = *cov;
        for (o, w) in out.iter_mut().zip(&self.widen) {
            *o = self.scale * *o + *w;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pull for a bearing from the origin to a landmark at `(lx, ly)`,
    /// innovation `e`, σ² `var`.
    fn bearing(lx: f32, ly: f32, e: f32, var: f32) -> Pull {
        let r2 = lx * lx + ly * ly;
        let h = [ly / r2, -lx / r2, -1.0];
        let i = outer(h);
        Pull {
            gradient: [h[0] * e / var, h[1] * e / var, h[2] * e / var],
            info: [
                i[0] / var,
                i[1] / var,
                i[2] / var,
                i[3] / var,
                i[4] / var,
                i[5] / var,
            ],
            nis: e * e / var,
            matches: 1.0,
        }
    }

    #[test]
    fn innovations_that_keep_pointing_one_way_widen_the_covariance() {
        let var = 0.035f32 * 0.035;
        let prior = [1e-3, 0.0, 0.0, 1e-3, 0.0, 1e-5];
        let lms = [(20.0, 5.0), (-10.0, 15.0), (3.0, -25.0), (-18.0, -9.0)];
        // Innovations of alternating sign at each landmark: no steady pull.
        let mut d = Drift::NONE;
        for k in 0..200 {
            let (lx, ly) = lms[k % 4];
            let e = if (k / 4) % 2 == 0 { 0.03 } else { -0.03 };
            d.add(&bearing(lx, ly, e, var), &prior, Offset::Tested);
        }
        assert_eq!(d.widened(&prior), prior);
        // A track half a metre off in x: each bearing's innovation is what
        // the offset gives, `h · b`.
        let mut d = Drift::NONE;
        for k in 0..200 {
            let (lx, ly) = lms[k % 4];
            let r2 = lx * lx + ly * ly;
            d.add(&bearing(lx, ly, 0.5 * ly / r2, var), &prior, Offset::Tested);
        }
        let w = d.widened(&prior);
        assert!((w[0] - prior[0] - 0.25).abs() < 0.02, "{w:?}");
        assert!(w[3] - prior[3] < 0.01, "{w:?}");
    }

    #[test]
    fn with_colours_only_the_offset_is_reported_by_its_estimated_share() {
        let var = 0.035f32 * 0.035;
        let prior = [1e-3, 0.0, 0.0, 1e-3, 0.0, 1e-5];
        let lms = [(20.0, 5.0), (-10.0, 15.0), (3.0, -25.0), (-18.0, -9.0)];
        let off = |b: f32, offset: Offset| {
            let mut d = Drift::NONE;
            for k in 0..200 {
                let (lx, ly) = lms[k % 4];
                let r2 = lx * lx + ly * ly;
                d.add(&bearing(lx, ly, b * ly / r2, var), &prior, offset);
            }
            d
        };
        // A metre off: the test is far past any limit, and nearly all of
        // `δ δᵀ` is the offset's.
        let w = off(1.0, Offset::Estimated).widened(&prior);
        assert!((w[0] - prior[0] - 1.0).abs() < 0.05, "{w:?}");
        // An offset the 99 % test does not see: reported in part, its
        // estimated share `1 − 3 / T` of `δ δᵀ`.
        let b = 0.2;
        assert_eq!(off(b, Offset::Tested).widened(&prior), prior);
        let d = off(b, Offset::Estimated);
        let t = nees(&d.var, d.pull) / d.scale;
        assert!(t > 3.0 && t < DRIFT_LIMIT, "{t}");
        let delta = mul_vec(&inverse(&d.info).unwrap(), d.pull);
        let w = d.widened(&prior);
        let want = (1.0 - 3.0 / t) * delta[0] * delta[0];
        assert!(
            ((w[0] - prior[0]) / want - 1.0).abs() < 1e-3,
            "{w:?} {want}"
        );
        // No steady pull: nothing.
        let mut d = Drift::NONE;
        for k in 0..200 {
            let (lx, ly) = lms[k % 4];
            let e = if (k / 4) % 2 == 0 { 0.03 } else { -0.03 };
            d.add(&bearing(lx, ly, e, var), &prior, Offset::Estimated);
        }
        assert_eq!(d.widened(&prior), prior);
    }

    #[test]
    fn innovations_wider_than_their_model_scale_the_covariance() {
        let var = 0.035f32 * 0.035;
        let prior = [1e-3, 0.0, 0.0, 1e-3, 0.0, 1e-5];
        let lms = [(20.0, 5.0), (-10.0, 15.0), (3.0, -25.0), (-18.0, -9.0)];
        // Twice the modelled σ, signs alternating at each landmark (no
        // steady pull): the covariance is scaled by the normalised
        // innovations, four.
        let mut d = Drift::NONE;
        for k in 0..400 {
            let (lx, ly) = lms[k % 4];
            let e = if (k / 4) % 2 == 0 { 0.07 } else { -0.07 };
            d.add(&bearing(lx, ly, e, var), &prior, Offset::Tested);
        }
        let w = d.widened(&prior);
        assert!((w[0] / prior[0] - 4.0).abs() < 0.1, "{w:?}");
        assert!((w[5] / prior[5] - 4.0).abs() < 0.1, "{w:?}");
        // Innovations inside their model never narrow it.
        let mut d = Drift::NONE;
        for k in 0..400 {
            let (lx, ly) = lms[k % 4];
            let e = if (k / 4) % 2 == 0 { 0.01 } else { -0.01 };
            d.add(&bearing(lx, ly, e, var), &prior, Offset::Tested);
        }
        assert_eq!(d.widened(&prior), prior);
    }
}
