//! The filter's arithmetic: what a particle's lanes hold and the
//! per-particle kernels over them, chosen by one type parameter.
//!
//! [`ParticleFilter<N, A>`](super::ParticleFilter) is one algorithm over
//! an [`Arith`]: the lanes (x, y, heading) are `A::Pos` and `A::Angle`, the
//! log-weights `A::LogW`, and the per-particle seam — the motion step of
//! `predict`, a block of the weighing pass (log-likelihoods and the moments
//! of the updated weights), the estimate's block sums, the effective sample
//! size, applying a (tempered) update, and resampling's linear weights and
//! counts — goes through `A`. [`Float`] (the default) stores `f32` and its
//! kernels are the float code itself: a view is a borrow, a kernel the loop
//! it always was, so it compiles to the float filter's instructions.
//!
//! The parts that run once a step or once a block (adding up the blocks'
//! moments and the estimate from them, the refinement, tempering control,
//! pruning, the camera terms) stay in `f32` and read the lanes through
//! [`Arith::views`] (for `Float` a borrow; for another arithmetic a
//! conversion into a block buffer).
//!
//! # Examples
//!
//! ```
//! use firmware::filter::{Arith, Float};
//! assert_eq!(Float::pos_f32(Float::pos(1.5)), 1.5);
//! ```

use super::config::Resampler;
use super::lanes::{self, lane_sums2, max_of, BLOCK, MOMENTS};
use super::measurement::{self, BlockBuf, Pass, WeighedBlock};
use super::moments::block_moments;
use crate::map::Map;
use crate::math::kernel;
use crate::model::Pose;
use crate::sampling;
use core::fmt::Debug;
use rand_core::Rng;

mod fixed;
pub use fixed::{Fixed, I16F16};
/// The fixed-point formats' limits and integer kernels.
pub mod fixed_point {
    pub use super::fixed::{
        atan2_f32, atan2_turns, innovation_sq16, sin_cos_q14, sin_cos_q14_fine, MAX_SIGMA_M,
        MAX_SIGMA_RAD, MAX_STEP_M, RANGE_M,
    };
}

/// Fractional bits of [`Arith::normal_terms`]'s integers (in match-weight
/// units).
pub(crate) const NORMAL_FRAC: u32 = 32;

mod sealed {
    pub trait Sealed {}
}

/// One motion step of `predict`, prepared once: the measured motion, its
/// noise's standard deviations, the integration's heading fraction and the
/// step's noise key.
#[derive(Clone, Copy, Debug)]
pub struct MotionStep {
    /// Distance travelled, metres.
    pub d: f32,
    /// Heading change, radians.
    pub r: f32,
    /// σ of the distance, metres.
    pub sd: f32,
    /// σ of the heading change, radians.
    pub sr: f32,
    /// The fraction of the heading change the step travels along (0: Euler,
    /// ½: midpoint).
    pub half: f32,
    /// The step's noise key ([`sampling::hashed_normals`]).
    pub key: u32,
}

