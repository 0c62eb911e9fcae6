//! The fixed-point arithmetic ([`Fixed`]): integer lanes and integer
//! per-particle kernels, for cores without an FPU (a Cortex-M0, where every
//! `f32` operation is a software routine).
//!
//! | lane | format | range | resolution |
//! |---|---|---|---|
//! | x, y | [`I16F16`] (`fixed` crate) | ±[`RANGE_M`] = ±2 048 m accepted (the format holds ±32 768 m; a difference of two positions then stays under 2²⁸ bits, which the innovation kernel needs) | 2⁻¹⁶ m = 15.3 µm |
//! | heading | `u32` binary angle: a full turn is 2³² | wraps by itself | 2π / 2³² = 1.46 nrad |
//!
//! The kernels:
//!
//! - **predict**: the hashed Irwin–Hall noise as integer sums, the step in
//!   Q16 metres and binary-angle turns, `sin`/`cos` from a 4096-entry Q14
//!   table ([`sin_cos_q14`]); positions add with saturation, headings with
//!   wrap-around (free).
//! - **the weighing pass** (known-id detections): float's own generalised
//!   innovation (`sin² e` ahead, `2 − sin² e` behind:
//!   [`innovation_sq`](super::super::measurement::innovation_sq)) without
//!   `atan2` or a division ([`innovation_sq16`]): the measured direction's
//!   unit vector (the heading's from the sine table, interpolated, once a
//!   particle; rotated by each bearing's), the cross and dot products with
//!   the direction to the landmark (its offsets shifted to 16 bits by one
//!   shift a block and detection, [`innovation_sq_shifted`]), and `sin e =
//!   cross / |d|` by a table of `1 / |d|`; then the penalty `min(inv2var ·
//!   g, cap)` in Q12 nats by one multiply with the pass's constants
//!   ([`FixedPass`]; the cap is the
//!   floor, or without one, in a progressive-correction stage, float's
//!   `2 · inv2var`). Class-only detections and the camera terms run the
//!   float code on the lanes' `f32` views.
//! - **the refinement's bearings** ([`Arith::atan2`]): an integer CORDIC on
//!   the `f32`s' mantissas ([`atan2_f32`], within 1 µrad), not the
//!   soft-float `atan2`; and its Gauss–Newton normal equations and
//!   innovations from the targets and pose in the lanes' formats
//!   (`normal`: `Arith::normal_terms`, `Arith::ref_innovation`), the
//!   sums in `i64`, converted to `f32` once an iterate.
//! - **the weights** (`weights`): log-weights in Q12 nats (`i32`), the
//!   moments of the updated weights in integers (an integer `exp`, `i32`
//!   sums with per-block shifts), the effective sample size, applying an
//!   update (tempered or whole) and resampling's linear weights and
//!   cumulative sums (`u64`) in integers.
//!
//! What stays `f32`, once a block or a step: adding up the blocks' sums and
//! the estimate from them, tempering's control (the bisection for `β`),
//! the rest of the refinement (its covariances, the observed information,
//! the drift test), roughening, the camera terms (docs/BENCHMARKS.md, issue 14,
//! says what each costs on the M0).
//!
//! Out-of-range input is refused, never wrapped: a position beyond
//! [`RANGE_M`], an odometry step over [`MAX_STEP_M`] or a turn over π, a
//! motion noise σ over [`MAX_SIGMA_M`] / [`MAX_SIGMA_RAD`]
//! ([`FilterError::OutOfRange`](crate::filter::FilterError::OutOfRange)).

use super::super::config::Resampler;
use super::super::lanes::{BLOCK, MOMENTS};
use super::super::measurement::{block_log_likelihoods, BlockBuf, Pass, Target, WeighedBlock};
use super::{sealed, Arith, MotionStep};
use crate::geometry::wrap;
use crate::hal::MAX_DETECTIONS;
use crate::map::Map;
use crate::math::{self, PI, TAU};
use crate::model::Pose;
use crate::sampling;
pub use fixed::types::I16F16;
use rand_core::Rng;

mod normal;
mod weights;

/// Positions accepted, metres (either sign).
pub const RANGE_M: f32 = 2_048.0;
/// The largest odometry distance a step may carry, metres.
pub const MAX_STEP_M: f32 = 4.0;
/// The largest motion-noise σ of the distance, metres.
pub const MAX_SIGMA_M: f32 = 1.0;
/// The largest motion-noise σ of the heading change, radians.
pub const MAX_SIGMA_RAD: f32 = 0.9;

/// Binary-angle turns per radian.
const TURNS_PER_RAD: f32 = 4_294_967_296.0 / TAU;
/// A quarter turn.
const QUARTER: u32 = 1 << 30;
/// Fractional bits of the per-particle log-likelihood sums (Q12 nats).
const LL_FRAC: u32 = 12;
/// Detections whose penalties [`MAX_PENALTY`] lets one `i32` sum: 64, the
/// largest detection capacity. Its own constant, not
/// [`MAX_DETECTIONS`]: a board built with fewer detections a step
/// (`max-detections-16`) clamps to the same cap, so its bits are the
/// 64-detection build's.
const PENALTY_TERMS: usize = 64;
const _: () = assert!(MAX_DETECTIONS <= PENALTY_TERMS);
/// The largest penalty of one detection, nats: [`PENALTY_TERMS`] of them
/// fit an `i32` in Q12.
const MAX_PENALTY: f32 = (1u64 << 31) as f32 / (1u32 << LL_FRAC) as f32 / PENALTY_TERMS as f32;
/// CORDIC steps ([`atan2_turns`]): the last rotates by atan(2⁻¹²),
/// 0.24 mrad, about the bearing's worst error.
const CORDIC_STEPS: usize = 13;
/// CORDIC steps of the once-a-step bearings ([`atan2_f32`]): the last
/// rotates by atan(2⁻²¹), 0.48 µrad, about `f32`'s resolution at π.
const FINE_STEPS: usize = 22;

/// Fixed-point lanes: [`I16F16`] positions, binary-angle headings (module
/// docs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Fixed;

impl sealed::Sealed for Fixed {}

/// One block's working arrays for the fixed lanes, one use at a time: the
/// `f32` views the float code runs on (a pass with a class-only detection
/// or the camera), or the particles' heading unit vectors, which the
/// integer kernel computes once a block and the moments reuse (the node's
/// 16 KB has no room for a second buffer on the weighing pass's stack).
// One storage for either use is the point (no alloc to box the larger).
#[allow(clippy::large_enum_variant)]
pub enum FixedViews {
    Floats {
        x: [f32; BLOCK],
        y: [f32; BLOCK],
        t: [f32; BLOCK],
    },
    /// `(sin θ, cos θ)` of each particle's heading, Q14
    /// ([`sin_cos_q14_fine`]).
    Units { s: [i32; BLOCK], c: [i32; BLOCK] },
}

impl Default for FixedViews {
    fn default() -> Self {
        FixedViews::Floats {
            x: [0.0; BLOCK],
            y: [0.0; BLOCK],
            t: [0.0; BLOCK],
        }
    }
}

impl FixedViews {
    /// The `f32` views' arrays (switching to them if need be).
    #[allow(clippy::type_complexity)]
    fn floats(&mut self) -> (&mut [f32; BLOCK], &mut [f32; BLOCK], &mut [f32; BLOCK]) {
        if let FixedViews::Units { .. } = self {
            *self = FixedViews::default();
        }
        match self {
            FixedViews::Floats { x, y, t } => (x, y, t),
            FixedViews::Units { .. } => unreachable!("just switched"),
        }
    }

