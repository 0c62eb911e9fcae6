//! The reported estimate, refined: once the cloud is concentrated, a
//! Gauss–Newton (Laplace) step on each update's detections, with the last
//! refined estimate carried through the odometry as its prior.
//!
//! A particle cloud spends its samples on the whole belief, and between
//! resamplings nothing but the motion noise spreads them, so its weighted
//! mean carries a Monte Carlo error on top of the belief's own; in the
//! default scenario that took the position error to about 1.4 times the
//! posterior Cramér–Rao bound. Once the belief is a single narrow mode it is
//! well described by a Gaussian, and the estimate of a Gaussian belief under
//! bearings is a small least-squares problem: the *track* `(m, P)` is
//!
//! - predicted with the step's measured motion (the midpoint model the
//!   particles use) and the configured motion noise:
//!   `P ← F P Fᵀ + B diag(σ_d², σ_θ²) Bᵀ`;
//! - updated by a few Gauss–Newton iterations of
//!   `min (x − m)ᵀ P⁻¹ (x − m) + Σ eᵢ(x)² / σ²` over the step's detections
//!   (the iterated extended Kalman update), whose Hessian inverse is the
//!   posterior covariance reported (the Laplace approximation).
//!
//! A detection with an id is matched to its landmark, once per update at
//! the prior mean. One with a colour only is matched to the same-colour
//! landmark nearest in bearing, again at every Gauss–Newton iterate (the
//! match depends on the pose, and the prior mean is the least accurate
//! pose of the update), and two detections of a colour never share a
//! landmark (each landmark in view gives one detection; the one farther
//! from a shared nearest takes its runner-up). A detection whose
//! innovation is beyond the point where the outlier density overtakes the
//! Gaussian (at most 4σ) is left out, so an outlier, a confused class or a
//! wrong match cannot pull the estimate. One inside the gate enters with
//! the probability that its match is right against the outlier density,
//! for a colour-only detection also against the runner-up landmark of its
//! colour and, with a confusion rate, the nearest landmark of another
//! colour that no detection of its own colour claims (each of which enters
//! too, with its own probability): a wrong, confused or ambiguous match
//! does not count as a certain one, in the estimate or in its covariance.
//! For a colour-only detection the outlier density is the one the
//! detection model gives against a right match (see
//! `class_outlier_density`): an outlier falls in the view, not the whole
//! circle, takes any colour, and competes with one of the landmarks in
//! view, not with a known one.
//! The covariance reported and carried is the inverse of the mixture's
//! *observed* information at the estimate (see `observed_cov`): the
//! Gauss–Newton information less what the association itself would have
//! told, so a match in doubt adds little certainty.
//!
//! The cloud stays in charge. The track starts from the cloud's own moments
//! the first step the cloud is concentrated (position σ under
//! [`REFINE_BELOW_M`], heading σ under [`REFINE_BELOW_RAD`]); it is dropped,
//! and the cloud's moments reported, whenever the cloud is not concentrated
//! (a global start, a kidnapping), when particles were injected or the
//! filter reinitialised, and when it and the cloud disagree (the difference of their means
//! outside the 99.9 % ellipse of the sum of their covariances) — unless the
//! track's mean fits the update's detections better (by their ids, or, with
//! colours only, each against the nearest landmark of its colour), in
//! which case the cloud is moved onto the track (a tight cloud settled on a
//! slightly wrong pose cannot diffuse out of it; outliers-5's seed 43 sat
//! 0.7 m off for 600 steps, and camera-90-noisy's seed 3 0.6 m off for 500,
//! the track restarted onto it every few steps). It restarts from the cloud at the next
//! concentrated update. When the track gives way it restarts at the cloud's
//! mean with the covariance of either being right (`½ Pc + ½ (Pt + d dᵀ)`
//! about the cloud's mean, `d` the difference): a cloud short of distinct
//! samples can be far tighter than its error, and the track would
//! otherwise inherit that.
//!
//! The covariance reported is the track's, widened by the offset its
//! innovations keep pointing to over a window of updates when they fail a
//! χ² test (see [`Drift`]): a track started from such a cloud can still sit
//! half a metre off at a σ of centimetres, and the test finds it where a
//! single step cannot. The track's own covariance, which weighs each update
//! against its prior, is not widened (a less smoothed estimate), so the
//! estimate is the same and only what it claims changes; a restart from
//! the cloud starts from the widened one.
//!
//! A concentrated cloud can also be sure of a pose a metre off (after a
//! kidnapping, the cloud that re-converged from the injected particles),
//! and the track, started from it, with it. So with known ids each update
//! whose detections fit the cloud's mean poorly searches nearby: the
//! least-squares fit of every detection from the mean under a weak prior,
//! then the gated Gauss–Newton update from there. If the pose found
//! explains the step as a right pose does (three quarters of the
//! detections inside the gate) and fits it better than the mean by
//! [`LOCAL_WINS_NATS`], and either by more than [`LOCAL_JUMP_FLOORS`]
//! outlier floors or in [`LOCAL_STEPS`] updates in a row at about the same
//! offset, the cloud is moved onto it and widened to [`LOCAL_SPREAD`]
//! times its σ, and the track restarts from the cloud. (With a
//! kidnapping's evidence the search finds the new pose tens of metres away
//! in one update.)
//!
//! An update in which fewer than half of the
//! detections agree with the track (a step of mostly confused colours and
//! outliers) leaves it at its prediction; it used to restart it from the
//! cloud, with the cloud's covariance, and an impoverished cloud then set
//! the track's error at several times its σ for hundreds of steps. With
//! known ids, though, such an update whose detections the cloud's mean
//! explains better gives the track way to the cloud (as when they
//! disagree): a track whose error outgrew its gate after a blind drive
//! otherwise refuses every detection and is never corrected. Its cost is
//! O(detections × landmarks) per update (colour-only: per iterate, plus
//! O(detections²) to keep one landmark per detection), independent of the
//! particle count.
//!
//! # Examples
//!
//! ```
//! use firmware::filter::{FilterConfig, ParticleFilter};
//! use firmware::hal::Detection;
//! use firmware::map::{Bounds, Class, Landmark, Map};
//! use firmware::model::Pose;
//! use rand_core::SeedableRng;
//!
//! let mut map: Map<8> = Map::new(Bounds::square(20.0)).unwrap();
//! for (i, (x, y)) in [(10.0, 0.0), (0.0, 10.0), (-10.0, 0.0), (0.0, -10.0)].iter().enumerate() {
//!     map.push(Landmark::new(i as u16, *x, *y, Class::Red)).unwrap();
//! }
//! let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(3);
//! let mut pf: ParticleFilter<500> = ParticleFilter::new(FilterConfig::default());
//! pf.init_around(Pose::ORIGIN, [0.05, 0.05, 0.01], 500, &mut rng).unwrap();
//! let dets: Vec<Detection> = map
//!     .iter()
//!     .map(|l| Detection::with_id(Pose::ORIGIN.bearing_to(l.x, l.y), l.class, l.id))
//!     .collect();
//! for _ in 0..3 {
//!     pf.update(&dets, &map, &mut rng).unwrap();
//! }
//! assert!(pf.is_refined());
//! let est = pf.estimate();
//! assert!(est.pose.x.abs() < 0.05 && est.pose.y.abs() < 0.05);
//! ```

mod drift;

pub(super) use drift::Drift;
use drift::Pull;

use super::measurement::{Assoc, Target};
use super::{Arith, Estimate, ParticleFilter, UpdateReport};
use crate::geometry::wrap;
use crate::map::Map;
use crate::math::{self, kernel};
use crate::model::{Motion, Pose};

/// The cloud counts as concentrated, and the estimate is refined, while its
/// position σ `√(σx² + σy²)` is under this, metres.
pub const REFINE_BELOW_M: f32 = 0.5;
/// … and its heading σ under this, radians.
pub const REFINE_BELOW_RAD: f32 = 0.1;
/// Gauss–Newton iterations per update (at most: an arithmetic may stop
/// sooner, [`Arith::CONVERGED_M`]).
pub const ITERATIONS: usize = 3;
/// The track and the cloud disagree when the NEES of the difference of
/// their means under the sum of their covariances exceeds this (χ²₃ 99.9 %).
pub const DISAGREE_NEES: f32 = 16.27;
/// A detection is left out when its squared innovation exceeds this many
/// bearing variances (or where the outlier density overtakes the Gaussian,
/// if sooner).
pub const GATE_SIGMAS_SQ: f32 = 16.0;

/// Fewer than half of at least this many detections within the gate: the
/// track and the step disagree, and the track is dropped.
pub const MIN_DETECTIONS_TO_DISAGREE: usize = 4;

/// When the track and the cloud disagree, the track wins (and the cloud is
/// moved onto it) if the update's known-id detections fit its mean better
/// than the cloud's by more than this, nats.
pub const TRACK_WINS_NATS: f32 = 1.0;

/// The cloud is moved to a pose nearby that the update's known-id
/// detections fit better than its mean by more than this, nats (a search
/// from the mean finds the single-step fit, which at the right pose gains
/// about `χ²₃ / 2` ≈ 1.5 nats on the mean; a cloud a metre off loses tens).
pub const LOCAL_WINS_NATS: f32 = 8.0;

/// … and moved there at once if it fits better by more than this many
/// outlier floors (no single detection, a landmark passed at arm's length
/// say, can gain more than one floor), …
pub const LOCAL_JUMP_FLOORS: f32 = 3.0;

/// … or after this many updates in a row found it, each within
/// [`LOCAL_AGAIN_M`] or half the offset, whichever is more (in x and in
/// y), of the last one's offset.
pub const LOCAL_STEPS: u8 = 3;

/// See [`LOCAL_STEPS`], metres.
pub const LOCAL_AGAIN_M: f32 = 0.3;

