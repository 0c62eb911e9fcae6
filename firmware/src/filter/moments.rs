//! The moments of the weights: the estimate (weighted mean, circular mean
//! heading, covariance) and the effective sample size as sums over the
//! particles, taken block by block about each block's largest log-weight and
//! rescaled as the running largest grows ([`Moments`]), in [`LANES`]
//! interleaved lanes added in a fixed order, so every target computes the
//! same bits.

use super::lanes::{self, BLOCK, LANES, MOMENTS};
use super::{Arith, Estimate, ParticleFilter};
use crate::math::{self, kernel};
use crate::model::Pose;

impl<const N: usize, A: Arith> ParticleFilter<N, A> {
    /// Effective sample size of the current weights.
    pub fn n_eff(&self) -> f32 {
        A::ess(&self.logw[..self.len], None, 0.0)
    }

    /// The estimate the filter reports: while the cloud is concentrated the
    /// refined one ([`Self::is_refined`]: a Gauss–Newton step on the
    /// detections, see the refinement module, its covariance widened when
    /// its innovations say it is off), else the cloud's moments
    /// ([`Self::cloud_estimate`]): the weighted mean pose (circular mean
    /// heading), covariance and effective sample size.
    ///
    /// The cloud's moments after an update are those its weighing pass computed
    /// (before any resampling: resampling draws from the same belief and
    /// only adds sampling noise); after anything that moves the particles
    /// it is computed afresh in one pass.
    pub fn estimate(&self) -> Estimate {
        match self.track {
            Some(e) => Estimate {
                cov: self.drift.widened(&e.cov),
                ..e
            },
            None => self.cloud_estimate(),
        }
    }

    /// The estimate of the current weighted set, computed now.
    pub(super) fn fresh_estimate(&self) -> Estimate {
        let n = self.len;
        if n == 0 {
            return Estimate {
                pose: Pose::ORIGIN,
                cov: [f32::INFINITY, 0.0, 0.0, f32::INFINITY, 0.0, f32::INFINITY],
                n_eff: 0.0,
            };
        }
        let origin = self.origin();
        let mut moments = Moments::EMPTY;
        let mut view = A::Views::default();
        let mut start = 0;
        while start < n {
            let len = BLOCK.min(n - start);
            let r = start..start + len;
            let lanes = (&self.x[r.clone()], &self.y[r.clone()], &self.th[r.clone()]);
            let (bmax, sums) = A::estimate_block(lanes, &self.logw[r], &mut view, origin);
            moments.add_block(bmax, sums);
            start += len;
        }
        moments.estimate(origin)
    }

    /// The point the estimate's moments are taken about: particle 0 (small
    /// `f32` sums; heading residuals wrapped about its heading).
    pub(super) fn origin(&self) -> Pose {
        Pose {
            x: A::pos_f32(self.x[0]),
            y: A::pos_f32(self.y[0]),
            theta: A::angle_f32(self.th[0]),
        }
    }
}

/// The estimate's sums over one block, with weights `exp(v − vmax)`:
/// `[Σw, Σw², Σw·dx, Σw·dy, Σw·dθ, Σw·dx², Σw·dx·dy, Σw·dx·dθ, Σw·dy²,
/// Σw·dy·dθ, Σw·dθ², Σw·cos θ, Σw·sin θ]`, the `d`s about `origin` (heading
/// residuals wrapped). `v`, `xs`, `ys`, `ts` hold the block's particles;
/// `c`, `s` their heading unit vectors, finite past the block's end too.
/// Particle `k` goes to lane `k mod LANES`; lanes are summed last, in order.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn block_moments(
    v: &[f32],
    vmax: f32,
    xs: &[f32],
    ys: &[f32],
    ts: &[f32],
    c: &[f32; BLOCK],
    s: &[f32; BLOCK],
    origin: Pose,
) -> [f32; MOMENTS] {
    let len = v.len().min(BLOCK);
    let p = BlockParticles {
        v: &v[..len],
        xs: &xs[..len],
        ys: &ys[..len],
        ts: &ts[..len],
        c,
        s,
    };
    let acc = lanes::moment_lanes(&p, vmax, origin);
    let mut out = [0.0f32; MOMENTS];
    for (o, a) in out.iter_mut().zip(&acc) {
        *o = ((a[0] + a[1]) + a[2]) + a[3];
    }
    out
}