/// An arithmetic for the particle lanes (sealed: [`Float`] and the
/// fixed-point one).
pub trait Arith: sealed::Sealed + Copy + Clone + Debug + Default + PartialEq + 'static {
    /// A position lane's element.
    type Pos: Copy + Debug + PartialEq;
    /// A heading lane's element.
    type Angle: Copy + Debug + PartialEq;
    /// Room for one block's `f32` views ([`Self::views`]).
    type Views: Default;
    /// A weighing pass's detections as the kernels want them, prepared once
    /// a pass.
    type Prepared;
    /// A log-weight.
    type LogW: Copy + Debug + PartialEq;
    /// The arithmetic's name on the command line and the wire.
    const NAME: &'static str;
    /// Position zero.
    const POS_ZERO: Self::Pos;
    /// Heading zero.
    const ANGLE_ZERO: Self::Angle;
    /// Log-weight zero (the largest after an update).
    const LOGW_ZERO: Self::LogW;
    /// The refinement's Gauss–Newton update stops iterating once a step
    /// moves the position by less than this (`|dx| + |dy|`, metres; the
    /// heading enters a bearing linearly, so its step needs no second
    /// look). `Float` 0: every one of the refinement's `ITERATIONS` (3), as
    /// tuned. `Fixed` 5 cm: what another iteration would correct is
    /// the bearings' second-order term, `s² / 2r²` for a step `s` at range
    /// `r` (3·10⁻⁴ rad at 2 m, a hundredth of the default 2° σ), and each
    /// iteration costs the Cortex-M0 ~50 000 soft-float instructions at
    /// ten detections.
    const CONVERGED_M: f32;
    /// Whether the refinement's per-step `f32` work may be regrouped into
    /// fewer operations, rounding differently (`h·s` once for a bearing's
    /// `s·h hᵀ` and its gradient; a known id's observed information as
    /// one scaled `h hᵀ`, not `a·h hᵀ + (b h)(b h)ᵀ`). `Float` false: its
    /// bits as tuned (the goldens), where an FPU does an operation in a
    /// cycle. `Fixed` true: on the Cortex-M0 each soft-float operation
    /// costs ~75 instructions, and the refinement's are most of what is
    /// left per step.
    const FEWER_F32_OPS: bool;
    /// Whether the refinement sums its Gauss–Newton normal equations in
    /// integers where [`Self::normal_terms`] can (`Fixed`), or adds every
    /// bearing in `f32` as tuned (`Float`: its bits, the goldens).
    #[doc(hidden)]
    const INTEGER_NORMAL: bool;
    /// A refinement target (landmark, bearing and match weight) as
    /// [`Self::normal_terms`] reads it, converted once an update (for
    /// `Float` nothing: its `f32` code reads the target itself).
    #[doc(hidden)]
    type RefTarget: Copy + Debug + Default;
    /// The refinement's pose as [`Self::normal_terms`] reads it, converted
    /// once a Gauss–Newton iterate.
    #[doc(hidden)]
    type RefAt: Copy + Debug;

    /// Whether `v` metres is a position the lanes can hold (finite and in
    /// range). Everything from outside is checked with this first.
    fn pos_fits(v: f32) -> bool;
    /// Whether the lanes can take this motion step (odometry and noise in
    /// range; it is finite).
    fn motion_fits(m: &MotionStep) -> bool;
    /// `v` metres as a position (saturating outside the range; callers
    /// check [`Self::pos_fits`] first).
    fn pos(v: f32) -> Self::Pos;
    /// A position in metres.
    fn pos_f32(p: Self::Pos) -> f32;
    /// `v` radians as a heading (wrapped).
    fn angle(v: f32) -> Self::Angle;
    /// A heading in radians, in `[-π, π]`.
    fn angle_f32(a: Self::Angle) -> f32;
    /// A log-weight in nats.
    fn logw_f32(w: Self::LogW) -> f32;
    /// `atan2(y, x)`, radians: the refinement's bearings, a few hundred a
    /// step (for `Float` [`math::atan2`](crate::math::atan2) itself; for
    /// `Fixed` an integer CORDIC within 1 µrad of it, where a soft-float
    /// `atan2` costs the M0 ~2 300 instructions).
    fn atan2(y: f32, x: f32) -> f32;
    /// `e^x` for `x ≤ 0`: the refinement's match weights, a few dozen a
    /// step (for `Float` [`kernel::exp_neg`] itself; for `Fixed` the
    /// weights' integer `exp` on `x` in Q12 nats, within 1.6·10⁻⁴
    /// relative plus 10⁻⁹ and 0 from 31 nats on, where a soft-float `exp`
    /// costs the M0 ~2 500 instructions).
    fn exp_neg(x: f32) -> f32;
    /// [`Self::RefTarget`] of landmark `(lx, ly)`, bearing `z` and match
    /// weight `w` (in `[0, 1]`).
    #[doc(hidden)]
    fn ref_target(lx: f32, ly: f32, z: f32, w: f32) -> Self::RefTarget;
    /// [`Self::RefAt`] of the pose `p`.
    #[doc(hidden)]
    fn ref_at(p: Pose) -> Self::RefAt;
    /// One bearing's terms of the refinement's Gauss–Newton normal
    /// equations at `at`, in integers: the information's upper triangle,
    /// the gradient and `w e²`, in Q32 of the match weight (the refinement
    /// sums them and multiplies by `1/σ²` once an iterate); `None` where the
    /// refinement's `f32` code is to add the bearing (for `Float` always:
    /// its bits as tuned; for `Fixed` outside the integers' ranges,
    /// `arith/fixed/normal.rs`). Where a soft-float operation costs the
    /// Cortex-M0 ~75 instructions, a bearing's ~28 of them and its `atan2`
    /// were most of the refinement.
    #[doc(hidden)]
    fn normal_terms(at: &Self::RefAt, t: &Self::RefTarget) -> Option<[i64; 10]>;
    /// The wrapped innovation of `t`'s bearing at `at`, radians, where the
    /// arithmetic has an integer one (`Fixed`: the same CORDIC as
    /// [`Self::normal_terms`]); `None`: the refinement's `f32` code
    /// computes it (`Float` always, its bits as tuned).
    #[doc(hidden)]
    fn ref_innovation(at: &Self::RefAt, t: &Self::RefTarget) -> Option<f32>;
    /// One of [`Self::normal_terms`]' sums as an `f32` (`v · 2^−NORMAL_FRAC`).
    #[doc(hidden)]
    fn normal_f32(v: i64) -> f32 {
        v as f32 * (1.0 / (1u64 << NORMAL_FRAC) as f32)
    }

    /// One block's lanes as `f32` slices (for `Float` the lanes themselves).
    #[allow(clippy::type_complexity)]
    #[doc(hidden)]
    fn views<'a>(
        xs: &'a [Self::Pos],
        ys: &'a [Self::Pos],
        ts: &'a [Self::Angle],
        buf: &'a mut Self::Views,
    ) -> (&'a [f32], &'a [f32], &'a [f32]);

    /// Moves every particle by the step's motion plus its hashed noise.
    #[doc(hidden)]
    fn predict(xs: &mut [Self::Pos], ys: &mut [Self::Pos], ts: &mut [Self::Angle], m: MotionStep);

    /// The pass's detections and constants for [`Self::block_log_likelihoods`].
    #[allow(private_interfaces)]
    #[doc(hidden)]
    fn prepare(pass: &Pass) -> Self::Prepared;

    /// [`ParticleFilter::log_likelihoods`](super::ParticleFilter)'s block
    /// (a progressive-correction stage): the lanes' log-likelihoods into
    /// `out`, as the arithmetic's log-likelihood bits (`f32` bits for
    /// `Float`; `-inf` / the least for a particle that carries no weight).
    ///
    /// (The trait is sealed: only this crate calls and implements this, so
    /// its crate-private argument types are not part of the public API.)
    #[allow(
        clippy::too_many_arguments,
        clippy::type_complexity,
        private_interfaces
    )]
    #[doc(hidden)]
    fn ll_block<const L: usize>(
        lanes: (&[Self::Pos], &[Self::Pos], &[Self::Angle]),
        out: &mut [u32],
        pass: &Pass,
        prep: &Self::Prepared,
        map: &Map<L>,
        buf: &mut BlockBuf<L>,
        view: &mut Self::Views,
    );

    /// One block of the weighing pass: the log-likelihoods into `out` (as
    /// [`Self::ll_block`]), and the moments of the updated weights
    /// `exp(ws + ll)` about the block's largest `ws + ll` (with
    /// `track = Some(1 / D)`, also `Σ exp(ws + ll / D)`), about `origin`.
    #[allow(
        clippy::too_many_arguments,
        clippy::type_complexity,
        private_interfaces
    )]
    #[doc(hidden)]
    fn weigh_block<const L: usize>(
        lanes: (&[Self::Pos], &[Self::Pos], &[Self::Angle]),
        ws: &[Self::LogW],
        out: &mut [u32],
        pass: &Pass,
        prep: &Self::Prepared,
        map: &Map<L>,
        buf: &mut BlockBuf<L>,
        view: &mut Self::Views,
        origin: Pose,
        track: Option<f32>,
    ) -> WeighedBlock;

    /// One block's largest log-weight and moment sums of `exp(ws − max)`
    /// about `origin` (the estimate of the current weights).
    #[allow(clippy::type_complexity)]
    #[doc(hidden)]
    fn estimate_block(
        lanes: (&[Self::Pos], &[Self::Pos], &[Self::Angle]),
        ws: &[Self::LogW],
        view: &mut Self::Views,
        origin: Pose,
    ) -> (f32, [f32; MOMENTS]);

    /// Effective sample size of `logw + beta × ll` (`ll`: the scratch's
    /// log-likelihood bits; `None` means none).
    #[doc(hidden)]
    fn ess(logw: &[Self::LogW], ll: Option<&[u32]>, beta: f32) -> f32;

    /// `Σ exp(logw)` (the largest log-weight is 0).
    #[doc(hidden)]
    fn linear_mass(logw: &[Self::LogW]) -> f32;

    /// The log-weights as the `f32` that [`Self::ess`] reads them as
    /// (`None` where it does not: its bounds do not apply).
    #[doc(hidden)]
    #[allow(unused_variables)]
    fn float_log_weights(logw: &[Self::LogW]) -> Option<&[f32]> {
        None
    }

    /// `logw ← (logw + ll) − m`, `m` the largest `logw + ll` (the weighing
    /// pass's `moments.m`).
    #[doc(hidden)]
    fn apply_full(logw: &mut [Self::LogW], ll: &[u32], m: f32);

    /// `logw ← logw + beta × ll`, then shifted so the largest is 0.
    #[doc(hidden)]
    fn apply(logw: &mut [Self::LogW], ll: &[u32], beta: f32);

    /// The log-weights turned into linear weights in place (largest the
    /// arithmetic's one), for [`Self::replication_counts`].
    #[doc(hidden)]
    fn linear_weights(logw: &mut [Self::LogW]);

    /// [`replication_counts`](super::replication_counts) on the linear
    /// weights [`Self::linear_weights`] left in `w` (which it may
    /// overwrite, as the residual scheme does).
    #[doc(hidden)]
    fn replication_counts<R: Rng + ?Sized>(
        scheme: Resampler,
        w: &mut [Self::LogW],
        rng: &mut R,
        counts: &mut [u32],
        n_out: usize,
    );
}