/// Squared innovations at the mean, in bearing variances, under which the
/// local search cannot gain [`LOCAL_WINS_NATS`] (see `local_search`):
/// twice the threshold, less 0.1 % for rounding.
const CANNOT_WIN_VARIANCES: f32 = 2.0 * LOCAL_WINS_NATS * 0.999;

/// The local search's least-squares iterations at most (8 recovered
/// no faster on seeds 1–200 and 1001–1200 and pooled worse), …
pub const LOCAL_ITERATIONS: usize = 3;

/// … stopping once a step moves the pose by less than this, metres
/// (`|dx| + |dy|`).
pub const LOCAL_CONVERGED_M: f32 = 0.01;

/// A cloud moved by the local search is widened to this many times the
/// found pose's σ (per axis), if narrower.
pub const LOCAL_SPREAD: f32 = 2.0;

/// What the local search's prior adds to the cloud's covariance
/// (`[xx, xy, xθ, yy, yθ, θθ]`): a metre in position, 0.1 rad in heading,
/// so the search reaches a mode a metre or two away.
pub const LOCAL_PRIOR: [f32; 6] = [1.0, 0.0, 0.0, 1.0, 0.0, 0.01];

/// A symmetric 3×3 matrix over `(x, y, θ)`, upper triangle row by row:
/// `[xx, xy, xθ, yy, yθ, θθ]`.
pub(super) type Sym = [f32; 6];

fn full(a: &Sym) -> [[f32; 3]; 3] {
    [[a[0], a[1], a[2]], [a[1], a[3], a[4]], [a[2], a[4], a[5]]]
}

fn upper(m: &[[f32; 3]; 3]) -> Sym {
    [
        m[0][0],
        0.5 * (m[0][1] + m[1][0]),
        0.5 * (m[0][2] + m[2][0]),
        m[1][1],
        0.5 * (m[1][2] + m[2][1]),
        m[2][2],
    ]
}

/// `A S Aᵀ` for a 3×3 `A`.
fn congruent(a: &[[f32; 3]; 3], s: &Sym) -> Sym {
    let s = full(s);
    let mut t = [[0.0f32; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            t[i][j] = (a[i][0] * s[0][j] + a[i][1] * s[1][j]) + a[i][2] * s[2][j];
        }
    }
    let mut out = [[0.0f32; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = (t[i][0] * a[j][0] + t[i][1] * a[j][1]) + t[i][2] * a[j][2];
        }
    }
    upper(&out)
}

/// `F S Fᵀ` for the motion Jacobian `F = [[1, 0, a], [0, 1, b], [0, 0, 1]]`:
/// [`congruent`]'s sums without its products with `F`'s zeros and ones
/// (30 operations where it takes 99, ~5 000 instructions a call in soft
/// float on the Cortex-M0). The same bits wherever those products and the
/// sums with them are exact, which is wherever no entry of `S` (or of
/// `F S`) is a zero of the other sign than the one `congruent`'s sum
/// gives, or infinite (`0 · ∞`): a track's covariance has none.
fn sheared(s: &Sym, a: f32, b: f32) -> Sym {
    let [xx, xy, xt, yy, yt, tt] = *s;
    // `T = F S`: rows 0 and 1 take `a`, `b` times row 2.
    let t0 = [xx + a * xt, xy + a * yt, xt + a * tt];
    let t1 = [xy + b * xt, yy + b * yt, yt + b * tt];
    let t2 = [xt, yt, tt];
    // `T Fᵀ`, symmetrised as [`upper`] does.
    let m01 = t0[1] + b * t0[2];
    let m10 = t1[0] + a * t1[2];
    let m20 = t2[0] + a * t2[2];
    let m21 = t2[1] + b * t2[2];
    [
        t0[0] + a * t0[2],
        0.5 * (m01 + m10),
        0.5 * (t0[2] + m20),
        t1[1] + b * t1[2],
        0.5 * (t1[2] + m21),
        t2[2],
    ]
}

/// The inverse of a symmetric positive-definite matrix, by cofactors; none
/// if it is not positive definite or not finite.
pub(super) fn inverse(a: &Sym) -> Option<Sym> {
    let [xx, xy, xt, yy, yt, tt] = *a;
    let c00 = yy * tt - yt * yt;
    let c01 = xt * yt - xy * tt;
    let c02 = xy * yt - xt * yy;
    let det = (xx * c00 + xy * c01) + xt * c02;
    let minor = xx * yy - xy * xy;
    if !(xx > 0.0 && minor > 0.0 && det > 0.0 && det.is_finite()) {
        return None;
    }
    let c11 = xx * tt - xt * xt;
    let c12 = xt * xy - xx * yt;
    let inv = 1.0 / det;
    let out = [
        c00 * inv,
        c01 * inv,
        c02 * inv,
        c11 * inv,
        c12 * inv,
        minor * inv,
    ];
    out.iter().all(|v| v.is_finite()).then_some(out)
}

fn mul_vec(a: &Sym, v: [f32; 3]) -> [f32; 3] {
    [
        (a[0] * v[0] + a[1] * v[1]) + a[2] * v[2],
        (a[1] * v[0] + a[3] * v[1]) + a[4] * v[2],
        (a[2] * v[0] + a[4] * v[1]) + a[5] * v[2],
    ]
}

/// `vᵀ A⁻¹ v`, infinite when `A` is not positive definite.
pub(super) fn nees(a: &Sym, v: [f32; 3]) -> f32 {
    match inverse(a) {
        Some(i) => {
            let w = mul_vec(&i, v);
            (v[0] * w[0] + v[1] * w[1]) + v[2] * w[2]
        }
        None => f32::INFINITY,
    }
}

/// The bearing of `(lx, ly)` from `x`, relative to its heading (unwrapped).
fn bearing_from<A: Arith>(x: Pose, lx: f32, ly: f32) -> f32 {
    A::atan2(ly - x.y, lx - x.x) - x.theta
}

/// The refinement's matched detections: landmark position, bearing, the
/// probability that the match is right, and the candidate's prior odds
/// against a right-colour match (1, or a confused colour's); three per
/// detection at most.
type Targets = heapless::Vec<Target5, { 3 * crate::hal::MAX_DETECTIONS }>;

/// One of [`Targets`]: `(landmark x, landmark y, bearing, weight, odds)`.
type Target5 = (f32, f32, f32, f32, f32);

/// Per detection kept by [`ParticleFilter::match_targets`]: how many of the
/// [`Targets`] (in order) are its candidates, and its wrong-match density
/// (for the covariance, [`observed_cov`]).
type Groups = heapless::Vec<(u8, f32), { crate::hal::MAX_DETECTIONS }>;

/// How many of the known-id detections `assoc` fall inside the squared
/// innovation `gate` at `p`, and the sum of their squared innovations.
fn known_inside<A: Arith>(p: Pose, assoc: &[Assoc], gate: f32) -> (usize, f32) {
    let (mut inside, mut sum) = (0usize, 0.0f32);
    let at = A::ref_at(p);
    for a in assoc {
        if let Target::Known { x, y } = a.target {
            let e = innovation::<A>(&at, p, (x, y), a.bearing);
            let e2 = e * e;
            if e2 <= gate {
                inside += 1;
            }
            sum += e2;
        }
    }
    (inside, sum)
}

/// The wrapped innovation of bearing `z` to landmark `l` at `p` (`at`: the
/// same in the arithmetic's formats, [`Arith::ref_innovation`]).
fn innovation<A: Arith>(at: &A::RefAt, p: Pose, l: (f32, f32), z: f32) -> f32 {
    match A::ref_innovation(at, &A::ref_target(l.0, l.1, z, 1.0)) {
        Some(e) => e,
        None => wrap(z - bearing_from::<A>(p, l.0, l.1)),
    }
}

/// Adds one bearing `z` to landmark `l`, weighed `wv` (its weight over the
/// bearing variance), to a Gauss–Newton step at `x`: `hhᵀ·wv` to the
/// information `info`, `h·e·wv` to the gradient `g` (`h` the bearing's
/// Jacobian, `e` its wrapped innovation); returns `e²·wv`. A landmark at
/// `x` or a NaN distance adds nothing.
fn add_bearing<A: Arith>(
    info: &mut Sym,
    g: &mut [f32; 3],
    x: Pose,
    l: (f32, f32),
    z: f32,
    wv: f32,
) -> f32 {
    let (dx, dy) = (l.0 - x.x, l.1 - x.y);
    let r2 = dx * dx + dy * dy;
    if r2.is_nan() || r2 <= 0.0 {
        return 0.0;
    }
    let (h0, h1) = (dy / r2, -dx / r2);
    let e = wrap(z - bearing_from::<A>(x, l.0, l.1));
    let (a0, a1) = add_jacobian_outer::<A>(info, h0, h1, wv);
    // `h · e · wv`, the `−1`'s product a negation (exact).
    let ew = e * wv;
    g[2] -= ew;
    if A::FEWER_F32_OPS {
        // From `h · wv` and `e · wv`: three soft-float multiplies fewer.
        g[0] += a0 * e;
        g[1] += a1 * e;
        e * ew
    } else {
        g[0] += h0 * e * wv;
        g[1] += h1 * e * wv;
        e * e * wv
    }
}