    /// The heading unit vectors of `ts` (at most a block), computed here.
    fn units(&mut self, ts: &[u32]) -> (&[i32], &[i32]) {
        let (s, c) = self.unit_arrays();
        let len = ts.len().min(BLOCK);
        for k in 0..len {
            (s[k], c[k]) = sin_cos_q14_fine(ts[k]);
        }
        (&s[..len], &c[..len])
    }

    /// The unit vectors [`Self::units`] computed last (of a block, or
    /// zeros if none).
    fn computed_units(&mut self) -> (&[i32], &[i32]) {
        let (s, c) = self.unit_arrays();
        (s, c)
    }

    /// The [`FixedViews::Units`] arrays (switching to them if need be).
    fn unit_arrays(&mut self) -> (&mut [i32; BLOCK], &mut [i32; BLOCK]) {
        if let FixedViews::Floats { .. } = self {
            *self = FixedViews::Units {
                s: [0; BLOCK],
                c: [0; BLOCK],
            };
        }
        match self {
            FixedViews::Units { s, c } => (s, c),
            FixedViews::Floats { .. } => unreachable!("just switched"),
        }
    }
}

/// A known-id detection in integers: its bearing (binary angle) and the
/// landmark (I16F16 bits).
#[derive(Clone, Copy, Debug, Default)]
struct KnownFixed {
    /// `(sin z, cos z)` of the bearing, Q14.
    sz: i32,
    cz: i32,
    lx: i32,
    ly: i32,
}

/// A weighing pass's detections and constants in integers, prepared once
/// a pass ([`Arith::prepare`]).
pub struct FixedPass {
    /// Whether every detection is known-id and the camera is off (else the
    /// float code runs on the views).
    integer: bool,
    dets: heapless::Vec<KnownFixed, MAX_DETECTIONS>,
    /// `sq ≥ lim` scores `cap`; `sq` is float's generalised squared
    /// innovation `g` ([`innovation_sq`](super::super::measurement::innovation_sq):
    /// `sin² e` ahead, `2 − sin² e` behind) in units of `(2π / 2¹⁶)²`
    /// ([`innovation_sq16`]).
    lim: u32,
    /// Q12 nats of the cap (the floor; without one, float's `2 · inv2var`).
    cap: i32,
    /// The penalty below the cap is `((sq >> s1) · k) >> s2`: `lim >> s1`
    /// under 2²² and `k` in `[2⁹, 2¹⁰)`, so the product fits 32 bits.
    k: u32,
    s1: u32,
    s2: u32,
}

impl FixedPass {
    fn new(pass: &Pass) -> Self {
        let mut dets = heapless::Vec::new();
        let mut integer = pass.camera.is_none();
        for &(cz, sz, target) in &pass.dets {
            match target {
                Target::Known { x, y } => {
                    let (sz, cz) = sin_cos_q14_fine(atan2_fine_turns(sz, cz));
                    let d = KnownFixed {
                        sz,
                        cz,
                        lx: pos_bits(x),
                        ly: pos_bits(y),
                    };
                    // Cannot overflow: as many as the pass holds.
                    let _ = dets.push(d);
                }
                Target::Class(_) => integer = false,
            }
        }
        FixedPass {
            integer,
            dets,
            ..Self::from_consts(pass.inv2var, pass.floor)
        }
    }

    /// The penalty's constants for `1 / 2σ²` and the floor (`-inf`: none),
    /// no detections.
    fn from_consts(inv2var: f32, floor: f32) -> Self {
        // Nats per unit of e16²: (2π / 2¹⁶)² / 2σ².
        let unit = TAU / 65_536.0;
        let per = inv2var * unit * unit;
        let cap_nats = if floor > f32::NEG_INFINITY {
            -floor
        } else {
            2.0 * inv2var
        };
        let cap_nats = cap_nats.clamp(0.0, MAX_PENALTY);
        let lim_f = if per > 0.0 {
            cap_nats / per
        } else {
            f32::INFINITY
        };
        let lim = if lim_f >= 4.0e9 {
            u32::MAX
        } else {
            lim_f as u32
        };
        // lim >> s1 below 2²² and k in [2⁹, 2¹⁰): the product fits a u32
        // (a σ under 0.01° would want k larger; it saturates).
        let s1 = 32 - (lim >> 22).leading_zeros();
        let mut kf = per * (1u32 << LL_FRAC) as f32 * (1u64 << s1) as f32;
        let mut s2 = 0u32;
        while kf < 512.0 && s2 < 31 {
            kf *= 2.0;
            s2 += 1;
        }
        FixedPass {
            integer: false,
            dets: heapless::Vec::new(),
            lim,
            cap: (cap_nats * (1u32 << LL_FRAC) as f32) as i32,
            k: kf.min(1_023.0) as u32,
            s1,
            s2,
        }
    }

    /// The penalty of the squared innovation `sq` ([`innovation_sq16`]),
    /// Q12 nats: `min(sq · per, cap)` in one 32-bit product, rounded down:
    /// within 2⁻⁹ of itself (`k`'s bits), plus `sq >> s1`'s step (under
    /// 2⁻²¹ of the cap: `lim >> s1 ≥ 2²¹`; without a floor, a cap of 820
    /// nats at a 2° σ, 4·10⁻⁴ nats), plus a unit.
    #[inline(always)]
    fn penalty(&self, sq: u32) -> i32 {
        if sq >= self.lim {
            self.cap
        } else {
            (((sq >> self.s1) * self.k) >> self.s2) as i32
        }
    }
}

impl Arith for Fixed {
    type Pos = I16F16;
    type Angle = u32;
    type Views = FixedViews;
    type Prepared = FixedPass;
    type LogW = i32;
    const NAME: &'static str = "fixed";
    const POS_ZERO: I16F16 = I16F16::ZERO;
    const ANGLE_ZERO: u32 = 0;
    const LOGW_ZERO: i32 = 0;
    const CONVERGED_M: f32 = 0.05;
    const FEWER_F32_OPS: bool = true;
    const INTEGER_NORMAL: bool = true;
    type RefTarget = normal::FixedTarget;
    type RefAt = normal::FixedAt;

    fn pos_fits(v: f32) -> bool {
        v.is_finite() && math::abs(v) <= RANGE_M
    }
    fn motion_fits(m: &MotionStep) -> bool {
        math::abs(m.d) <= MAX_STEP_M
            && math::abs(m.r) <= PI
            && (0.0..=MAX_SIGMA_M).contains(&m.sd)
            && (0.0..=MAX_SIGMA_RAD).contains(&m.sr)
    }
    fn pos(v: f32) -> I16F16 {
        I16F16::from_bits(pos_bits(v))
    }
    #[inline(always)]
    fn pos_f32(p: I16F16) -> f32 {
        p.to_bits() as f32 * (1.0 / 65_536.0)
    }
    fn angle(v: f32) -> u32 {
        turns(v)
    }
    fn atan2(y: f32, x: f32) -> f32 {
        atan2_f32(y, x)
    }
    fn exp_neg(x: f32) -> f32 {
        exp_neg_f32(x)
    }
    fn ref_target(lx: f32, ly: f32, z: f32, w: f32) -> normal::FixedTarget {
        normal::target(lx, ly, z, w)
    }
    fn ref_at(p: Pose) -> normal::FixedAt {
        normal::at(p)
    }
    fn normal_terms(at: &normal::FixedAt, t: &normal::FixedTarget) -> Option<[i64; 10]> {
        normal::terms(at, t)
    }
    fn normal_f32(v: i64) -> f32 {
        normal::q32_f32(v)
    }
    fn ref_innovation(at: &normal::FixedAt, t: &normal::FixedTarget) -> Option<f32> {
        normal::innovation(at, t)
    }
    #[inline(always)]
    fn angle_f32(a: u32) -> f32 {
        a as i32 as f32 * (PI / 2_147_483_648.0)
    }
    #[inline(always)]
    fn logw_f32(w: i32) -> f32 {
        if w == weights::NONE {
            f32::NEG_INFINITY
        } else {
            w as f32 * (1.0 / (1u32 << LL_FRAC) as f32)
        }
    }