/// One block's particles as [`block_moments`] reads them.
pub(super) struct BlockParticles<'a> {
    pub(super) v: &'a [f32],
    pub(super) xs: &'a [f32],
    pub(super) ys: &'a [f32],
    pub(super) ts: &'a [f32],
    pub(super) c: &'a [f32; BLOCK],
    pub(super) s: &'a [f32; BLOCK],
}

/// Particle `k`'s weight `exp(v − vmax)` for the moments.
#[inline(always)]
pub(super) fn moment_weight(p: &BlockParticles, k: usize, vmax: f32) -> f32 {
    kernel::exp_neg(p.v[k] - vmax)
}

/// Particle `k`'s offsets from `origin` for the moments (heading wrapped),
/// `+0` unless `live`: a weightless particle adds nothing, even if it left
/// the plane. (The host masks, branch-free; the Cortex-M branches once for
/// all three before it gets here: see [`lanes::moment_lanes`].)
#[inline(always)]
pub(super) fn moment_offsets(
    p: &BlockParticles,
    k: usize,
    live: bool,
    origin: Pose,
) -> (f32, f32, f32) {
    (
        kernel::keep_if(live, p.xs[k] - origin.x),
        kernel::keep_if(live, p.ys[k] - origin.y),
        kernel::keep_if(live, kernel::wrap(p.ts[k] - origin.theta)),
    )
}

/// Per-lane sums of the [`block_moments`] terms: lane `l` of moment `j` is
/// the sum of `term_j(k)` over the block's `k ≡ l (mod LANES)` in
/// increasing `k`.
pub(super) type MomentLanes = [[f32; LANES]; MOMENTS];

/// The estimate's sums ([`block_moments`]) over the particles so far, with
/// weights `exp(v − m)` for the largest `v` seen, `m`; and the weighing
/// pass's `Σ exp(logw + ll / D)` (augmented MCL's likelihood average).
#[derive(Clone, Copy, Debug)]
pub(super) struct Moments {
    pub(super) m: f32,
    pub(super) s: [f32; MOMENTS],
    pub(super) track: f32,
}

impl Moments {
    pub(super) const EMPTY: Moments = Moments {
        m: f32::NEG_INFINITY,
        s: [0.0; MOMENTS],
        track: 0.0,
    };

    /// Adds a block's sums taken about its own largest `bmax`, rescaling
    /// whichever side has the smaller maximum (`Σw²` by the square).
    pub(super) fn add_block(&mut self, bmax: f32, mut b: [f32; MOMENTS]) {
        if bmax.is_nan() || bmax == f32::NEG_INFINITY {
            return; // nothing in this block carries weight
        }
        let scale = |s: &mut [f32; MOMENTS], f: f32| {
            for (j, v) in s.iter_mut().enumerate() {
                *v *= if j == 1 { f * f } else { f };
            }
        };
        if bmax > self.m {
            scale(&mut self.s, kernel::exp_neg(self.m - bmax));
            self.m = bmax;
        } else {
            scale(&mut b, kernel::exp_neg(bmax - self.m));
        }
        for (s, b) in self.s.iter_mut().zip(&b) {
            *s += *b;
        }
    }

    /// Effective sample size `(Σw)² / Σw²` (NaN when nothing has weight).
    pub(super) fn n_eff(&self) -> f32 {
        self.s[0] * self.s[0] / self.s[1]
    }

    pub(super) fn estimate(&self, origin: Pose) -> Estimate {
        let [sw, _, sx, sy, st, sxx, sxy, sxt, syy, syt, stt, sc, ss] = self.s;
        let (mx, my, mt) = (sx / sw, sy / sw, st / sw);
        let c = [
            sxx / sw - mx * mx,
            sxy / sw - mx * my,
            sxt / sw - mx * mt,
            syy / sw - my * my,
            syt / sw - my * mt,
            stt / sw - mt * mt,
        ];
        // Variances cannot be negative; rounding can make them so.
        let c = [
            kernel::max(c[0], 0.0),
            c[1],
            c[2],
            kernel::max(c[3], 0.0),
            c[4],
            kernel::max(c[5], 0.0),
        ];
        Estimate {
            pose: Pose {
                x: origin.x + mx,
                y: origin.y + my,
                theta: math::atan2(ss, sc),
            },
            cov: c,
            n_eff: self.n_eff(),
        }
    }
}