/// `info += s · h hᵀ` for a bearing's Jacobian `h = [h0, h1, −1]`, with
/// the bits of `outer(h)` scaled by `s` ([`outer`]): the products with
/// the `−1` are negations and `s` itself (exact), so five soft-float
/// multiplies fewer on the Cortex-M0; returns `(h0 · s, h1 · s)`. Under
/// [`Arith::FEWER_F32_OPS`] the products are `h0 · (h0 · s)` and so on,
/// three multiplies fewer again.
fn add_jacobian_outer<A: Arith>(info: &mut Sym, h0: f32, h1: f32, s: f32) -> (f32, f32) {
    let (a0, a1) = (h0 * s, h1 * s);
    if A::FEWER_F32_OPS {
        info[0] += h0 * a0;
        info[1] += h1 * a0;
        info[3] += h1 * a1;
    } else {
        info[0] += h0 * h0 * s;
        info[1] += h0 * h1 * s;
        info[3] += h1 * h1 * s;
    }
    info[2] -= a0;
    info[4] -= a1;
    info[5] += s;
    (a0, a1)
}

/// The refinement's targets in the arithmetic's own formats
/// ([`Arith::RefTarget`]), converted once a match (an update, for ids).
type RefTargets<A> = heapless::Vec<<A as Arith>::RefTarget, { 3 * crate::hal::MAX_DETECTIONS }>;

/// [`RefTargets`] of `targets`.
fn ref_targets<A: Arith>(targets: &[Target5], out: &mut RefTargets<A>) {
    out.clear();
    for &(lx, ly, z, w, _) in targets {
        // Cannot overflow: as many as the targets.
        let _ = out.push(A::ref_target(lx, ly, z, w));
    }
}

/// One Gauss–Newton iterate's normal equations: the information, the
/// gradient and the weighted squared innovations, summed bearing by
/// bearing. Where the arithmetic has an integer form of a bearing's terms
/// ([`Arith::normal_terms`], `Fixed`), they are summed in `i64` and
/// converted to `f32` once, at [`Normal::finish`]; the rest (all of
/// `Float`'s, bit for bit as [`add_bearing`] always added them) in `f32`.
struct Normal {
    info: Sym,
    g: [f32; 3],
    sq: f32,
    inv_var: f32,
    ints: [i64; 10],
    any: bool,
}

impl Normal {
    /// From the prior information `info` and gradient `g`, for bearings of
    /// variance `1 / inv_var`.
    fn start(info: Sym, g: [f32; 3], inv_var: f32) -> Self {
        Normal {
            info,
            g,
            sq: 0.0,
            inv_var,
            ints: [0; 10],
            any: false,
        }
    }

    /// Adds bearing `z` to landmark `l` at `x`, weighed `w` (`t`, `at`: the
    /// same in the arithmetic's formats).
    #[allow(clippy::too_many_arguments)]
    fn add<A: Arith>(
        &mut self,
        at: &A::RefAt,
        t: &A::RefTarget,
        x: Pose,
        l: (f32, f32),
        z: f32,
        w: f32,
    ) {
        match A::normal_terms(at, t) {
            Some(terms) => {
                for (s, v) in self.ints.iter_mut().zip(&terms) {
                    *s += *v;
                }
                self.any = true;
            }
            None => {
                self.sq += add_bearing::<A>(&mut self.info, &mut self.g, x, l, z, w * self.inv_var);
            }
        }
    }

    /// The information, the gradient and the weighted squared innovations.
    fn finish<A: Arith>(mut self) -> (Sym, [f32; 3], f32) {
        if self.any {
            let f = |v: i64| A::normal_f32(v) * self.inv_var;
            for (s, v) in self.info.iter_mut().zip(&self.ints[..6]) {
                *s += f(*v);
            }
            for (s, v) in self.g.iter_mut().zip(&self.ints[6..9]) {
                *s += f(*v);
            }
            self.sq += f(self.ints[9]);
        }
        (self.info, self.g, self.sq)
    }
}

/// Whether the update has at least [`MIN_DETECTIONS_TO_DISAGREE`]
/// detections, every one with an id.
fn known_only(assoc: &[Assoc]) -> bool {
    assoc.len() >= MIN_DETECTIONS_TO_DISAGREE
        && assoc
            .iter()
            .all(|a| matches!(a.target, Target::Known { .. }))
}

/// Whether the update has at least [`MIN_DETECTIONS_TO_DISAGREE`]
/// detections, every one with a colour only.
fn class_only(assoc: &[Assoc]) -> bool {
    assoc.len() >= MIN_DETECTIONS_TO_DISAGREE
        && assoc.iter().all(|a| matches!(a.target, Target::Class(_)))
}

/// `x − m` with the heading wrapped.
pub(super) fn diff(x: Pose, m: Pose) -> [f32; 3] {
    [x.x - m.x, x.y - m.y, kernel::wrap(x.theta - m.theta)]
}

/// The probability that a match is right: its Gaussian `g = e^{−e²/2σ²}`
/// at its innovation against `others`, the same for the other candidate of
/// its colour plus the density of a wrong match (an outlier, a confused
/// colour) relative to the inlier peak: `g / (g + others)`. A detection
/// enters the refinement on each candidate with this weight (the E-step of
/// the mixture the particles are weighed by), so an ambiguous match, a
/// confused colour or an outlier that falls near a landmark of its colour
/// neither pulls the estimate nor shrinks its covariance as if it were
/// certainly right.
fn match_weight(g: f32, others: f32) -> f32 {
    if g + others > 0.0 {
        g / (g + others)
    } else {
        1.0
    }
}

/// The density of an outlier against a colour-only detection's right
/// match, relative to the right match's peak, with `in_view` landmarks in
/// view. A detection is an outlier with probability `π = outlier_prob`, its
/// bearing then uniform over the view's width `W` and its colour any of
/// the [`Class::COUNT`](crate::map::Class::COUNT) with equal chance; else
/// it comes from one of the `K` landmarks in view, each alike, in its own
/// colour with probability `1 − c`. Against the right landmark's term
/// `(1 − π)(1 − c)/K · N(e; 0, σ²)` at its peak that is
///
/// `ρ = π/(1 − π) · K σ√(2π) / (Class::COUNT · (1 − c) · W)`,
///
/// which is [`FilterConfig::outlier_floor`](super::FilterConfig::outlier_floor)'s
/// density (the full circle, one source) times `K · 2π / (Class::COUNT ·
/// (1 − c) · W)`: with 90° of view and ten landmarks in it, about fifteen
/// times as large. 0 without an outlier probability.
fn class_outlier_density(config: &super::FilterConfig, in_view: usize) -> f32 {
    let p = config.outlier_prob;
    if p <= 0.0 {
        return 0.0;
    }
    let width = 2.0 * config.fov_half_rad.min(math::PI);
    let sources = in_view.max(1) as f32;
    let colours = crate::map::Class::COUNT as f32;
    let right = (1.0 - p) * (1.0 - config.class_confusion) / sources;
    (p / (colours * width)) * (config.bearing_sigma_rad * math::sqrt(math::TAU)) / right
}

/// `v vᵀ`, upper triangle row by row (a [`Sym`]).
fn outer(v: [f32; 3]) -> Sym {
    [
        v[0] * v[0],
        v[0] * v[1],
        v[0] * v[2],
        v[1] * v[1],
        v[1] * v[2],
        v[2] * v[2],
    ]
}

/// The covariance about the cloud's mean when the track (`prior`) and the
/// cloud disagree by `d` (track − cloud): with either equally likely to be
/// right, the second moment about the cloud's mean is
/// `½ Pc + ½ (Pt + d dᵀ)`.
fn disagreement_cov(cloud: &Sym, track: &Sym, d: [f32; 3]) -> Sym {
    let dd = outer(d);
    let mut out = [0.0f32; 6];
    for (((o, c), t), dd) in out.iter_mut().zip(cloud).zip(track).zip(&dd) {
        *o = 0.5 * (*c + (*t + *dd));
    }
    out
}

/// `t` carried through a measured motion: the midpoint step the particles
/// take, its noise through the motion Jacobians.
pub(super) fn predicted(t: &Estimate, motion: Motion, sd: f32, sr: f32) -> Estimate {
    let (d, r) = (motion.distance_m, motion.heading_change_rad);
    let a = t.pose.theta + 0.5 * r;
    let (s, c) = kernel::sin_cos(a);
    let p = sheared(&t.cov, -d * s, d * c);
    // B diag(σd², σθ²) Bᵀ with B = [[c, −½ d s], [s, ½ d c], [0, 1]].
    let (bdx, bdy) = (-0.5 * d * s, 0.5 * d * c);
    let (vd, vr) = (sd * sd, sr * sr);
    let q = [
        c * c * vd + bdx * bdx * vr,
        c * s * vd + bdx * bdy * vr,
        bdx * vr,
        s * s * vd + bdy * bdy * vr,
        bdy * vr,
        vr,
    ];
    let mut cov = p;
    for (v, q) in cov.iter_mut().zip(&q) {
        *v += *q;
    }
    let pose = Pose {
        x: t.pose.x + d * c,
        y: t.pose.y + d * s,
        theta: kernel::wrap(t.pose.theta + r),
    };
    Estimate {
        pose,
        cov,
        n_eff: t.n_eff,
    }
}

impl<const N: usize, A: Arith> ParticleFilter<N, A> {
    /// Whether the estimate is the refined one (the cloud is concentrated
    /// and the track agrees with it), rather than the cloud's moments.
    pub fn is_refined(&self) -> bool {
        self.track.is_some()
    }

    /// The cloud's own moments (weighted mean, circular mean heading,
    /// covariance), whatever the refinement reports.
    pub fn cloud_estimate(&self) -> Estimate {
        match self.cached {
            Some(e) => e,
            None => self.fresh_estimate(),
        }
    }

    /// Carries the track (and the probe, `filter::probe`) through a
    /// measured motion.
    pub(super) fn predict_track(&mut self, motion: Motion, sd: f32, sr: f32) {
        self.track = self.track.map(|t| predicted(&t, motion, sd, sr));
        self.probe = self.probe.map(|(p, n)| (predicted(&p, motion, sd, sr), n));
    }