    fn views<'a>(
        xs: &'a [I16F16],
        ys: &'a [I16F16],
        ts: &'a [u32],
        buf: &'a mut FixedViews,
    ) -> (&'a [f32], &'a [f32], &'a [f32]) {
        let len = xs.len().min(ys.len()).min(ts.len()).min(BLOCK);
        let (x, y, t) = buf.floats();
        for k in 0..len {
            x[k] = Self::pos_f32(xs[k]);
            y[k] = Self::pos_f32(ys[k]);
            t[k] = Self::angle_f32(ts[k]);
        }
        (&x[..len], &y[..len], &t[..len])
    }

    fn predict(xs: &mut [I16F16], ys: &mut [I16F16], ts: &mut [u32], m: MotionStep) {
        // The step in integers (motion_fits bounds every factor: see the
        // comments on the products).
        let d = pos_bits(m.d); // |d| ≤ 4 m: ≤ 2¹⁸
        let r = turns(m.r);
        // σ per unit of the centred byte sum (±510; its σ is 147.8), in
        // Q24 metres (≤ 1 m: ≤ 113 512, · 510 < 2³¹) and in turns (≤ 0.9
        // rad: ≤ 4.2e6, · 510 < 2³¹).
        let sd = libm::roundf(m.sd * (16_777_216.0 / 147.800_54)) as i32;
        let sr = libm::roundf(m.sr * (TURNS_PER_RAD / 147.800_54)) as i32;
        let midpoint = m.half > 0.0;
        for (i, ((x, y), th)) in xs
            .iter_mut()
            .zip(ys.iter_mut())
            .zip(ts.iter_mut())
            .enumerate()
        {
            let (n1, n2) = sampling::hashed_sums(m.key, i as u32);
            // Q16; |dd| < 4 + 3.45 m.
            let dd = d + ((n1 * sd) >> 8);
            let dr = r.wrapping_add((n2 * sr) as u32);
            let h = if midpoint {
                th.wrapping_add(((dr as i32) >> 1) as u32)
            } else {
                *th
            };
            let (s, c) = sin_cos_q14(h);
            // Q13 · Q14 = Q27 (< 2³¹), back to Q16.
            let dd13 = dd >> 3;
            *x = I16F16::from_bits(x.to_bits().saturating_add((dd13 * c) >> 11));
            *y = I16F16::from_bits(y.to_bits().saturating_add((dd13 * s) >> 11));
            *th = th.wrapping_add(dr);
        }
    }

    #[allow(private_interfaces)]
    fn prepare(pass: &Pass) -> FixedPass {
        FixedPass::new(pass)
    }

    #[allow(private_interfaces)]
    fn ll_block<const L: usize>(
        (xs, ys, ts): (&[I16F16], &[I16F16], &[u32]),
        out: &mut [u32],
        pass: &Pass,
        prep: &FixedPass,
        map: &Map<L>,
        buf: &mut BlockBuf<L>,
        view: &mut FixedViews,
    ) {
        let len = out.len().min(xs.len()).min(ys.len()).min(ts.len());
        let out = &mut out[..len];
        if !prep.integer {
            // The float code on the views, its log-likelihoods to Q12.
            let v = Self::views(xs, ys, ts, view);
            block_log_likelihoods(v.0, v.1, v.2, pass, map, buf);
            for (o, ll) in out.iter_mut().zip(&buf.ll) {
                *o = q12(*ll) as u32;
            }
            return;
        }
        // The detections outermost, so a detection's constants stay in
        // registers while the block streams past; each particle's unit
        // vector once a block, each measured direction (heading plus
        // bearing) from it by one rotation. Each particle sums its terms in
        // detection order, as a particle-outer loop would.
        let (xs, ys) = (&xs[..len], &ys[..len]);
        let (ss, cs) = view.units(&ts[..len]);
        out.fill(0);
        let bounds = bounding_box(xs, ys);
        for d in &prep.dets {
            // One shift for the block's offsets to this landmark (I16F16
            // differences under 2²⁸: both within ±2¹¹ m).
            let sh = block_shift(d.lx, d.ly, bounds);
            let lanes = xs.iter().zip(ys).zip(ss.iter().zip(cs));
            for (o, ((x, y), (&st, &ct))) in out.iter_mut().zip(lanes) {
                let u = ((ct * d.cz - st * d.sz) >> 14, (st * d.cz + ct * d.sz) >> 14);
                let dx = d.lx.wrapping_sub(x.to_bits());
                let dy = d.ly.wrapping_sub(y.to_bits());
                let sq = match innovation_sq_shifted(u, dx >> sh, dy >> sh) {
                    Some(sq) => sq,
                    // Under 2¹³ after the shift: nearer the landmark than
                    // half the block's farthest particle.
                    None => innovation_sq16(u, dx, dy),
                };
                *o = o.wrapping_sub(prep.penalty(sq) as u32);
            }
        }
    }

    #[allow(private_interfaces)]
    fn weigh_block<const L: usize>(
        lanes: (&[I16F16], &[I16F16], &[u32]),
        ws: &[i32],
        out: &mut [u32],
        pass: &Pass,
        prep: &FixedPass,
        map: &Map<L>,
        buf: &mut BlockBuf<L>,
        view: &mut FixedViews,
        origin: Pose,
        track: Option<f32>,
    ) -> WeighedBlock {
        let len = out.len().min(ws.len()).min(BLOCK);
        let (ws, out) = (&ws[..len], &mut out[..len]);
        Self::ll_block(lanes, out, pass, prep, map, buf, view);
        let mut v = [0i32; BLOCK];
        for k in 0..len {
            v[k] = weights::add(ws[k], out[k] as i32);
        }
        // The integer kernel has left the heading unit vectors in `view`.
        let units = if prep.integer {
            view.computed_units()
        } else {
            view.units(lanes.2)
        };
        let (bmax, sums) = weights::block_moments(&v[..len], lanes, units, origin);
        WeighedBlock {
            bmax: Self::logw_f32(bmax),
            sums,
            track: match track {
                Some(inv_d) => weights::track_sum(ws, out, inv_d),
                None => 0.0,
            },
        }
    }

    fn estimate_block(
        lanes: (&[I16F16], &[I16F16], &[u32]),
        ws: &[i32],
        view: &mut FixedViews,
        origin: Pose,
    ) -> (f32, [f32; MOMENTS]) {
        let units = view.units(lanes.2);
        let (bmax, sums) = weights::block_moments(ws, lanes, units, origin);
        (Self::logw_f32(bmax), sums)
    }

    fn ess(logw: &[i32], ll: Option<&[u32]>, beta: f32) -> f32 {
        weights::ess(logw, ll, beta)
    }

    fn linear_mass(logw: &[i32]) -> f32 {
        weights::linear_mass(logw)
    }

    fn apply_full(logw: &mut [i32], ll: &[u32], _: f32) {
        // The largest in integers again: `m` is its `f32` image.
        weights::apply_full(logw, ll);
    }

    fn apply(logw: &mut [i32], ll: &[u32], beta: f32) {
        weights::apply(logw, ll, beta);
    }

    fn linear_weights(logw: &mut [i32]) {
        weights::linear_weights(logw);
    }

    fn replication_counts<R: Rng + ?Sized>(
        scheme: Resampler,
        w: &mut [i32],
        rng: &mut R,
        counts: &mut [u32],
        n_out: usize,
    ) {
        weights::replication_counts(scheme, w, rng, counts, n_out);
    }
}

