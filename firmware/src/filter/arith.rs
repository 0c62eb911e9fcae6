//! The filter's arithmetic: what a particle's lanes hold and the
//! per-particle kernels over them, chosen by one type parameter.
//!
//! [`ParticleFilter<N, A>`](super::ParticleFilter) is one algorithm over
//! an [`Arith`]: the lanes (x, y, heading) are `A::Pos` and `A::Angle`,
//! and the per-particle seam — the motion step of `predict`, the weighing
//! pass's log-likelihoods, the block views the moments read — goes through
//! `A`. [`Float`] (the default) stores `f32` and its kernels are the float
//! code itself: a view is a borrow, a kernel the loop it always was, so it
//! compiles to the float filter's instructions.
//!
//! The parts that run once a step or once a block (the estimate's moments,
//! the refinement, tempering control, pruning, the camera terms) stay in
//! `f32` and read the lanes through [`Arith::views`] (for `Float` a borrow;
//! for another arithmetic a conversion into a block buffer).
//!
//! # Examples
//!
//! ```
//! use firmware::filter::{Arith, Float};
//! assert_eq!(Float::pos_f32(Float::pos(1.5)), 1.5);
//! ```

use super::measurement::{block_log_likelihoods, BlockBuf, Pass};
use crate::map::Map;
use crate::math::kernel;
use crate::sampling;
use core::fmt::Debug;

mod fixed;
pub use fixed::{Fixed, I16F16};
/// The fixed-point formats' limits and integer kernels.
pub mod fixed_point {
    pub use super::fixed::{
        atan2_turns, sin_cos_q14, sin_cos_q14_fine, MAX_SIGMA_M, MAX_SIGMA_RAD, MAX_STEP_M, RANGE_M,
    };
}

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
    /// The arithmetic's name on the command line and the wire.
    const NAME: &'static str;
    /// Position zero.
    const POS_ZERO: Self::Pos;
    /// Heading zero.
    const ANGLE_ZERO: Self::Angle;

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

    /// One block's log-likelihoods into `buf.ll` and heading unit vectors
    /// into `buf.c`, `buf.s`: the lanes (`xs`, `ys`, `ts`) and their `f32`
    /// views (`v`) of the same block.
    ///
    /// (The trait is sealed: only this crate calls and implements this, so
    /// its crate-private argument types are not part of the public API.)
    #[allow(clippy::too_many_arguments, private_interfaces)]
    #[doc(hidden)]
    fn block_log_likelihoods<const L: usize>(
        xs: &[Self::Pos],
        ys: &[Self::Pos],
        ts: &[Self::Angle],
        v: (&[f32], &[f32], &[f32]),
        pass: &Pass,
        prep: &Self::Prepared,
        map: &Map<L>,
        buf: &mut BlockBuf,
    );
}

/// IEEE `f32` lanes: the float filter.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Float;

impl sealed::Sealed for Float {}

impl Arith for Float {
    type Pos = f32;
    type Angle = f32;
    type Views = ();
    type Prepared = ();
    const NAME: &'static str = "float";
    const POS_ZERO: f32 = 0.0;
    const ANGLE_ZERO: f32 = 0.0;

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
    fn views<'a>(
        xs: &'a [f32],
        ys: &'a [f32],
        ts: &'a [f32],
        _: &'a mut (),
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
    fn block_log_likelihoods<const L: usize>(
        _: &[f32],
        _: &[f32],
        _: &[f32],
        (xs, ys, ts): (&[f32], &[f32], &[f32]),
        pass: &Pass,
        _: &(),
        map: &Map<L>,
        buf: &mut BlockBuf,
    ) {
        block_log_likelihoods(xs, ys, ts, pass, map, buf);
    }

    #[inline(always)]
    #[allow(private_interfaces)]
    fn prepare(_: &Pass) {}
}