    /// Refines the estimate on the update's associated detections (see the
    /// module docs), after the cloud's update. Never inlined: its
    /// per-detection arrays then share no frame with the update's
    /// weighing pass (the deeper of the two on a 16 KB Cortex-M0).
    #[inline(never)]
    pub(super) fn refine<const L: usize>(
        &mut self,
        assoc: &[Assoc],
        map: &Map<L>,
        report: &UpdateReport,
    ) {
        let cloud = self.cloud_estimate();
        let concentrated = cloud.position_sigma() < REFINE_BELOW_M
            && cloud.heading_sigma() < REFINE_BELOW_RAD
            && cloud.pose.is_finite();
        let found = if concentrated {
            self.local_search(&cloud, assoc, map)
        } else {
            None
        };
        // A pose found again and again at the same offset, or found once by
        // a margin no single odd detection can give: the cloud is stuck on
        // a worse fit (a tight cloud cannot diffuse to it), and moves there.
        let (jump, again) = (self.outliers().floor * -LOCAL_JUMP_FLOORS, LOCAL_AGAIN_M);
        self.search = match (found, self.search) {
            (Some((p, gain)), prev) => {
                let d = diff(p.pose, cloud.pose);
                let near = kernel::max(again, 0.5 * kernel::max(d[0].abs(), d[1].abs()));
                let count = match prev {
                    Some((q, k)) if (q[0] - d[0]).abs() < near && (q[1] - d[1]).abs() < near => {
                        k.saturating_add(1)
                    }
                    _ => 1,
                };
                if count >= LOCAL_STEPS || gain > jump {
                    self.move_cloud(&cloud, &p);
                    self.search = None;
                    self.track = None;
                    return;
                } else {
                    Some((d, count))
                }
            }
            (None, _) => None,
        };
        if !concentrated || report.injected > 0 || report.reinitialised {
            self.track = None;
            return;
        }
        let Some(prior) = self.track else {
            // Start from the cloud, which holds this step's detections.
            self.track = Some(cloud);
            self.drift = Drift::NONE;
            return;
        };
        let both = {
            let mut s = prior.cov;
            for (v, c) in s.iter_mut().zip(&cloud.cov) {
                *v += *c;
            }
            s
        };
        let d = diff(prior.pose, cloud.pose);
        let apart = nees(&both, d);
        if apart.is_nan() || apart >= DISAGREE_NEES {
            if !self.track_fits_better(prior.pose, cloud.pose, assoc, map) {
                self.restart_track(&cloud, &prior, d);
                return;
            }
            // The cloud is stuck on a worse fit than the track (a tight
            // cloud cannot diffuse to a mode a metre away): it follows.
            self.shift_cloud(d);
        } else if self.step_refuses_track(prior.pose, cloud.pose, assoc, map) {
            // The track's gate shuts out the detections that would correct
            // it, and no update would ever move it: it gives way.
            self.restart_track(&cloud, &prior, d);
            return;
        }
        self.track = match self.gauss_newton(prior, assoc, map) {
            Some((t, pull)) if t.pose.is_finite() => {
                let offset = if self.class_only {
                    drift::Offset::Estimated
                } else {
                    drift::Offset::Tested
                };
                self.drift.add(&pull, &prior.cov, offset);
                Some(Estimate {
                    n_eff: cloud.n_eff,
                    ..t
                })
            }
            // The step's detections disagree with the track: they do not
            // update it, and the track keeps its prediction.
            _ => Some(Estimate {
                n_eff: cloud.n_eff,
                ..prior
            }),
        };
    }

    /// Restarts the track at the cloud's mean, with the covariance of either
    /// being right about it (`prior` as reported, see [`Drift`]; `d` is
    /// track − cloud), and no evidence yet against it.
    fn restart_track(&mut self, cloud: &Estimate, prior: &Estimate, d: [f32; 3]) {
        self.track = Some(Estimate {
            cov: disagreement_cov(&cloud.cov, &self.drift.widened(&prior.cov), d),
            ..*cloud
        });
        self.drift = Drift::NONE;
    }

    /// Whether this update's detections (at least
    /// [`MIN_DETECTIONS_TO_DISAGREE`] of them, all with ids or all colour
    /// only) fit the track's mean better than the cloud's by
    /// [`TRACK_WINS_NATS`] of the floored log-likelihood.
    fn track_fits_better<const L: usize>(
        &self,
        track: Pose,
        cloud: Pose,
        assoc: &[Assoc],
        map: &Map<L>,
    ) -> bool {
        (known_only(assoc) || class_only(assoc))
            && self.fit(track, assoc, map) > self.fit(cloud, assoc, map) + TRACK_WINS_NATS
    }

    /// Whether this update's known-id detections (at least
    /// [`MIN_DETECTIONS_TO_DISAGREE`], all with ids: one or two bearings
    /// cannot tell a frozen track from an odd detection, see obs-one) refuse
    /// the track while the cloud explains them: fewer than half of them inside
    /// the gate at the track's mean, and a better fit at the cloud's by
    /// [`TRACK_WINS_NATS`]. A track whose error has outgrown the gate (a
    /// heading 12° off after a blind drive, against a gate of 4σ = 8°) is
    /// never corrected: the gated update leaves out every detection, so
    /// it keeps its prediction, and its covariance, near the cloud's,
    /// hides the disagreement (seeds 1068 and 1149 at 60° of view: the
    /// cloud back within 0.1 m, the track frozen a metre off for 250
    /// steps).
    fn step_refuses_track<const L: usize>(
        &self,
        track: Pose,
        cloud: Pose,
        assoc: &[Assoc],
        map: &Map<L>,
    ) -> bool {
        if !known_only(assoc) {
            return false;
        }
        let (_, gate) = self.bearing_gate();
        2 * known_inside::<A>(track, assoc, gate).0 < assoc.len()
            && self.fit(cloud, assoc, map) > self.fit(track, assoc, map) + TRACK_WINS_NATS
    }

    /// The floored log-likelihood of the update's detections at `p` (the
    /// particles' robust measurement model): a known-id detection against
    /// its landmark, floored at the outlier floor; a colour-only one against
    /// the landmark of its colour nearest in bearing, floored no lower than
    /// the gate (−½ · 16 variances: a colour the map does not hold near the
    /// bearing costs no more than a miss).
    fn fit<const L: usize>(&self, p: Pose, assoc: &[Assoc], map: &Map<L>) -> f32 {
        let inv2var = 0.5 / (self.config.bearing_sigma_rad * self.config.bearing_sigma_rad);
        let floor = self.outliers().floor;
        let class_floor = kernel::max(floor, -0.5 * GATE_SIGMAS_SQ);
        let ll = |z: f32, x: f32, y: f32| {
            let e = wrap(z - bearing_from::<A>(p, x, y));
            -inv2var * e * e
        };
        let at = A::ref_at(p);
        let mut sum = 0.0f32;
        for a in assoc {
            match a.target {
                Target::Known { x, y } => {
                    let e = innovation::<A>(&at, p, (x, y), a.bearing);
                    sum += kernel::max(-inv2var * e * e, floor);
                }
                Target::Class(class) => {
                    let mut best = class_floor;
                    for l in map.iter().filter(|l| l.class == class) {
                        best = kernel::max(best, ll(a.bearing, l.x, l.y));
                    }
                    sum += best;
                }
            }
        }
        sum
    }

    /// A pose near the concentrated cloud's mean that this update's
    /// known-id detections (at least [`MIN_DETECTIONS_TO_DISAGREE`], all
    /// with ids) fit better than the mean by [`LOCAL_WINS_NATS`], with the
    /// gain; searched for when one of them is beyond the gate at the mean
    /// or their squared innovations there sum to more than one bearing
    /// variance each (see the module docs).
    ///
    /// The search is the least-squares fit of every detection, ungated,
    /// from the mean under a weak prior (the cloud's covariance widened by
    /// [`LOCAL_PRIOR`]), then the refinement's gated Gauss–Newton update
    /// from there (so an outlier that pulled the fit is left out again).
    fn local_search<const L: usize>(
        &self,
        cloud: &Estimate,
        assoc: &[Assoc],
        map: &Map<L>,
    ) -> Option<(Estimate, f32)> {
        if !known_only(assoc) {
            return None;
        }
        let (var, gate) = self.bearing_gate();
        let m = cloud.pose;
        // Worth a search when a detection is beyond the gate at the mean
        // or the squared innovations sum to more than their expectation
        // (one bearing variance each).
        let (inside, sum) = known_inside::<A>(m, assoc, gate);
        let beyond = inside < assoc.len();
        let poor = sum > assoc.len() as f32 * var;
        // Nor can a search win where the mean's whole misfit is under
        // [`LOCAL_WINS_NATS`]: the gain is `fit(found) − fit(m)` with
        // `fit ≤ 0` everywhere, so at most `−fit(m) = Σ min(e²/2σ², −floor)
        // ≤ sum / 2σ²` (the same innovations), and it must exceed the
        // threshold. The margin covers the two sums' rounding (~10⁻⁶
        // relative), so the search is skipped only where it returns
        // nothing anyway: the same bits, for a search that ran at a third
        // of the updates at ten detections (a χ²₁₀ above its mean) and
        // found nothing.
        if !(beyond || poor) || sum <= CANNOT_WIN_VARIANCES * var {
            return None;
        }
        let mut wide = cloud.cov;
        for (v, w) in wide.iter_mut().zip(&LOCAL_PRIOR) {
            *v += *w;
        }
        let info0 = inverse(&wide)?;
        let inv_var = 1.0 / var;
        // The known ids' targets in the arithmetic's formats, once.
        let mut refs: RefTargets<A> = heapless::Vec::new();
        if A::INTEGER_NORMAL {
            for a in assoc {
                if let Target::Known { x: lx, y: ly } = a.target {
                    // Cannot overflow: one per detection.
                    let _ = refs.push(A::ref_target(lx, ly, a.bearing, 1.0));
                }
            }
        }
        let mut x = m;
        for _ in 0..LOCAL_ITERATIONS {
            let g0 = mul_vec(&info0, diff(m, x));
            let known = assoc.iter().filter_map(|a| match a.target {
                Target::Known { x, y } => Some((x, y, a.bearing)),
                Target::Class(_) => None,
            });
            let (info, g) = if A::INTEGER_NORMAL {
                let mut normal = Normal::start(info0, g0, inv_var);
                let at = A::ref_at(x);
                for ((lx, ly, z), t) in known.zip(&refs) {
                    normal.add::<A>(&at, t, x, (lx, ly), z, 1.0);
                }
                let (info, g, _) = normal.finish::<A>();
                (info, g)
            } else {
                let (mut info, mut g) = (info0, g0);
                for (lx, ly, z) in known {
                    add_bearing::<A>(&mut info, &mut g, x, (lx, ly), z, inv_var);
                }
                (info, g)
            };
            let step = mul_vec(&inverse(&info)?, g);
            x = Pose {
                x: x.x + step[0],
                y: x.y + step[1],
                theta: kernel::wrap(x.theta + step[2]),
            };
            if step[0].abs() + step[1].abs() < LOCAL_CONVERGED_M {
                break;
            }
        }
        let (polished, _) = self.gauss_newton(
            Estimate {
                pose: x,
                cov: wide,
                n_eff: cloud.n_eff,
            },
            assoc,
            map,
        )?;
        // The pose found must explain the step as a right pose does (all
        // but the odd outlier inside the gate), not only better than the
        // mean: a cloud a kidnapping left behind fits nothing nearby, and
        // moving it to the least bad pose would only hold off the lost
        // test.
        if 4 * known_inside::<A>(polished.pose, assoc, gate).0 < 3 * assoc.len() {
            return None;
        }
        let wins = LOCAL_WINS_NATS;
        let gain = self.fit(polished.pose, assoc, map) - self.fit(m, assoc, map);
        (polished.pose.is_finite() && gain > wins).then_some((polished, gain))
    }