/// A float log-likelihood in Q12 nats (`-inf` and NaN: [`weights::NONE`],
/// no weight; saturating).
fn q12(ll: f32) -> i32 {
    if ll.is_nan() {
        weights::NONE
    } else {
        // `as` saturates: `-inf` is `i32::MIN`, NONE.
        (ll * (1u32 << LL_FRAC) as f32) as i32
    }
}

/// `v` metres as I16F16 bits, rounded, saturating (NaN to 0).
fn pos_bits(v: f32) -> i32 {
    libm::roundf(v * 65_536.0) as i32
}

/// `v` radians as a binary angle (wrapped; NaN to 0).
fn turns(v: f32) -> u32 {
    libm::roundf(wrap(v) * TURNS_PER_RAD) as i64 as u32
}

/// Entries of the sine table: 2¹² a turn.
const SIN_BITS: u32 = 12;

/// `sin` of `2π i / 4096` in Q14, computed at compile time.
static SIN_Q14: [i16; 1 << SIN_BITS] = sin_table();

const fn sin_table() -> [i16; 1 << SIN_BITS] {
    let mut t = [0i16; 1 << SIN_BITS];
    let mut i = 0;
    while i < t.len() {
        let x = core::f64::consts::TAU * i as f64 / t.len() as f64;
        let v = const_sin(x) * 16_384.0;
        t[i] = if v >= 0.0 {
            (v + 0.5) as i16
        } else {
            (v - 0.5) as i16
        };
        i += 1;
    }
    t
}

/// `sin x` for `x` in `[0, 2π)`, by its Taylor series about the nearest
/// multiple of π/2 (compile time only).
const fn const_sin(x: f64) -> f64 {
    let q = (x / core::f64::consts::FRAC_PI_2 + 0.5) as i32;
    let r = x - q as f64 * core::f64::consts::FRAC_PI_2;
    // sin r and cos r, |r| ≤ π/4: 12 terms are far below f64's last place.
    let (mut s, mut c, mut term_s, mut term_c) = (0.0f64, 0.0f64, r, 1.0f64);
    let mut n = 0;
    while n < 12 {
        s += term_s;
        c += term_c;
        let k = 2.0 * n as f64;
        term_s = -term_s * r * r / ((k + 2.0) * (k + 3.0));
        term_c = -term_c * r * r / ((k + 1.0) * (k + 2.0));
        n += 1;
    }
    match q & 3 {
        0 => s,
        1 => c,
        2 => -s,
        _ => -c,
    }
}

/// `(sin, cos)` of a binary angle in Q14, from the table at the nearest of
/// 4096 headings (worst error π/4096 rad).
#[inline(always)]
pub fn sin_cos_q14(a: u32) -> (i32, i32) {
    let shift = 32 - SIN_BITS;
    let i = (a.wrapping_add(1 << (shift - 1)) >> shift) as usize;
    let mask = (1 << SIN_BITS) - 1;
    let j = (i + (1 << (SIN_BITS - 2))) & mask;
    (i32::from(SIN_Q14[i & mask]), i32::from(SIN_Q14[j]))
}

/// `(sin, cos)` of a binary angle in Q14, interpolated linearly between the
/// table's 4096 entries (worst error about 3·10⁻⁷, below Q14's last place).
#[inline(always)]
pub fn sin_cos_q14_fine(a: u32) -> (i32, i32) {
    let shift = 32 - SIN_BITS;
    let i = (a >> shift) as usize;
    let f = ((a >> (shift - 16)) & 0xFFFF) as i32;
    let mask = (1 << SIN_BITS) - 1;
    let at = |i: usize| i32::from(SIN_Q14[i & mask]);
    let lerp = |i: usize| {
        let (a, b) = (at(i), at(i + 1));
        a + (((b - a) * f + (1 << 15)) >> 16)
    };
    (lerp(i), lerp(i + (1 << (SIN_BITS - 2))))
}

/// `(2¹⁶ / 2π)²`: [`innovation_sq16`]'s unit of `sin² e` is `(2π / 2¹⁶)²`.
const SQ16_PER_UNIT: f64 =
    (65_536.0 / core::f64::consts::TAU) * (65_536.0 / core::f64::consts::TAU);
/// Twice it (`2 − sin² e` behind the measured direction).
const SQ16_TWO: u32 = (2.0 * SQ16_PER_UNIT + 0.5) as u32;

/// Float's generalised squared innovation
/// ([`innovation_sq`](super::super::measurement::innovation_sq): `sin² e`
/// while the landmark is ahead of the measured direction, `2 − sin² e`
/// behind) between the measured direction's unit vector `u = (cos, sin)`
/// (Q14: the kernel rotates the heading's, from the sine table
/// interpolated, by the bearing's) and `(dx, dy)` to the landmark (I16F16
/// bits, under 2²⁸), in units of `(2π / 2¹⁶)²` (so `e16²` for a small
/// innovation of `e16` 2⁻¹⁶ turns): no `atan2` and no division.
/// `(dx, dy)` shifted so the larger is in `[2¹⁴, 2¹⁵)` (`top_bit`), then
/// `innovation_sq_shifted`; a landmark on the particle scores as behind
/// (the cap). The kernel shifts a whole block by one amount instead
/// (`block_shift`) and comes here only for a particle that shift leaves
/// under 2¹³ from the landmark. (The 13-step CORDIC this replaced was
/// within 0.24 mrad of `e` and cost the M0 ~225 instructions a detection.)
#[cold]
#[inline(never)]
pub fn innovation_sq16(u: (i32, i32), dx: i32, dy: i32) -> u32 {
    let m = dx.unsigned_abs() | dy.unsigned_abs();
    if m == 0 {
        return SQ16_TWO;
    }
    let bits = top_bit(m) as i32;
    let (dx, dy) = if bits > 15 {
        (dx >> (bits - 15), dy >> (bits - 15))
    } else {
        (dx << (15 - bits), dy << (15 - bits))
    };
    // |d|² ≥ 2²⁸ now: `None` cannot happen.
    innovation_sq_shifted(u, dx, dy).unwrap_or(SQ16_TWO)
}

/// [`innovation_sq16`] of `(dx, dy)` already shifted to at most 2¹⁵ each
/// (either sign), or `None` if `|d|² < 2²⁶`, where the table of `1 / |d|`
/// is too coarse. The cross and dot products with `u` (Q14; under 2^29.5),
/// and `sin e = cross / |d|` by one multiply with `1 / |d|` from a table
/// over `|d|² >> 20` (`RSQRT`, 2 048 entries, 64 to 2 047 and 0 for
/// 2 048 used). Error (measured, tested): with `|d| ≥ 2¹⁴`, as
/// [`innovation_sq16`] shifts, `sin e` within 1.75 units of 2⁻¹⁶ turns
/// (0.17 mrad) plus 0.04 % of itself; down to `|d| = 2¹³`, as a block's
/// shift may leave a particle nearer the landmark than the block's
/// farthest, within 3 units (0.29 mrad, 0.8 % of a 2° σ) plus 0.08 %;
/// `2 − sin² e` within 0.1 %.
#[inline(always)]
pub fn innovation_sq_shifted((c, s): (i32, i32), dx: i32, dy: i32) -> Option<u32> {
    // Each product at most 2³⁰, so neither sum overflows; |d|² ≤ 2³¹.
    let d2 = (dx * dx) as u32 + (dy * dy) as u32;
    if d2 < RSQRT_FIRST << RSQRT_SHIFT {
        return None;
    }
    let fine = c * dy - s * dx;
    let dot = c * dx + s * dy;
    // `|d|² = 2³¹` (both offsets −2¹⁵) wraps to index 0, which holds its
    // entry: the indices under `RSQRT_FIRST` are never used otherwise.
    let r = i32::from(RSQRT[((d2 >> RSQRT_SHIFT) & (RSQRT_LAST - 1)) as usize]);
    // sin e in 2⁻¹⁶ turns, rounded (`(a >> 13) + 1 >> 1` is `a + 2¹³ >>
    // 14`, without the constant): `fine >> 13` under 2^16.5, times
    // r < 2^13.4.
    let e16 = ((((fine >> 13) * r) >> 13) + 1) >> 1;
    let sq = (e16 * e16) as u32;
    Some(if dot > 0 {
        sq
    } else {
        SQ16_TWO.saturating_sub(sq)
    })
}