/// IEEE `f32` lanes: the float filter.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Float;

impl sealed::Sealed for Float {}

/// The float weighing pass's block arrays, allocated once a pass (the
/// lanes need no views).
#[doc(hidden)]
pub struct FloatScratch {
    a: [f32; BLOCK],
    b: [f32; BLOCK],
}

impl Default for FloatScratch {
    fn default() -> Self {
        FloatScratch {
            a: [0.0; BLOCK],
            b: [0.0; BLOCK],
        }
    }
}

impl Arith for Float {
    type Pos = f32;
    type Angle = f32;
    type Views = FloatScratch;
    type Prepared = ();
    type LogW = f32;
    const NAME: &'static str = "float";
    const POS_ZERO: f32 = 0.0;
    const ANGLE_ZERO: f32 = 0.0;
    const LOGW_ZERO: f32 = 0.0;
    const CONVERGED_M: f32 = 0.0;
    const FEWER_F32_OPS: bool = false;
    const INTEGER_NORMAL: bool = false;
    type RefTarget = ();
    type RefAt = ();

    #[inline(always)]
    fn pos_fits(v: f32) -> bool {
        v.is_finite()
    }
    #[inline(always)]
    fn motion_fits(_: &MotionStep) -> bool {
        true
    }
    #[inline(always)]
    fn pos(v: f32) -> f32 {
        v
    }
    #[inline(always)]
    fn pos_f32(p: f32) -> f32 {
        p
    }
    #[inline(always)]
    fn angle(v: f32) -> f32 {
        v
    }
    #[inline(always)]
    fn angle_f32(a: f32) -> f32 {
        a
    }
    #[inline(always)]
    fn logw_f32(w: f32) -> f32 {
        w
    }
    #[inline(always)]
    fn atan2(y: f32, x: f32) -> f32 {
        crate::math::atan2(y, x)
    }
    #[inline(always)]
    fn exp_neg(x: f32) -> f32 {
        kernel::exp_neg(x)
    }
    #[inline(always)]
    fn ref_target(_: f32, _: f32, _: f32, _: f32) {}
    #[inline(always)]
    fn ref_at(_: Pose) {}
    #[inline(always)]
    fn normal_terms(_: &(), _: &()) -> Option<[i64; 10]> {
        None
    }
    #[inline(always)]
    fn ref_innovation(_: &(), _: &()) -> Option<f32> {
        None
    }