    /// Moves the cloud (moments `cloud`) onto the pose the local search
    /// found (`to`, with its one-update covariance): centred on its mean and
    /// widened, per axis, to [`LOCAL_SPREAD`] times its σ if narrower, so
    /// the particles, not the search's single update, settle the pose.
    pub(super) fn move_cloud(&mut self, cloud: &Estimate, to: &Estimate) {
        let scale = |have: f32, want: f32| {
            let (have, want) = (math::sqrt(have), LOCAL_SPREAD * math::sqrt(want));
            if have > 0.0 && want > have {
                want / have
            } else {
                1.0
            }
        };
        let (kx, ky, kt) = (
            scale(cloud.cov[0], to.cov[0]),
            scale(cloud.cov[3], to.cov[3]),
            scale(cloud.cov[5], to.cov[5]),
        );
        let (c, p) = (cloud.pose, to.pose);
        for i in 0..self.len {
            let x = A::pos_f32(self.x[i]);
            let y = A::pos_f32(self.y[i]);
            let t = A::angle_f32(self.th[i]);
            self.x[i] = A::pos(p.x + kx * (x - c.x));
            self.y[i] = A::pos(p.y + ky * (y - c.y));
            self.th[i] = A::angle(kernel::wrap(p.theta + kt * kernel::wrap(t - c.theta)));
        }
        self.cached = None;
    }

    /// Moves every particle by `d` (x, y, heading).
    fn shift_cloud(&mut self, d: [f32; 3]) {
        let n = self.len;
        for i in 0..n {
            self.x[i] = A::pos(A::pos_f32(self.x[i]) + d[0]);
            self.y[i] = A::pos(A::pos_f32(self.y[i]) + d[1]);
            self.th[i] = A::angle(kernel::wrap(A::angle_f32(self.th[i]) + d[2]));
        }
        self.cached = None;
    }

    /// Matches the detections at `at` into `targets` (landmark position,
    /// bearing, weight) and returns how many fall within the gate: a
    /// detection with an id to its landmark, with the probability that it
    /// is not an outlier; one with a colour to the landmark of its colour
    /// nearest in bearing, and the runner-up, each with the probability that
    /// it is the match (see [`match_weight`]). Two detections of a colour
    /// cannot both be one landmark (each landmark in view gives one
    /// detection): where two share their nearest, the one farther from it
    /// takes its runner-up. A colour-only detection with a confusion rate
    /// is also matched to the nearest landmark of another colour that no
    /// detection of that colour claims, with the probability that the
    /// colour was confused (`½ c / (1 − c)` against a right colour's 1).
    fn match_targets<const L: usize>(
        &self,
        at: Pose,
        assoc: &[Assoc],
        map: &Map<L>,
        gate: f32,
        targets: &mut Targets,
        groups: &mut Groups,
    ) -> usize {
        let var = self.config.bearing_sigma_rad * self.config.bearing_sigma_rad;
        // The density of an outlier relative to the inlier peak, and the
        // prior odds of a confused colour against a right one.
        let rho = self.outliers().rho;
        let c = self.config.class_confusion;
        let confused = if c > 0.0 { 0.5 * c / (1.0 - c) } else { 0.0 };
        targets.clear();
        groups.clear();
        // Every landmark's bearing from `at`, once, if a detection is to be
        // matched by its colour; and each such detection's three nearest
        // of its colour (squared innovation, landmark index).
        let mut from = [0.0f32; L];
        let mut near: [[Option<(f32, u16)>; 3]; crate::hal::MAX_DETECTIONS] =
            [[None; 3]; crate::hal::MAX_DETECTIONS];
        let class_only = assoc.iter().any(|a| matches!(a.target, Target::Class(_)));
        // A colour-only detection's wrong-match density (see
        // [`class_outlier_density`]), from the landmarks in view at `at`.
        let mut rho_class = rho;
        if class_only {
            let half = self.config.fov_half_rad;
            let mut in_view = 0usize;
            for (b, l) in from.iter_mut().zip(map.iter()) {
                *b = bearing_from::<A>(at, l.x, l.y);
                if wrap(*b).abs() <= half {
                    in_view += 1;
                }
            }
            rho_class = class_outlier_density(&self.config, in_view);
            for (a, n) in assoc.iter().zip(near.iter_mut()) {
                let Target::Class(class) = a.target else {
                    continue;
                };
                for (j, (l, b)) in map.iter().zip(&from).enumerate() {
                    if l.class != class {
                        continue;
                    }
                    let e = wrap(a.bearing - b);
                    let e2 = e * e;
                    if let Some(k) = n.iter().position(|c| c.is_none_or(|c| e2 < c.0)) {
                        n.copy_within(k..2, k + 1);
                        // A map holds at most u16::MAX + 1 landmarks (ids are u16).
                        n[k] = Some((e2, j as u16));
                    }
                }
            }
            // One landmark, one detection: the detection farther from a
            // shared nearest moves down to its runner-up.
            let d = assoc.len().min(crate::hal::MAX_DETECTIONS);
            for i in 0..d {
                for k in 0..d {
                    if let (Some(bi), Some(bk)) = (near[i][0], near[k][0]) {
                        if i != k && bi.1 == bk.1 && (bi.0 > bk.0 || (bi.0 == bk.0 && i > k)) {
                            near[i] = [near[i][1], near[i][2], None];
                        }
                    }
                }
            }
        }
        let mut claimed = [false; L];
        for n in &near[..assoc.len().min(crate::hal::MAX_DETECTIONS)] {
            if let Some((_, j)) = n[0] {
                claimed[usize::from(j)] = true;
            }
        }
        let lms = map.landmarks();
        let ref_at = A::ref_at(at);
        let g = |t: Option<(f32, u16)>| t.map_or(0.0, |t| A::exp_neg(-t.0 * (0.5 / var)));
        let in_gate = |t: Option<(f32, u16)>| t.filter(|t| t.0 <= gate);
        let mut agreeing = 0usize;
        for (a, n) in assoc.iter().zip(&near) {
            match a.target {
                Target::Known { x, y } => {
                    let e = innovation::<A>(&ref_at, at, (x, y), a.bearing);
                    if e * e <= gate {
                        let g1 = A::exp_neg(-e * e * (0.5 / var));
                        // Cannot overflow: three targets per detection at most.
                        let _ = targets.push((x, y, a.bearing, match_weight(g1, rho), 1.0));
                        // Cannot overflow: one entry per detection.
                        let _ = groups.push((1, rho));
                        agreeing += 1;
                    }
                }
                Target::Class(class) => {
                    let (first, second) = (in_gate(n[0]), in_gate(n[1]));
                    // The nearest unclaimed landmark of another colour.
                    let mut other: Option<(f32, u16)> = None;
                    if confused > 0.0 {
                        for (j, (l, b)) in lms.iter().zip(&from).enumerate() {
                            if l.class == class || claimed[j] {
                                continue;
                            }
                            let e = wrap(a.bearing - b);
                            let e2 = e * e;
                            if e2 <= gate && other.is_none_or(|o| e2 < o.0) {
                                other = Some((e2, j as u16));
                            }
                        }
                    }
                    if first.is_none() && other.is_none() {
                        continue;
                    }
                    let (g1, g2, go) = (g(first), g(second), confused * g(other));
                    let mut count = 0u8;
                    for (t, gt, rest, odds) in [
                        (first, g1, g2 + go, 1.0),
                        (second, g2, g1 + go, 1.0),
                        (other, go, g1 + g2, confused),
                    ] {
                        if let Some(l) = t.and_then(|(_, j)| lms.get(usize::from(j))) {
                            let w = match_weight(gt, rest + rho_class);
                            let _ = targets.push((l.x, l.y, a.bearing, w, odds));
                            count += 1;
                        }
                    }
                    let _ = groups.push((count, rho_class));
                    agreeing += 1;
                }
            }
        }
        agreeing
    }