/// `(x0, x1, y0, y1)`: the least and largest of `xs` and of `ys` (I16F16
/// bits).
fn bounding_box(xs: &[I16F16], ys: &[I16F16]) -> (i32, i32, i32, i32) {
    let (mut x0, mut x1, mut y0, mut y1) = (i32::MAX, i32::MIN, i32::MAX, i32::MIN);
    for (x, y) in xs.iter().zip(ys) {
        let (x, y) = (x.to_bits(), y.to_bits());
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    (x0, x1, y0, y1)
}

/// The one right shift that brings every particle's offset to a landmark
/// at `(lx, ly)` to at most 2¹⁵ (either sign), for a block whose
/// positions lie within `[x0, x1] × [y0, y1]` (I16F16 bits).
#[inline(always)]
fn block_shift(lx: i32, ly: i32, (x0, x1, y0, y1): (i32, i32, i32, i32)) -> u32 {
    let m = lx.wrapping_sub(x0).unsigned_abs()
        | lx.wrapping_sub(x1).unsigned_abs()
        | ly.wrapping_sub(y0).unsigned_abs()
        | ly.wrapping_sub(y1).unsigned_abs();
    top_bit(m).saturating_sub(15)
}

/// The number of bits of `m` (0 for 0): `32 − leading_zeros`, which the
/// M0 has no instruction for (its library routine costs ~30 instructions;
/// this ~12).
#[inline(always)]
fn top_bit(m: u32) -> u32 {
    let (mut t, mut b) = (m, 0);
    if t >> 16 != 0 {
        t >>= 16;
        b += 16;
    }
    if t >> 8 != 0 {
        t >>= 8;
        b += 8;
    }
    // `t < 2⁸` here; the mask says so to the bounds check.
    b + u32::from(BITS[(t & 0xFF) as usize])
}

/// `BITS[i]`: the number of bits of `i`.
static BITS: [u8; 256] = {
    let mut t = [0u8; 256];
    let mut i = 1;
    while i < 256 {
        t[i] = t[i / 2] + 1;
        i += 1;
    }
    t
};

/// [`RSQRT`] is indexed by `|d|² >> RSQRT_SHIFT`.
const RSQRT_SHIFT: u32 = 20;
/// Its first index used (`|d|² ≥ 2²⁶`: a step of 1.6 % in `|d|²` there).
const RSQRT_FIRST: u32 = 1 << 6;
/// Its entries: `|d|² < 2³¹`, and `2³¹` itself at index 0.
const RSQRT_LAST: u32 = 1 << 11;

/// `(2¹⁶ / 2π) · 2¹³ / |d|` at the middle of each step of `|d|²`
/// ([`innovation_sq_shifted`]), saturated to `u16`, computed at compile
/// time; index 0 is `|d|² = 2³¹`'s.
static RSQRT: [u16; RSQRT_LAST as usize] = rsqrt_table();

const fn rsqrt_table() -> [u16; RSQRT_LAST as usize] {
    let mut t = [0u16; RSQRT_LAST as usize];
    let mut i = 0;
    while i < t.len() {
        let step = if i == 0 { RSQRT_LAST as usize } else { i };
        let d2 = (step as f64 + 0.5) * (1u32 << RSQRT_SHIFT) as f64;
        // √ by Newton's iteration from above (compile time only).
        let mut r = d2;
        let mut n = 0;
        while n < 60 {
            r = 0.5 * (r + d2 / r);
            n += 1;
        }
        let v = 65_536.0 / core::f64::consts::TAU * 8_192.0 / r;
        t[i] = if v >= 65_535.0 {
            u16::MAX
        } else {
            (v + 0.5) as u16
        };
        i += 1;
    }
    t
}

/// `atan(2⁻ᵏ)` in binary-angle turns, computed at compile time (as many as
/// the finer of the two CORDICs takes).
static ATAN_TURNS: [u32; FINE_STEPS] = atan_table();

const fn atan_table() -> [u32; FINE_STEPS] {
    let mut t = [0u32; FINE_STEPS];
    let mut k = 0;
    while k < FINE_STEPS {
        let x = 1.0 / (1u64 << k) as f64;
        let a = if k == 0 {
            core::f64::consts::FRAC_PI_4
        } else {
            // x ≤ ½: the series converges fast.
            let (mut sum, mut p, mut n) = (0.0f64, x, 0);
            while n < 40 {
                let term = p / (2 * n + 1) as f64;
                sum += if n % 2 == 0 { term } else { -term };
                p *= x * x;
                n += 1;
            }
            sum
        };
        t[k] = (a / core::f64::consts::TAU * 4_294_967_296.0 + 0.5) as u32;
        k += 1;
    }
    t
}

/// The direction of `(dx, dy)` as a binary angle, by CORDIC vectoring:
/// a quarter-turn into the right half-plane, then 13
/// shift-and-add rotations driving `dy` to 0 (no multiply, no division;
/// `|dx|, |dy| < 2²⁹`). `(0, 0)` gives 0.
#[inline(always)]
pub fn atan2_turns(dy: i32, dx: i32) -> u32 {
    vectoring::<CORDIC_STEPS>(dy, dx).0
}

/// `atan2(y, x)` in radians (in `[-π, π)`) by a `FINE_STEPS`-step CORDIC
/// on the two `f32`s' mantissas, aligned to the larger exponent (27 bits:
/// atan2 does not see a common scale): within 1 µrad of `atan2`, where a
/// soft-float `atan2` costs the M0 about 2 300 instructions and this
/// about 300. Infinities and NaN go to [`math::atan2`]; `(±0, ±0)` gives 0.
pub fn atan2_f32(y: f32, x: f32) -> f32 {
    Fixed::angle_f32(atan2_fine_turns(y, x))
}

/// `e^x` for `x ≤ 0` by [`weights::exp_q30`] on `−x` in Q12 nats (rounded):
/// within 1.6·10⁻⁴ relative (half the input's step and the table's error)
/// plus Q30's last place (10⁻⁹), 0 from 31 nats on and for NaN; `x > 0`
/// gives 1.
pub fn exp_neg_f32(x: f32) -> f32 {
    let d = -x * (1u32 << LL_FRAC) as f32 + 0.5;
    // One soft-float compare, false for NaN too.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(d < (31u32 << LL_FRAC) as f32) {
        return 0.0;
    }
    // Saturating: a negative `d` (x > 0) is 0.
    weights::exp_q30(d as u32) as f32 * (1.0 / (1u32 << 30) as f32)
}