    #[inline(always)]
    fn views<'a>(
        xs: &'a [f32],
        ys: &'a [f32],
        ts: &'a [f32],
        _: &'a mut FloatScratch,
    ) -> (&'a [f32], &'a [f32], &'a [f32]) {
        (xs, ys, ts)
    }

    #[inline(always)]
    fn predict(xs: &mut [f32], ys: &mut [f32], ths: &mut [f32], m: MotionStep) {
        let MotionStep {
            d,
            r,
            sd,
            sr,
            half,
            key,
        } = m;
        for (i, ((x, y), th)) in xs
            .iter_mut()
            .zip(ys.iter_mut())
            .zip(ths.iter_mut())
            .enumerate()
        {
            let (n1, n2) = sampling::hashed_normals(key, i as u32);
            let dd = d + sd * n1;
            let dr = r + sr * n2;
            let (s, c) = kernel::sin_cos(*th + half * dr);
            *x += dd * c;
            *y += dd * s;
            *th = kernel::wrap(*th + dr);
        }
    }

    #[inline(always)]
    #[allow(private_interfaces)]
    fn prepare(_: &Pass) {}

    #[inline(always)]
    #[allow(private_interfaces)]
    fn ll_block<const L: usize>(
        lanes: (&[f32], &[f32], &[f32]),
        out: &mut [u32],
        pass: &Pass,
        _: &(),
        map: &Map<L>,
        buf: &mut BlockBuf<L>,
        _: &mut FloatScratch,
    ) {
        measurement::ll_block(lanes, out, pass, map, buf);
    }

    #[inline(always)]
    #[allow(private_interfaces)]
    fn weigh_block<const L: usize>(
        lanes: (&[f32], &[f32], &[f32]),
        ws: &[f32],
        out: &mut [u32],
        pass: &Pass,
        _: &(),
        map: &Map<L>,
        buf: &mut BlockBuf<L>,
        scratch: &mut FloatScratch,
        origin: Pose,
        track: Option<f32>,
    ) -> WeighedBlock {
        let (v, t) = (&mut scratch.a, &mut scratch.b);
        measurement::weigh_block(lanes, ws, out, pass, map, buf, (v, t), origin, track)
    }

    #[inline(always)]
    fn estimate_block(
        (xs, ys, ts): (&[f32], &[f32], &[f32]),
        ws: &[f32],
        scratch: &mut FloatScratch,
        origin: Pose,
    ) -> (f32, [f32; MOMENTS]) {
        let (c, s) = (&mut scratch.a, &mut scratch.b);
        for k in 0..ws.len() {
            (s[k], c[k]) = kernel::sin_cos(ts[k]);
        }
        let bmax = max_of(ws);
        (bmax, block_moments(ws, bmax, xs, ys, ts, c, s, origin))
    }

    #[inline(always)]
    fn ess(logw: &[f32], ll: Option<&[u32]>, beta: f32) -> f32 {
        lanes::ess(logw, ll, beta)
    }

    fn float_log_weights(logw: &[f32]) -> Option<&[f32]> {
        Some(logw)
    }

    #[inline(always)]
    fn linear_mass(logw: &[f32]) -> f32 {
        let (s, _) = lane_sums2(logw, kernel::exp_neg);
        s
    }

    #[inline(always)]
    fn apply_full(logw: &mut [f32], ll: &[u32], m: f32) {
        for (w, ll) in logw.iter_mut().zip(ll) {
            *w = (*w + f32::from_bits(*ll)) - m;
        }
    }

    #[inline(always)]
    fn apply(logw: &mut [f32], ll: &[u32], beta: f32) {
        for (w, ll) in logw.iter_mut().zip(ll) {
            *w += beta * f32::from_bits(*ll);
        }
        let m = max_of(logw);
        for w in logw.iter_mut() {
            *w -= m;
        }
    }

    #[inline(always)]
    fn linear_weights(logw: &mut [f32]) {
        let m = max_of(logw);
        for w in logw.iter_mut() {
            *w = kernel::exp_neg(*w - m);
        }
    }

    #[inline(always)]
    fn replication_counts<R: Rng + ?Sized>(
        scheme: Resampler,
        w: &mut [f32],
        rng: &mut R,
        counts: &mut [u32],
        n_out: usize,
    ) {
        super::resample::replication_counts(scheme, w, rng, counts, n_out);
    }
}