    /// The bearing variance and the gate on a squared innovation: 16
    /// variances, or less where the outlier floor explains a bearing
    /// better (−2 · floor variances).
    fn bearing_gate(&self) -> (f32, f32) {
        let var = self.config.bearing_sigma_rad * self.config.bearing_sigma_rad;
        let floor = self.outliers().floor;
        let gate = if floor > f32::NEG_INFINITY {
            kernel::min(-2.0 * floor, GATE_SIGMAS_SQ)
        } else {
            GATE_SIGMAS_SQ
        } * var;
        (var, gate)
    }

    /// The Gauss–Newton (iterated EKF) update of `prior` on `assoc`, with
    /// the matches' pull at the prior mean (see [`Drift`]); none if fewer
    /// than half of the detections agree with the prior or the information
    /// is degenerate.
    pub(super) fn gauss_newton<const L: usize>(
        &self,
        prior: Estimate,
        assoc: &[Assoc],
        map: &Map<L>,
    ) -> Option<(Estimate, Pull)> {
        let (var, gate) = self.bearing_gate();
        let m = prior.pose;
        let mut targets: Targets = heapless::Vec::new();
        let mut groups: Groups = heapless::Vec::new();
        let agreeing = self.match_targets(m, assoc, map, gate, &mut targets, &mut groups);
        if assoc.len() >= MIN_DETECTIONS_TO_DISAGREE && 2 * agreeing < assoc.len() {
            return None;
        }
        // Colour-only matches depend on the pose: made again at each
        // iterate (the E-step of each Gauss–Newton step). Ids do not.
        let rematch = assoc.iter().any(|a| matches!(a.target, Target::Class(_)));
        let info0 = inverse(&prior.cov)?;
        let inv_var = 1.0 / var;
        let mut refs: RefTargets<A> = heapless::Vec::new();
        if A::INTEGER_NORMAL {
            ref_targets::<A>(&targets, &mut refs);
        }
        let mut x = m;
        let mut cov = prior.cov;
        let mut pull = None;
        for _ in 0..ITERATIONS {
            if rematch && x != m {
                self.match_targets(x, assoc, map, gate, &mut targets, &mut groups);
                if A::INTEGER_NORMAL {
                    ref_targets::<A>(&targets, &mut refs);
                }
            }
            let g0 = mul_vec(&info0, diff(m, x));
            let mut weight = 0.0f32;
            let (info, g, sq) = if A::INTEGER_NORMAL {
                let mut normal = Normal::start(info0, g0, inv_var);
                let at = A::ref_at(x);
                for (&(lx, ly, z, w, _), t) in targets.iter().zip(&refs) {
                    normal.add::<A>(&at, t, x, (lx, ly), z, w);
                    weight += w;
                }
                normal.finish::<A>()
            } else {
                let (mut info, mut g, mut sq) = (info0, g0, 0.0f32);
                for &(lx, ly, z, w, _) in &targets {
                    sq += add_bearing::<A>(&mut info, &mut g, x, (lx, ly), z, w * inv_var);
                    weight += w;
                }
                (info, g, sq)
            };
            cov = inverse(&info)?;
            let step = mul_vec(&cov, g);
            // At the prior mean the prior adds nothing to the gradient,
            // `g = Hᵀ R⁻¹ ν`, and `cov` is `(P⁻¹ + Hᵀ R⁻¹ H)⁻¹`: by
            // Woodbury, `νᵀ (H P Hᵀ + R)⁻¹ ν = νᵀ R⁻¹ ν − gᵀ cov g`.
            pull.get_or_insert_with(|| {
                let mut gain = info;
                for (v, p) in gain.iter_mut().zip(&info0) {
                    *v -= *p;
                }
                Pull {
                    gradient: g,
                    info: gain,
                    nis: sq - ((g[0] * step[0] + g[1] * step[1]) + g[2] * step[2]),
                    matches: weight,
                }
            });
            x = Pose {
                x: x.x + step[0],
                y: x.y + step[1],
                theta: kernel::wrap(x.theta + step[2]),
            };
            if step[0].abs() + step[1].abs() < A::CONVERGED_M {
                break;
            }
        }
        let estimate = Estimate {
            pose: x,
            cov: observed_cov::<A>(&info0, &targets, &groups, x, var).unwrap_or(cov),
            n_eff: prior.n_eff,
        };
        Some((estimate, pull?))
    }
}

/// The Laplace covariance of the mixture the detections are weighed by:
/// the inverse of the *observed* information at `x` (the Hessian of the
/// negative log-posterior), not the complete-data information
/// `Σ wₖ hₖhₖᵀ/σ²` the Gauss–Newton steps use. By Louis's identity the
/// two differ by the variance of the score over the association: per
/// detection, with candidates `k` (weights `wₖ` at `x`, against the
/// wrong-match density `ρ`), innovations `eₖ` and `bₖ = wₖ eₖ/σ²`,
///
/// `Mᵢ = Σₖ (wₖ/σ²)(1 − eₖ²/σ²) hₖhₖᵀ + (Σₖ bₖhₖ)(Σₖ bₖhₖ)ᵀ`
///
/// (one candidate: `(w/σ²)(1 − (1 − w) e²/σ²) hhᵀ`). An unambiguous match
/// near its landmark counts fully; one whose match is in doubt (a
/// same-colour neighbour as close, or an innovation where a confused
/// colour or an outlier explains it about as well) counts for less: the
/// association is information the detection does not have. `Mᵢ` never
/// exceeds the complete-data term; where it is not positive semi-definite
/// (the mixture is not log-concave there: beyond about `σ/√(1 − w)`) the
/// detection counts as no information rather than negative. So the
/// covariance is never tighter than the Gauss–Newton one. `None` if the
/// information is not positive definite.
fn observed_cov<A: Arith>(
    info0: &Sym,
    targets: &[Target5],
    groups: &[(u8, f32)],
    x: Pose,
    var: f32,
) -> Option<Sym> {
    let mut info = *info0;
    let inv_var = 1.0 / var;
    let at = A::ref_at(x);
    let mut rest = targets;
    for &(count, rho) in groups {
        let n = usize::from(count).min(rest.len()).min(3);
        let (cands, tail) = rest.split_at(n);
        rest = tail;
        // Each candidate's Jacobian, innovation and prior-weighted
        // Gaussian at `x`.
        let mut hs = [[0.0f32; 3]; 3];
        let mut es = [0.0f32; 3];
        let mut gs = [0.0f32; 3];
        let mut live = [false; 3];
        for (k, &(lx, ly, z, _, odds)) in cands.iter().enumerate() {
            let (dx, dy) = (lx - x.x, ly - x.y);
            let r2 = dx * dx + dy * dy;
            if r2.is_nan() || r2 <= 0.0 {
                continue;
            }
            live[k] = true;
            hs[k] = [dy / r2, -dx / r2, -1.0];
            let e = match A::ref_innovation(&at, &A::ref_target(lx, ly, z, 1.0)) {
                Some(e) => e,
                None => wrap(z - (A::atan2(dy, dx) - x.theta)),
            };
            es[k] = e;
            gs[k] = odds * A::exp_neg(-e * e * (0.5 * inv_var));
        }
        // The `n` slots' sum: an empty slot's `gs` is `+0`, which adds
        // nothing to a sum of non-negative terms (or NaN), so these are the
        // three-slot sum's bits, two soft-float additions fewer for a
        // known id.
        let mut total = gs[0];
        for g in &gs[1..n.max(1)] {
            total += *g;
        }
        let total = total + rho;
        if total.is_nan() || total <= 0.0 {
            continue;
        }
        // Mᵢ = Σₖ aₖ hₖhₖᵀ + (Σₖ bₖhₖ)(Σₖ bₖhₖ)ᵀ = [h] A [h]ᵀ with
        // A = diag(a) + b bᵀ, positive semi-definite iff every principal
        // minor is non-negative.
        //
        // Only the `n` candidates' slots are computed, and only the live
        // ones (a landmark off `x`) summed: an empty slot's terms are
        // zeros (its `w` is 0), which [`semi_definite`] and the `+ 0`
        // below account for exactly, so the bits are those of the
        // three-slot sums at a third of the soft-float work of a known id
        // (one candidate) on the Cortex-M0.
        let mut a = [0.0f32; 3];
        let mut b = [0.0f32; 3];
        for k in 0..n {
            let w = gs[k] / total;
            a[k] = w * inv_var * (1.0 - es[k] * es[k] * inv_var);
            b[k] = w * es[k] * inv_var;
        }
        if !semi_definite(&a, &b, n, inv_var) {
            continue;
        }
        if A::FEWER_F32_OPS && n == 1 {
            // One candidate (a known id): `Mᵢ = (a₀ + b₀²) h₀h₀ᵀ`, one
            // scaled outer product where the sums below take two and
            // `b₀ h₀` (16 soft-float operations fewer).
            if live[0] {
                add_jacobian_outer::<A>(&mut info, hs[0][0], hs[0][1], a[0] + b[0] * b[0]);
            }
            continue;
        }
        let mut s = [0.0f32; 3];
        for k in (0..n).filter(|&k| live[k]) {
            for (si, hi) in s.iter_mut().zip(&hs[k]) {
                *si += b[k] * *hi;
            }
            add_jacobian_outer::<A>(&mut info, hs[k][0], hs[k][1], a[k]);
        }
        if live.iter().any(|l| !l) {
            // An empty slot's `a · hhᵀ` is `+0` (or `−0` if `inv_var`
            // were negative): `−0` entries become `+0` as the sums make
            // them.
            let zero = 0.0 * inv_var;
            for v in info.iter_mut() {
                *v += zero * 0.0;
            }
        }
        for (v, p) in info.iter_mut().zip(&outer(s)) {
            *v += *p;
        }
    }
    inverse(&info)
}