/// [`atan2_f32`] as a binary angle.
fn atan2_fine_turns(y: f32, x: f32) -> u32 {
    // Biased exponent (subnormals as 1) and the mantissa with its bit.
    let split = |v: f32| {
        let b = v.to_bits();
        let e = (b >> 23) & 0xFF;
        let m = b & 0x7F_FFFF;
        if e == 0 {
            (1, m)
        } else {
            (e, m | 0x80_0000)
        }
    };
    let ((ex, mx), (ey, my)) = (split(x), split(y));
    if ex == 0xFF || ey == 0xFF {
        return turns(math::atan2(y, x));
    }
    if mx == 0 && my == 0 {
        return 0;
    }
    let e = ex.max(ey);
    // < 2²⁴, shifted to < 2²⁷ (the CORDIC's growth fits under 2²⁹).
    let align = |m: u32, ev: u32, neg: bool| {
        let d = e - ev;
        let v = if d >= 32 { 0 } else { ((m << 3) >> d) as i32 };
        if neg {
            -v
        } else {
            v
        }
    };
    let ix = align(mx, ex, x.is_sign_negative());
    let iy = align(my, ey, y.is_sign_negative());
    vectoring::<FINE_STEPS>(iy, ix).0
}

/// CORDIC vectoring of `(dx, dy)` with `STEPS` rotations (at most
/// [`FINE_STEPS`]; `|dx|, |dy| < 2²⁹`, the gain's growth then fits): the
/// direction as a binary angle, and the rotated `x`, `GAIN_Q31 / 2³¹` times
/// `|(dx, dy)|` at 22 steps (the refinement's normal equations read it;
/// the bearings drop it, and with it inlined the compiler drops its sums).
#[inline(always)]
fn vectoring<const STEPS: usize>(dy: i32, dx: i32) -> (u32, i32) {
    let (mut x, mut y, mut a) = if dx >= 0 {
        (dx, dy, 0u32)
    } else if dy >= 0 {
        (dy, -dx, QUARTER)
    } else {
        (-dy, dx, QUARTER.wrapping_neg())
    };
    let mut k = 0;
    while k < STEPS {
        let (xs, ys) = (x >> k, y >> k);
        if y >= 0 {
            x += ys;
            y -= xs;
            a = a.wrapping_add(ATAN_TURNS[k]);
        } else {
            x -= ys;
            y += xs;
            a = a.wrapping_sub(ATAN_TURNS[k]);
        }
        k += 1;
    }
    (a, x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_refinements_exp_is_within_its_q12_step() {
        for i in 0..=31_000 {
            let x = -(i as f32) * 1e-3;
            let (got, want) = (exp_neg_f32(x), crate::math::kernel::exp_neg(x));
            assert!(
                (got - want).abs() <= 1.6e-4 * want + 1e-9,
                "{x}: {got} {want}"
            );
        }
        assert_eq!(exp_neg_f32(0.0), 1.0);
        assert_eq!(exp_neg_f32(1.0), 1.0);
        assert_eq!(exp_neg_f32(-31.0), 0.0);
        assert_eq!(exp_neg_f32(f32::NEG_INFINITY), 0.0);
        assert_eq!(exp_neg_f32(f32::NAN), 0.0);
    }

    #[test]
    fn the_sine_table_is_within_a_q14_step() {
        for i in 0..4096u32 {
            let a = i << 20;
            let x = f64::from(i) * std::f64::consts::TAU / 4096.0;
            let (s, c) = sin_cos_q14(a);
            assert!((f64::from(s) / 16_384.0 - x.sin()).abs() <= 0.5 / 16_384.0 + 1e-12);
            assert!((f64::from(c) / 16_384.0 - x.cos()).abs() <= 0.5 / 16_384.0 + 1e-12);
        }
    }

    #[test]
    fn cordic_bearings_are_within_a_quarter_milliradian() {
        // The 13 steps leave atan(2⁻¹²) = 0.24 mrad; the shifts' truncation
        // adds to it only at a few centimetres.
        for (r, bound) in [
            (0.1f64, 6.0e-4),
            (0.3, 4.0e-4),
            (5.0, 2.5e-4),
            (100.0, 2.5e-4),
            (4095.0, 2.5e-4),
        ] {
            let mut worst = 0.0f64;
            for i in 0..10_000 {
                let t = f64::from(i) * std::f64::consts::TAU / 10_000.0 - std::f64::consts::PI;
                let dx = (r * t.cos() * 65_536.0) as i32; // Q16
                let dy = (r * t.sin() * 65_536.0) as i32;
                let a = atan2_turns(dy, dx) as i32 as f64 * std::f64::consts::PI / 2_147_483_648.0;
                let e = (a - f64::from(dy).atan2(f64::from(dx)) + std::f64::consts::PI)
                    .rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                worst = worst.max(e.abs());
            }
            assert!(worst < bound, "r {r}: worst {worst}");
        }
    }

    #[test]
    fn the_fine_cordic_is_within_a_microradian_of_atan2() {
        // Every direction, at scales from millimetres to kilometres and
        // with one side thousands of times the other (the mantissas are
        // aligned to the larger exponent).
        let mut worst = 0.0f64;
        for r in [1e-3f32, 0.37, 1.0, 12.5, 3000.0] {
            for i in 0..20_000 {
                let t = f64::from(i) * std::f64::consts::TAU / 20_000.0 - std::f64::consts::PI;
                let (x, y) = (
                    (f64::from(r) * t.cos()) as f32,
                    (f64::from(r) * t.sin()) as f32,
                );
                let want = f64::from(y).atan2(f64::from(x));
                let e = (f64::from(atan2_f32(y, x)) - want + std::f64::consts::PI)
                    .rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                worst = worst.max(e.abs());
            }
        }
        assert!(worst < 1.0e-6, "worst {worst}");
        assert_eq!(atan2_f32(0.0, 0.0), 0.0);
        assert!(math::abs(wrap(atan2_f32(1e-30, -2.0) - PI)) < 1e-6);
        assert!((atan2_f32(-5.0, 1e-38) + 0.5 * PI).abs() < 1e-6);
        assert!((atan2_f32(f32::INFINITY, 1.0) - 0.5 * PI).abs() < 1e-6);
        assert!(atan2_f32(f32::NAN, 1.0).is_nan() || atan2_f32(f32::NAN, 1.0) == 0.0);
    }

    #[test]
    fn conversions_round_trip_and_refuse_out_of_range() {
        assert_eq!(Fixed::pos_f32(Fixed::pos(1.5)), 1.5);
        assert_eq!(Fixed::pos_f32(Fixed::pos(-12.25)), -12.25);
        assert!(Fixed::pos_fits(RANGE_M) && !Fixed::pos_fits(RANGE_M * 1.001));
        assert!(!Fixed::pos_fits(f32::NAN) && !Fixed::pos_fits(f32::INFINITY));
        for v in [-3.0f32, -1.0, 0.0, 0.5, 3.1] {
            assert!((Fixed::angle_f32(Fixed::angle(v)) - v).abs() < 1e-6, "{v}");
        }
        // A heading past π wraps (binary angles): 3π/2 is −π/2.
        assert!((Fixed::angle_f32(Fixed::angle(1.5 * PI)) + 0.5 * PI).abs() < 1e-6);
    }

    #[test]
    fn penalty_is_the_floored_squared_innovation() {
        // σ = 2°, floor −6: float's generalised innovation over 2σ², capped
        // at 6 nats; without a floor, capped at 2 / 2σ² (e = π).
        let sigma = 2.0f32.to_radians();
        let inv2var = 0.5 / (sigma * sigma);
        let g = |e: f32| {
            let s2 = e.sin() * e.sin();
            if e.cos() > 0.0 {
                s2
            } else {
                2.0 - s2
            }
        };
        for (floor, cap) in [(-6.0f32, 6.0f32), (f32::NEG_INFINITY, 2.0 * inv2var)] {
            let p = FixedPass::from_consts(inv2var, floor);
            for e in [
                0.0f32,
                0.1 * sigma,
                sigma,
                2.0 * sigma,
                5.0 * sigma,
                1.0,
                3.0,
            ] {
                // A landmark 10 m east, measured `e` to its left.
                let (se, ce) = sin_cos_q14_fine(turns(e));
                let sq = innovation_sq16((ce, se), 10 << 16, 0);
                let got = p.penalty(sq) as f32 / 4096.0;
                let want = (inv2var * g(e)).min(cap);
                assert!(
                    (got - want).abs() <= 0.005 * want + 0.001,
                    "e {e}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn the_integer_innovation_is_floats_to_two_parts_in_a_thousand() {
        // Directions all round, landmarks from 3 cm to 2.8 km away, against
        // f64's sin² e / 2 − sin² e, in the kernel's unit: per particle
        // (`innovation_sq16`, the offsets shifted to [2¹⁴, 2¹⁵)) and as
        // the kernel's block shift may leave them, down to 2¹³
        // (`innovation_sq_shifted`). Ahead, in e16 (2⁻¹⁶ turns of sin e),
        // the excess over `units` plus the error relative to e16; behind,
        // relative.
        let (mut worst, mut worst_block) = (0.0f64, 0.0f64);
        let err = |got: u32, want: f64, ahead: bool, units: f64| {
            let got = f64::from(got);
            if ahead {
                ((got.sqrt() - want.sqrt()).abs() - units).max(0.0) / want.sqrt()
            } else {
                (got - want).abs() / want
            }
        };
        for r in [0.03f64, 0.7, 4.0, 33.0, 2_800.0] {
            for i in 0..5_000 {
                let b = f64::from(i) * 0.001_257 - 3.1;
                let (dx, dy) = (
                    (r * b.cos() * 65_536.0) as i32,
                    (r * b.sin() * 65_536.0) as i32,
                );
                // The block shift for a block whose farthest offset is
                // 1.9 times this one's (under 2¹⁵ after it, this one
                // over 2¹³).
                let far = (f64::from(dx.unsigned_abs().max(dy.unsigned_abs())) * 1.9) as u32;
                let sh = top_bit(far).saturating_sub(15);
                for e in [0.0f64, 1e-3, -0.02, 0.035, 0.1, -0.3, 1.5, 2.9] {
                    let h = turns((b + e) as f32);
                    let (he, be) = (
                        f64::from(Fixed::angle_f32(h)),
                        f64::from(dy).atan2(f64::from(dx)),
                    );
                    let ee = he - be;
                    let s2 = ee.sin() * ee.sin();
                    let ahead = ee.cos() > 0.0;
                    let want = if ahead { s2 } else { 2.0 - s2 } * SQ16_PER_UNIT;
                    let (sh_, ch) = sin_cos_q14_fine(h);
                    let u = (ch, sh_);
                    worst = worst.max(err(innovation_sq16(u, dx, dy), want, ahead, 1.75));
                    if let Some(got) = innovation_sq_shifted(u, dx >> sh, dy >> sh) {
                        worst_block = worst_block.max(err(got, want, ahead, 3.0));
                    }
                }
            }
        }
        // Measured: 3.4·10⁻⁴ and 7.5·10⁻⁴.
        assert!(worst < 1e-3, "worst {worst}");
        assert!(worst_block < 1e-3, "worst in a block {worst_block}");
        // A landmark on the particle: behind, the cap.
        assert_eq!(innovation_sq16((16_384, 0), 0, 0), SQ16_TWO);
        // Under 2¹³ after the block's shift: the particle's own.
        assert_eq!(innovation_sq_shifted((16_384, 0), 8_000, 0), None);
        for m in [0u32, 1, 2, 3, 255, 256, 65_535, 65_536, 1 << 27, u32::MAX] {
            assert_eq!(top_bit(m), 32 - m.leading_zeros(), "{m}");
        }
    }

    #[test]
    fn the_block_shift_brings_every_offset_under_two_to_the_fifteen() {
        use rand_core::{Rng as _, SeedableRng};
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(3);
        for _ in 0..2_000 {
            // Blocks from a millimetre to 4 km across, anywhere in range.
            let span = 1 + (rng.next_u32() >> (5 + rng.next_u32() % 26)) as i32;
            let at = |r: u32| (r % (1 << 28)) as i32 - (1 << 27);
            let (cx, cy) = (at(rng.next_u32()), at(rng.next_u32()));
            let pts: Vec<(I16F16, I16F16)> = (0..BLOCK)
                .map(|_| {
                    let o = |r: u32| (r % span as u32) as i32 - span / 2;
                    let x = (cx + o(rng.next_u32())).clamp(-(1 << 27), 1 << 27);
                    let y = (cy + o(rng.next_u32())).clamp(-(1 << 27), 1 << 27);
                    (I16F16::from_bits(x), I16F16::from_bits(y))
                })
                .collect();
            let (xs, ys): (Vec<_>, Vec<_>) = pts.into_iter().unzip();
            let (lx, ly) = (at(rng.next_u32()), at(rng.next_u32()));
            let sh = block_shift(lx, ly, bounding_box(&xs, &ys));
            let mut largest = 0;
            for (x, y) in xs.iter().zip(&ys) {
                for d in [lx - x.to_bits(), ly - y.to_bits()] {
                    assert!((d >> sh).unsigned_abs() <= 1 << 15, "{d} >> {sh}");
                    largest = largest.max((d >> sh).unsigned_abs());
                }
            }
            // And no more than it needs (or none).
            assert!(sh == 0 || largest >= 1 << 14, "{largest} at {sh}");
        }
    }
}

/// The fixed filter against the float one on the bench scenario (its
/// circuit and map: `bench-scenario`, on in workspace test runs).
#[cfg(test)]
#[cfg(feature = "bench-scenario")]
mod scenario_tests {
    use super::*;
    use crate::bench_scenario;
    use crate::filter::{FilterConfig, Float, ParticleFilter};

    /// The bench scenario's final position error, mm, in either arithmetic.
    fn scenario_error<A: Arith>(detections: usize) -> u32 {
        let mut pf: Box<ParticleFilter<400, A>> =
            Box::new(ParticleFilter::new(FilterConfig::default()));
        let (mut world, map, mut rng) = bench_scenario::setup(&mut *pf, 400, detections).unwrap();
        let t = bench_scenario::measure(&mut *pf, &mut world, &map, &mut rng, 60, || 0);
        assert_eq!(t.reinitialised, 0);
        t.position_error_mm
    }

    #[test]
    fn the_fixed_filter_tracks_the_bench_circuit_as_the_float_one_does() {
        for d in [1, 10] {
            let (fixed, float) = (scenario_error::<Fixed>(d), scenario_error::<Float>(d));
            assert!(
                fixed < 150 && float < 150,
                "{d} detections: fixed {fixed} mm, float {float} mm"
            );
        }
    }

    #[test]
    fn a_seed_fixes_the_fixed_filter_bit_for_bit() {
        let run = || {
            let mut pf: Box<ParticleFilter<200, Fixed>> =
                Box::new(ParticleFilter::new(FilterConfig::default()));
            let (mut world, map, mut rng) = bench_scenario::setup(&mut *pf, 200, 3).unwrap();
            bench_scenario::measure(&mut *pf, &mut world, &map, &mut rng, 10, || 0);
            (
                pf.xs().to_vec(),
                pf.thetas().to_vec(),
                pf.log_weights().to_vec(),
            )
        };
        assert_eq!(run(), run());
    }
}

#[cfg(test)]
mod filter_tests {
    use super::*;
    use crate::filter::{FilterConfig, FilterError, ParticleFilter};
    use crate::map::{Bounds, Map};
    use crate::model::{Motion, Pose};
    use rand_core::SeedableRng;

    #[test]
    fn out_of_range_input_is_refused_and_changes_nothing() {
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(4);
        let mut pf: ParticleFilter<50, Fixed> = ParticleFilter::new(FilterConfig::default());
        let far = Bounds::square(3_000.0);
        assert_eq!(
            pf.init_global(&far, 50, &mut rng),
            Err(FilterError::OutOfRange)
        );
        assert!(pf.is_empty());
        let beyond = Pose::new(RANGE_M + 1.0, 0.0, 0.0);
        assert_eq!(
            pf.init_around(beyond, [0.1; 3], 50, &mut rng),
            Err(FilterError::OutOfRange)
        );
        pf.init_around(Pose::new(1.0, 2.0, 0.5), [0.1; 3], 50, &mut rng)
            .unwrap();
        let before = (pf.xs().to_vec(), pf.ys().to_vec(), pf.thetas().to_vec());
        for m in [
            Motion {
                distance_m: MAX_STEP_M * 1.01,
                heading_change_rad: 0.0,
            },
            Motion {
                distance_m: 0.1,
                heading_change_rad: 3.2,
            },
        ] {
            assert_eq!(pf.predict(m, &mut rng), Err(FilterError::OutOfRange));
        }
        pf.predict(
            Motion {
                distance_m: MAX_STEP_M,
                heading_change_rad: -3.1,
            },
            &mut rng,
        )
        .unwrap();
        assert_ne!(pf.xs(), &before.0[..]);
        let map: Map<4> = Map::new(far).unwrap();
        assert_eq!(pf.update(&[], &map, &mut rng), Err(FilterError::OutOfRange));
        // The float filter takes the same map.
        let mut fl: ParticleFilter<50> = ParticleFilter::new(FilterConfig::default());
        fl.init_global(&far, 50, &mut rng).unwrap();
        assert!(fl.update(&[], &map, &mut rng).is_ok());
    }

    /// The same cloud in both arithmetics (the fixed one rounds it to its
    /// lanes), a map of `n` landmarks and one detection of each from the
    /// true pose.
    fn twins(seed: u64) -> (ParticleFilter<300>, ParticleFilter<300, Fixed>, Map<8>) {
        let config = FilterConfig {
            recovery: crate::filter::Recovery {
                ratio: 0.0,
                ..crate::filter::Recovery::default()
            },
            ..FilterConfig::default()
        };
        let mut fl: ParticleFilter<300> = ParticleFilter::new(config);
        let mut fx: ParticleFilter<300, Fixed> = ParticleFilter::new(config);
        let (pose, sigma) = (Pose::new(1.0, -2.0, 0.4), [0.05, 0.05, 0.02]);
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(seed);
        fl.init_around(pose, sigma, 300, &mut rng).unwrap();
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(seed);
        fx.init_around(pose, sigma, 300, &mut rng).unwrap();
        let mut map: Map<8> = Map::new(Bounds::square(20.0)).unwrap();
        for (id, (x, y)) in [(4.0f32, 1.0f32), (-3.0, 5.0), (2.0, -8.0)]
            .iter()
            .enumerate()
        {
            let l = crate::map::Landmark::new(id as u16, *x, *y, crate::map::Class::ALL[0]);
            map.push(l).unwrap();
        }
        (fl, fx, map)
    }

    fn assert_close(a: crate::filter::Estimate, b: crate::filter::Estimate, rel: f32) {
        let d = |u: f32, v: f32| (u - v).abs();
        assert!(
            d(a.pose.x, b.pose.x) < 1e-3 && d(a.pose.y, b.pose.y) < 1e-3,
            "{a:?}\n{b:?}"
        );
        assert!(d(a.pose.theta, b.pose.theta) < 1e-3, "{a:?}\n{b:?}");
        for (u, v) in a.cov.iter().zip(&b.cov) {
            assert!(
                d(*u, *v) <= rel * (a.cov[0] + a.cov[3] + a.cov[5]),
                "{a:?}\n{b:?}"
            );
        }
        assert!(d(a.n_eff, b.n_eff) <= rel * a.n_eff, "{a:?}\n{b:?}");
    }

    #[test]
    fn the_integer_moments_and_weights_follow_the_float_ones() {
        let (mut fl, mut fx, map) = twins(8);
        // Equal weights: the moments of the same cloud.
        assert_close(fl.cloud_estimate(), fx.cloud_estimate(), 2e-3);
        // After one update of three bearings (each filter's own weighing
        // pass, the same detections): the weighted moments and n_eff.
        let dets: heapless::Vec<crate::hal::Detection, 4> = (0..3u16)
            .map(|id| {
                let l = map.get(id).unwrap();
                let b = libm::atan2f(l.y + 2.0, l.x - 1.0) - 0.4;
                crate::hal::Detection {
                    bearing_rad: wrap(b + 0.01),
                    class: l.class,
                    landmark_id: Some(id),
                }
            })
            .collect();
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(1);
        let a = fl.update(&dets, &map, &mut rng).unwrap();
        let b = fx.update(&dets, &map, &mut rng).unwrap();
        assert_eq!((a.stages, a.resampled), (b.stages, b.resampled));
        assert!((a.n_eff - b.n_eff).abs() < 0.03 * a.n_eff, "{a:?} {b:?}");
        assert_close(fl.cloud_estimate(), fx.cloud_estimate(), 0.03);
        // The log-weights in nats: the largest 0, the rest as float's.
        let (wl, wx) = (fl.log_weights(), fx.log_weights());
        assert_eq!(wx.iter().copied().max(), Some(0));
        for (u, v) in wl.iter().zip(wx) {
            let v = Fixed::logw_f32(*v);
            assert!((u - v).abs() < 0.05 + 0.02 * u.abs(), "{u} vs {v}");
        }
        // Resampled to equal weights from integer linear weights.
        fx.resample(&mut rng);
        assert!(fx.log_weights().iter().all(|w| *w == 0));
        assert_eq!(fx.n_eff(), 300.0);
    }

    #[test]
    fn positions_saturate_at_the_format_and_headings_wrap() {
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(5);
        let quiet = FilterConfig {
            motion: crate::model::MotionNoise {
                d_per_m: 0.0,
                d_per_rad: 0.0,
                rad_per_rad: 0.0,
                rad_per_m: 0.0,
                floor_m: 0.0,
                floor_rad: 0.0,
            },
            ..FilterConfig::default()
        };
        let mut pf: ParticleFilter<8, Fixed> = ParticleFilter::new(quiet);
        pf.init_around(Pose::new(RANGE_M, 0.0, 0.0), [0.0; 3], 8, &mut rng)
            .unwrap();
        for _ in 0..20_000 {
            let m = Motion {
                distance_m: MAX_STEP_M,
                heading_change_rad: 0.0,
            };
            pf.predict(m, &mut rng).unwrap();
        }
        // 80 km east of +2 km: held at the format's edge, not wrapped west.
        assert!(pf.xs().iter().all(|x| *x == I16F16::MAX), "{:?}", pf.xs());
        let p = pf.particle(0).unwrap();
        assert!(p.theta.abs() < 0.2, "{p:?}");
    }
}