/// Whether `A = diag(a) + b bᵀ` ([`observed_cov`]) is positive
/// semi-definite, every principal minor non-negative, with slots `n..3`
/// empty (`a`, `b` zero there, as `w = 0` makes them). With one candidate
/// (a known id) the minors that involve an empty slot are `±0` where
/// `a₀` and `b₀²` are finite and NaN where not, so the test is
/// `a₀ + b₀² ≥ 0` with both finite; an infinite or NaN `inv_var` makes an
/// empty slot's `a` NaN: no. More candidates: all the minors.
fn semi_definite(a: &[f32; 3], b: &[f32; 3], n: usize, inv_var: f32) -> bool {
    if n < 3 && !inv_var.is_finite() {
        return false;
    }
    if n <= 1 {
        let b2 = b[0] * b[0];
        return a[0].is_finite() && b2.is_finite() && a[0] + b2 >= 0.0;
    }
    let b2 = [b[0] * b[0], b[1] * b[1], b[2] * b[2]];
    let ones = (0..3).all(|k| a[k] + b2[k] >= 0.0);
    let twos = [(0, 1), (0, 2), (1, 2)]
        .iter()
        .all(|&(k, l)| a[k] * a[l] + a[k] * b2[l] + a[l] * b2[k] >= 0.0);
    let three =
        a[0] * a[1] * a[2] + b2[0] * a[1] * a[2] + b2[1] * a[0] * a[2] + b2[2] * a[0] * a[1];
    ones && twos && three >= 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::Float;

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn inverse_of_a_covariance_and_refusals() {
        let a = [4.0, 1.0, 0.5, 3.0, 0.25, 2.0];
        let i = inverse(&a).unwrap();
        // A · A⁻¹ = I, column by column.
        let (fa, fi) = (full(&a), full(&i));
        for r in 0..3 {
            for c in 0..3 {
                let v: f32 = (0..3).map(|k| fa[r][k] * fi[k][c]).sum();
                let want = if r == c { 1.0 } else { 0.0 };
                assert!((v - want).abs() < 1e-5, "{r} {c}: {v}");
            }
        }
        assert!(inverse(&[1.0, 1.0, 0.0, 1.0, 0.0, 1.0]).is_none()); // singular
        assert!(inverse(&[-1.0, 0.0, 0.0, 1.0, 0.0, 1.0]).is_none());
        assert!(inverse(&[f32::NAN, 0.0, 0.0, 1.0, 0.0, 1.0]).is_none());
        assert_eq!(nees(&[1.0, 0.0, 0.0, 4.0, 0.0, 1.0], [1.0, 2.0, 0.0]), 2.0);
    }

    #[test]
    fn a_match_weighs_by_the_chance_it_is_right() {
        // Nothing else could explain it: certain.
        assert_eq!(match_weight(0.3, 0.0), 1.0);
        assert_eq!(match_weight(0.0, 0.0), 1.0);
        // Two candidates that fit equally well: one half each.
        assert_eq!(match_weight(0.4, 0.4), 0.5);
        // Falls with the innovation against the same wrong-match density.
        let rho = kernel::exp_neg(-2.0);
        assert!(match_weight(kernel::exp_neg(0.0), rho) > 0.85);
        assert!(match_weight(kernel::exp_neg(-6.0), rho) < 0.05);
    }

    #[test]
    fn a_colour_outlier_is_as_dense_as_its_view_and_sources_make_it() {
        use crate::filter::FilterConfig;
        let cam = FilterConfig {
            fov_half_rad: 0.25 * math::PI,
            class_confusion: 0.1,
            ..FilterConfig::default()
        };
        let floor = kernel::exp_neg(cam.outlier_floor());
        // 90° of view, ten landmarks in it: ten sources, a quarter of the
        // circle, a third of the outliers in the detection's colour, and
        // 0.9 of the genuine ones in their own: 10 · 4 / (3 · 0.9) times
        // the full-circle, one-source density.
        let r = class_outlier_density(&cam, 10) / floor;
        assert!((r - 40.0 / 2.7).abs() < 1e-3, "{r}");
        // All round, one landmark, no confusion: the colour alone, a third.
        let all = FilterConfig::default();
        let r = class_outlier_density(&all, 1) / kernel::exp_neg(all.outlier_floor());
        assert!((r - 1.0 / 3.0).abs() < 1e-4, "{r}");
        // No landmark in view counts as one source; no outliers, none.
        assert_eq!(
            class_outlier_density(&all, 0),
            class_outlier_density(&all, 1)
        );
        let none = FilterConfig {
            outlier_prob: 0.0,
            ..FilterConfig::default()
        };
        assert_eq!(class_outlier_density(&none, 10), 0.0);
    }

    #[test]
    fn colour_only_matches_keep_one_landmark_per_detection() {
        use crate::filter::FilterConfig;
        use crate::map::{Bounds, Class, Landmark};
        let mut map: Map<4> = Map::new(Bounds::square(40.0)).unwrap();
        // Two red landmarks 0.05 rad apart as seen from the origin, a blue
        // one at 0.3 rad.
        map.push(Landmark::new(0, 10.0, 0.0, Class::Red)).unwrap();
        map.push(Landmark::new(1, 10.0, 0.5, Class::Red)).unwrap();
        map.push(Landmark::new(2, 10.0, 3.093, Class::Blue))
            .unwrap();
        let red = |b: f32| Assoc {
            bearing: b,
            target: Target::Class(Class::Red),
        };
        let pf: ParticleFilter<4> = ParticleFilter::new(FilterConfig::default());
        let gate = GATE_SIGMAS_SQ * pf.config.bearing_sigma_rad * pf.config.bearing_sigma_rad;
        let mut t: Targets = heapless::Vec::new();
        let mut gr: Groups = heapless::Vec::new();
        // Both detections are nearest the second landmark: the one farther
        // from it takes the first.
        let n = pf.match_targets(
            Pose::ORIGIN,
            &[red(0.028), red(0.035)],
            &map,
            gate,
            &mut t,
            &mut gr,
        );
        assert_eq!(n, 2);
        assert_eq!((t[0].0, t[0].1), (10.0, 0.0));
        assert_eq!((t[1].0, t[1].1), (10.0, 0.5));
        // A red detection where only a blue landmark is: nothing to match
        // without confusion, the blue one, almost surely, with it.
        assert_eq!(
            pf.match_targets(Pose::ORIGIN, &[red(0.3)], &map, gate, &mut t, &mut gr),
            0
        );
        let confused = FilterConfig {
            class_confusion: 0.1,
            ..FilterConfig::default()
        };
        let pf: ParticleFilter<4> = ParticleFilter::new(confused);
        assert_eq!(
            pf.match_targets(Pose::ORIGIN, &[red(0.3)], &map, gate, &mut t, &mut gr),
            1
        );
        assert_eq!(t.len(), 1);
        assert!((t[0].1 - 3.093).abs() < 1e-6 && t[0].3 > 0.9, "{:?}", t[0]);
    }

    #[test]
    fn an_uncertain_match_adds_less_information() {
        // A landmark 10 m ahead: its bearing constrains y and θ.
        let x = Pose::ORIGIN;
        let var = 0.035f32 * 0.035;
        let prior = [1.0, 0.0, 0.0, 1.0, 0.0, 1.0];
        let info0 = inverse(&prior).unwrap();
        let at = |e: f32| [(10.0, 0.0, e, 1.0, 1.0)];
        // A wrong-match density like a camera's with 10 % confused colours.
        let one = [(1u8, 0.0065f32)];
        // On its landmark it is almost surely right: nearly the full
        // information.
        let exact = observed_cov::<Float>(&info0, &at(0.0), &one, x, var).unwrap();
        let h = [0.0, -0.1, -1.0];
        let mut full = info0;
        for (v, hh) in full.iter_mut().zip(&outer(h)) {
            *v += *hh / var;
        }
        let full = inverse(&full).unwrap();
        for (a, b) in exact.iter().zip(&full) {
            assert!(
                (a - b).abs() <= 1e-3 * b.abs().max(1e-6),
                "{exact:?} {full:?}"
            );
        }
        // At 2σ it counts for less, at 3σ (a wrong match explains it about
        // as well) for nothing: the prior's variance comes back.
        // (The variance of the bearing's own combination, `hᵀ P h`.)
        let along = |p: &Sym| {
            let v = mul_vec(p, h);
            (h[0] * v[0] + h[1] * v[1]) + h[2] * v[2]
        };
        let two = observed_cov::<Float>(&info0, &at(0.07), &one, x, var).unwrap();
        assert!(along(&two) > 1.1 * along(&full), "{two:?} {full:?}");
        let three = observed_cov::<Float>(&info0, &at(0.105), &one, x, var).unwrap();
        assert!((along(&three) - along(&prior)).abs() < 1e-5, "{three:?}");
        // Two candidates for one detection at 1σ, equally good: less
        // certain than the Gauss–Newton information with their weights
        // says (which counts the association as known).
        let pair = [(10.0, 0.0, 0.035, 0.5, 1.0), (20.0, 0.0, 0.035, 0.5, 1.0)];
        let both = observed_cov::<Float>(&info0, &pair, &[(2u8, 1e-3)], x, var).unwrap();
        let g = kernel::exp_neg(-0.5);
        let w = g / (2.0 * g + 1e-3);
        let mut gn = info0;
        for h in [[0.0, -0.1, -1.0], [0.0, -0.05, -1.0]] {
            for (v, hh) in gn.iter_mut().zip(&outer(h)) {
                *v += *hh * w / var;
            }
        }
        let gn = inverse(&gn).unwrap();
        assert!(both[3] > gn[3] && both[5] > gn[5], "{both:?} {gn:?}");
    }

    /// What `local_search` skips on: the gain of any pose over the mean is
    /// at most the mean's squared innovations over 2σ², so under
    /// [`CANNOT_WIN_VARIANCES`] variances no pose wins (both arithmetics,
    /// poses and bearings at random about a ring of eight).
    fn no_gain_beyond_the_misfit<A: Arith>() {
        use crate::filter::measurement::associate;
        use crate::filter::FilterConfig;
        use crate::hal::Detection;
        use rand_core::{Rng, SeedableRng};
        let map = crate::filter::tests::red_ring_of_eight();
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(11);
        let mut u = |a: f32| (rng.next_u32() as f32 / u32::MAX as f32 - 0.5) * 2.0 * a;
        let pf: ParticleFilter<16, A> = ParticleFilter::new(FilterConfig::default());
        let (var, gate) = pf.bearing_gate();
        let mut skipped = 0;
        for _ in 0..2000 {
            let truth = Pose::new(u(1.0), u(1.0), u(3.0));
            let dets: heapless::Vec<Detection, 8> = map
                .iter()
                .map(|l| Detection::with_id(truth.bearing_to(l.x, l.y) + u(0.08), l.class, l.id))
                .collect();
            let assoc = associate(&dets, &map, &mut UpdateReport::default());
            let m = Pose::new(truth.x + u(0.3), truth.y + u(0.3), truth.theta + u(0.1));
            let p = Pose::new(m.x + u(0.3), m.y + u(0.3), m.theta + u(0.1));
            let (_, sum) = known_inside::<A>(m, &assoc, gate);
            let gain = pf.fit(p, &assoc, &map) - pf.fit(m, &assoc, &map);
            assert!(gain <= sum / (2.0 * var) * (1.0 + 1e-5), "{gain} {sum}");
            if sum <= CANNOT_WIN_VARIANCES * var {
                skipped += 1;
                assert!(gain <= LOCAL_WINS_NATS, "{gain} {sum}");
            }
        }
        // Both sides of the threshold were drawn.
        assert!(skipped > 100 && skipped < 1900, "{skipped}");
    }

    #[test]
    fn a_search_cannot_win_below_its_misfit() {
        no_gain_beyond_the_misfit::<Float>();
        no_gain_beyond_the_misfit::<crate::filter::Fixed>();
    }

    #[test]
    fn a_track_the_detections_refuse_gives_way_to_the_cloud() {
        use crate::filter::FilterConfig;
        use crate::hal::Detection;
        use rand_core::SeedableRng;
        // Eight landmarks all round, seen exactly from the origin: the
        // cloud there, the track 12° off in heading with a covariance
        // (5° of heading) that agrees with the cloud's mean by NEES, so
        // every bearing lies beyond the track's 4σ gate.
        let map = crate::filter::tests::red_ring_of_eight();
        let dets: heapless::Vec<Detection, 8> = map
            .iter()
            .map(|l| Detection::with_id(Pose::ORIGIN.bearing_to(l.x, l.y), l.class, l.id))
            .collect();
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(7);
        let mut pf: ParticleFilter<500> = ParticleFilter::new(FilterConfig::default());
        pf.init_around(Pose::ORIGIN, [0.05, 0.05, 0.01], 500, &mut rng)
            .unwrap();
        for _ in 0..3 {
            pf.update(&dets, &map, &mut rng).unwrap();
        }
        assert!(pf.is_refined());
        let off = 12.0f32.to_radians();
        let cov = [0.01, 0.0, 0.0, 0.01, 0.0, 5.0f32.to_radians().powi(2)];
        pf.track = Some(Estimate {
            pose: Pose {
                theta: off,
                ..Pose::ORIGIN
            },
            cov,
            n_eff: 500.0,
        });
        let cloud = pf.cloud_estimate();
        let mut both = cov;
        for (v, c) in both.iter_mut().zip(&cloud.cov) {
            *v += *c;
        }
        assert!(nees(&both, diff(pf.estimate().pose, cloud.pose)) < DISAGREE_NEES);
        pf.update(&dets, &map, &mut rng).unwrap();
        // It restarts at the cloud's mean instead of keeping its
        // prediction (12° off) for as long as the gate shuts it out.
        let t = pf.estimate();
        assert!(pf.is_refined() && t.pose.theta.abs() < 0.02, "{t:?}");
    }

    #[test]
    fn disagreement_covers_both_means() {
        let p = [0.01, 0.0, 0.0, 0.01, 0.0, 0.001];
        let d = [1.0, 0.0, 0.0];
        let c = disagreement_cov(&p, &p, d);
        assert!((c[0] - 0.51).abs() < 1e-6 && (c[3] - 0.01).abs() < 1e-6);
        // The track's mean lies inside the result's 99 % ellipse about the
        // cloud's (χ²₃ 11.34), far outside the cloud's own.
        assert!(nees(&c, d) < 11.34);
        assert!(nees(&p, d) > 50.0);
    }

    #[test]
    fn congruence_rotates_a_covariance() {
        // A quarter turn swaps the x and y variances.
        let r = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        let c = congruent(&r, &[1.0, 0.0, 0.0, 4.0, 0.0, 9.0]);
        assert_eq!(c, [4.0, 0.0, 0.0, 1.0, 0.0, 9.0]);
    }

    /// Random covariances and motions (both signs, a standstill's `±0`
    /// included): [`sheared`] gives [`congruent`]'s bits.
    #[test]
    fn the_shear_is_congruents_bits() {
        use rand_core::{Rng, SeedableRng};
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(5);
        let mut u = |a: f32| (rng.next_u32() as f32 / u32::MAX as f32 - 0.5) * 2.0 * a;
        for k in 0..20_000 {
            let (sx, sy, st) = (u(1.0), u(1.0), u(0.3));
            let (r, q) = (u(0.9), u(0.9));
            let s = [
                sx * sx + 1e-6,
                r * sx * sy,
                q * sx * st,
                sy * sy + 1e-6,
                r * q * sy * st,
                st * st + 1e-8,
            ];
            let (a, b) = if k % 10 == 0 {
                (-0.0, 0.0)
            } else {
                (u(0.5), u(0.5))
            };
            let f = [[1.0, 0.0, a], [0.0, 1.0, b], [0.0, 0.0, 1.0]];
            let (want, got) = (congruent(&f, &s), sheared(&s, a, b));
            assert_eq!(
                want.map(f32::to_bits),
                got.map(f32::to_bits),
                "{s:?} {a} {b}"
            );
        }
    }

    /// The regrouped `f32` of [`Arith::FEWER_F32_OPS`] (`Fixed`) is the
    /// float refinement's to rounding: a bearing's information within
    /// 10⁻⁵ relative of `Float`'s at random poses and landmarks, its
    /// gradient and squared innovation too but for the CORDIC bearing's
    /// 1 µrad, a known id's observed covariance but for `Fixed::exp_neg`.
    #[test]
    fn fewer_operations_round_alike() {
        use crate::filter::Fixed;
        use rand_core::{Rng, SeedableRng};
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(9);
        let mut u = |a: f32| (rng.next_u32() as f32 / u32::MAX as f32 - 0.5) * 2.0 * a;
        let close = |a: &[f32], b: &[f32], rel: f32| {
            let scale = a.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            a.iter().zip(b).all(|(x, y)| (x - y).abs() <= rel * scale)
        };
        let var = 0.035f32 * 0.035;
        for _ in 0..2_000 {
            let x = Pose::new(u(5.0), u(5.0), u(3.0));
            let l = (u(10.0), u(10.0));
            let z = u(3.0);
            let w = 0.5 + u(0.5);
            let info0 = [4.0, 0.1, 0.0, 4.0, 0.0, 100.0];
            let (mut i1, mut i2) = (info0, info0);
            let (mut g1, mut g2) = ([0.0f32; 3], [0.0f32; 3]);
            let e1 = add_bearing::<Float>(&mut i1, &mut g1, x, l, z, w / var);
            let e2 = add_bearing::<Fixed>(&mut i2, &mut g2, x, l, z, w / var);
            // The gradient and the squared innovation also carry the
            // CORDIC bearing's 1 µrad (`Fixed::atan2`), `h · wv` a radian.
            let r = ((l.0 - x.x).powi(2) + (l.1 - x.y).powi(2)).sqrt();
            let de = 1.5e-6 * (w / var) * (1.0f32).max(1.0 / r);
            let near = |a: f32, b: f32| {
                (a - b).abs() <= 1e-5 * a.abs() + de * (1.0 + 2.0 * a.abs().sqrt())
            };
            let grads = g1.iter().zip(&g2).all(|(a, b)| near(*a, *b));
            assert!(
                close(&i1, &i2, 1e-5) && grads && near(e1, e2),
                "{x:?} {l:?} {g1:?} {g2:?} {e1} {e2}"
            );
            // A known id near its bearing, so the match counts.
            let z = bearing_from::<Float>(x, l.0, l.1) + u(0.05);
            let t = [(l.0, l.1, z, w, 1.0)];
            let c1 = observed_cov::<Float>(&info0, &t, &[(1, 1e-3)], x, var);
            let c2 = observed_cov::<Fixed>(&info0, &t, &[(1, 1e-3)], x, var);
            match (c1, c2) {
                // 10⁻³: `Fixed::exp_neg` is within 1.6·10⁻⁴ of the weight's.
                (Some(c1), Some(c2)) => assert!(close(&c1, &c2, 1e-3), "{c1:?} {c2:?}"),
                (c1, c2) => assert_eq!(c1.is_some(), c2.is_some()),
            }
        }
    }
}
