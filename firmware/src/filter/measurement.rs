//! The measurement model, the whole detection path in one file: a step's
//! detections are matched to what they can be compared against
//! ([`associate`]), prepared once ([`Pass`]), and turned into per-particle
//! log-likelihoods block by block ([`block_log_likelihoods`]); the weighing
//! pass ([`ParticleFilter::weigh`]) takes the moments of the updated weights
//! on the way.
//!
//! The innovation of a detection comes from dot and cross products of the
//! measured direction with the direction to the landmark (no `atan2` per
//! particle and detection, see [`innovation_sq`]), floored at the outlier
//! level, and each particle sums its terms in detection order.

use super::camera::{CameraPass, ViewSplit};
use super::config::FilterConfig;
use super::lanes::{self, lane_sum, sweep_len, trim4, BLOCK, LANES, MOMENTS};
use super::moments::{block_moments, Moments};
use super::prune::{BlockBound, CloudCands, Levels, Spread};
use super::{Arith, ParticleFilter, UpdateReport};
use crate::geometry::{wrap, FieldOfView};
use crate::hal::{Detection, MAX_DETECTIONS};
use crate::map::{Bounds, Class, Map};
use crate::math::{self, kernel};
use crate::model::Pose;
use heapless::Vec;

/// A detection matched to what it can be compared against.
#[derive(Clone, Copy, Debug)]
pub(super) struct Assoc {
    pub(super) bearing: f32,
    pub(super) target: Target,
}

#[derive(Clone, Copy, Debug)]
pub(super) enum Target {
    Known { x: f32, y: f32 },
    Class(Class),
}

/// How per-detection log-likelihoods are combined in a pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Lik {
    /// Floored at the outlier level (the full update).
    Robust(f32),
    /// Plain Gaussian (progressive-correction stages: a smooth landscape).
    Gaussian,
}

impl<const N: usize, A: Arith> ParticleFilter<N, A> {
    /// Per-particle log-likelihoods into `scratch` (as f32 bits), for the
    /// progressive-correction stages.
    pub(super) fn log_likelihoods<const L: usize>(&mut self, pass: &Pass, map: &Map<L>) {
        let n = self.len;
        let mut buf = BlockBuf::new();
        let mut view = A::Views::default();
        self.share_candidates(pass, map, &mut buf, &mut view);
        let prep = A::prepare(pass);
        let mut start = 0;
        while start < n {
            let len = BLOCK.min(n - start);
            let r = start..start + len;
            let lanes = (&self.x[r.clone()], &self.y[r.clone()], &self.th[r.clone()]);
            let out = &mut self.scratch[r];
            A::ll_block(lanes, out, pass, &prep, map, &mut buf, &mut view);
            start += len;
        }
    }

    /// The weighing pass of an update, block by block: each particle's
    /// log-likelihood `ll` into `scratch`, and the moments of the weights
    /// `exp(logw + ll)` the full update would give, with each block's sums
    /// taken about the block's own largest log-weight and rescaled as the
    /// running largest grows (so no separate pass finds the maximum first).
    pub(super) fn weigh<const L: usize>(&mut self, pass: &Pass, map: &Map<L>) -> Moments {
        let n = self.len;
        let single = pass.dets.len() == 1;
        let inv_d = 1.0 / pass.dets.len().max(1) as f32;
        let origin = self.origin();
        let mut buf = BlockBuf::new();
        let mut view = A::Views::default();
        self.share_candidates(pass, map, &mut buf, &mut view);
        let prep = A::prepare(pass);
        let mut moments = Moments::EMPTY;
        let mut start = 0;
        while start < n {
            let len = BLOCK.min(n - start);
            let r = start..start + len;
            let lanes = (&self.x[r.clone()], &self.y[r.clone()], &self.th[r.clone()]);
            let ws = &self.logw[r.clone()];
            let out = &mut self.scratch[r];
            let track = (!single).then_some(inv_d);
            let b = A::weigh_block(
                lanes, ws, out, pass, &prep, map, &mut buf, &mut view, origin, track,
            );
            if !single {
                moments.track += b.track;
            }
            moments.add_block(b.bmax, b.sums);
            start += len;
        }
        if single {
            // One detection: Σ exp(logw + ll) is the pass's Σw, rescaled.
            moments.track = math::exp(moments.m) * moments.s[0];
        }
        self.cached = Some(moments.estimate(origin));
        moments
    }

    /// The pass's class candidates for the whole cloud into `buf.cloud`
    /// (`filter::prune`'s [`CloudCands`]): one bound from every particle
    /// and one scan per class detection, where each block would build and
    /// scan its own. Left off (each block bounds itself) when the pass has
    /// no class detection or the cloud is not prunable.
    fn share_candidates<const L: usize>(
        &self,
        pass: &Pass,
        map: &Map<L>,
        buf: &mut BlockBuf<L>,
        view: &mut A::Views,
    ) {
        buf.cloud = CloudCands::OFF;
        buf.view = ViewSplit::OFF;
        if !pass.dets.iter().any(|d| class_of(d).is_some()) {
            return;
        }
        let n = self.len;
        let mut spread = Spread::EMPTY;
        let mut start = 0;
        while start < n {
            let r = start..(start + BLOCK).min(n);
            start = r.end;
            let (xs, ys, ts) = A::views(&self.x[r.clone()], &self.y[r.clone()], &self.th[r], view);
            spread.add(xs, ys, ts);
        }
        share_from(&spread, pass, map, buf);
    }
}

/// A pass detection's bearing unit vector and class, when it has no id.
fn class_of(&(cz, sz, target): &(f32, f32, Target)) -> Option<(f32, f32, Class)> {
    match target {
        Target::Class(c) => Some((cz, sz, c)),
        Target::Known { .. } => None,
    }
}

/// [`ParticleFilter::share_candidates`] once the cloud's [`Spread`] is
/// known: the camera's view tests it decides into `buf.view`, its bound
/// into `buf.bound` and, where it prunes, the candidates of every class
/// detection into `buf.cloud` (left as they are otherwise).
pub(super) fn share_from<const L: usize>(
    spread: &Spread,
    pass: &Pass,
    map: &Map<L>,
    buf: &mut BlockBuf<L>,
) {
    if let Some(cam) = &pass.camera {
        buf.view = ViewSplit::new(cam, spread, map);
    }
    if buf.bound.build_from(spread, &pass.prune, map) {
        let dets = pass.dets.iter().map(class_of);
        let known_like = pass.class_scale().is_some();
        buf.cloud
            .fill(&buf.bound, &pass.prune, dets, map, known_like);
    }
}

/// One block of the weighing pass ([`ParticleFilter::weigh`]) as
/// [`Arith::weigh_block`] returns it: the block's largest updated
/// log-weight, its moment sums about it ([`block_moments`]) and, with
/// more than one detection, its `Σ exp(logw + ll / D)`.
pub(super) struct WeighedBlock {
    pub(super) bmax: f32,
    pub(super) sums: [f32; MOMENTS],
    pub(super) track: f32,
}

/// [`ParticleFilter::log_likelihoods`]'s block in `f32` lanes: the
/// log-likelihoods into `out` as `f32` bits (`-inf` out of the plane).
#[inline(always)]
pub(super) fn ll_block<const L: usize>(
    (xs, ys, ts): (&[f32], &[f32], &[f32]),
    out: &mut [u32],
    pass: &Pass,
    map: &Map<L>,
    buf: &mut BlockBuf<L>,
) {
    block_log_likelihoods(xs, ys, ts, pass, map, buf);
    for k in 0..out.len() {
        out[k] = finite_only(xs[k], ys[k], buf.ll[k]).to_bits();
    }
}

/// [`ParticleFilter::weigh`]'s block in `f32` lanes: the log-likelihoods
/// `ll` into `out` (as `f32` bits), and the moments of the weights
/// `exp(ws + ll)` about the block's largest; with `track = Some(1 / D)`,
/// also `Σ exp(ws + ll / D)`. `v`, `t`: working arrays, kept from block
/// to block (zeroed once a pass).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn weigh_block<const L: usize>(
    (xs, ys, ts): (&[f32], &[f32], &[f32]),
    ws: &[f32],
    out: &mut [u32],
    pass: &Pass,
    map: &Map<L>,
    buf: &mut BlockBuf<L>,
    (v, t): (&mut [f32; BLOCK], &mut [f32; BLOCK]),
    origin: Pose,
    track: Option<f32>,
) -> WeighedBlock {
    let len = out.len().min(BLOCK);
    block_log_likelihoods(xs, ys, ts, pass, map, buf);
    let bmax = lanes::updated_log_weights((xs, ys), &buf.ll[..len], ws, out, &mut v[..len]);
    let mut sum = 0.0;
    if let Some(inv_d) = track {
        for k in 0..len {
            // The log-weights' largest is 0 and `ll ≤ 0`: no shift
            // needed (a particle out of the plane, `-inf`, adds 0).
            t[k] = kernel::exp_neg(ws[k] + f32::from_bits(out[k]) * inv_d);
        }
        t[len..len.next_multiple_of(LANES)].fill(0.0);
        sum = lane_sum(&t[..len.next_multiple_of(LANES)]);
    }
    WeighedBlock {
        bmax,
        sums: block_moments(&v[..len], bmax, xs, ys, ts, &buf.c, &buf.s, origin),
        track: sum,
    }
}

pub(super) fn associate<const L: usize>(
    detections: &[Detection],
    map: &Map<L>,
    report: &mut UpdateReport,
) -> Vec<Assoc, MAX_DETECTIONS> {
    let mut out = Vec::new();
    let mut rejected = 0usize;
    for d in detections {
        let target = if !d.bearing_rad.is_finite() {
            None
        } else {
            match d.landmark_id {
                Some(id) => map.get(id).map(|l| Target::Known { x: l.x, y: l.y }),
                None => map
                    .iter()
                    .any(|l| l.class == d.class)
                    .then_some(Target::Class(d.class)),
            }
        };
        match target {
            Some(target) => {
                let a = Assoc {
                    bearing: wrap(d.bearing_rad),
                    target,
                };
                if out.push(a).is_err() {
                    rejected += 1;
                }
            }
            None => rejected += 1,
        }
    }
    report.used = out.len() as u16;
    report.rejected = rejected.min(usize::from(u16::MAX)) as u16;
    out
}

/// One likelihood pass's settings and detections, prepared once an update.
pub(super) struct Pass {
    /// `1 / (2σ²)`.
    pub(super) inv2var: f32,
    /// Per-detection floor (`-inf`: the plain Gaussian).
    pub(super) floor: f32,
    pub(super) fov: FieldOfView,
    /// Log-probability of a wrong class relative to a correct one.
    pub(super) other_class_ll: f32,
    /// Each detection's bearing unit vector `(cos z, sin z)` and target.
    pub(super) dets: Vec<(f32, f32, Target), MAX_DETECTIONS>,
    /// `Some(√inv2var)` when a landmark behind the measured direction
    /// (`sin² e` past 1) always scores the floor (`inv2var ≥ −floor`): the
    /// known detections' unit vectors are then scaled by it (a square root
    /// once a pass, not once a block).
    pub(super) behind_floors: Option<f32>,
    /// The camera terms, when every detection is class-only.
    pub(super) camera: Option<CameraPass>,
    /// How class detections prune landmarks per block (`filter::prune`).
    pub(super) prune: Levels,
}

impl Pass {
    /// The `√inv2var` of the class term's scaled form ([`class_sweep`]'s
    /// `SCALED`: the known sweep's penalty), where the pass takes it: all
    /// round, with `behind_floors`. There a detection left one landmark of
    /// its own class adds that landmark's known term, bit for bit.
    pub(super) fn class_scale(&self) -> Option<f32> {
        self.behind_floors.filter(|_| self.fov.is_all_round())
    }

    pub(super) fn new(config: &FilterConfig, assoc: &[Assoc], lik: Lik, bounds: &Bounds) -> Self {
        let c = config.class_confusion;
        let mut dets = Vec::new();
        for a in assoc {
            let (sz, cz) = kernel::sin_cos(a.bearing);
            // Cannot overflow: `assoc` holds at most MAX_DETECTIONS.
            let _ = dets.push((cz, sz, a.target));
        }
        let inv2var = 0.5 / (config.bearing_sigma_rad * config.bearing_sigma_rad);
        let floor = match lik {
            Lik::Robust(f) => f,
            Lik::Gaussian => f32::NEG_INFINITY,
        };
        let other_class_ll = if c > 0.0 {
            math::ln(0.5 * c / (1.0 - c))
        } else {
            f32::NEG_INFINITY
        };
        Pass {
            prune: Levels::new(inv2var, floor, other_class_ll, config.fov_half_rad),
            inv2var,
            floor,
            behind_floors: (floor > f32::NEG_INFINITY && inv2var >= -floor)
                .then(|| math::sqrt(inv2var)),
            fov: FieldOfView::new(config.fov_half_rad),
            camera: if assoc.iter().all(|a| matches!(a.target, Target::Class(_))) {
                CameraPass::new(
                    &config.camera,
                    config.fov_half_rad,
                    config.class_confusion,
                    assoc.iter().filter_map(|a| match a.target {
                        Target::Class(c) => Some(c),
                        Target::Known { .. } => None,
                    }),
                    *bounds,
                )
            } else {
                None
            },
            other_class_ll,
            dets,
        }
    }
}

/// A block's working arrays: heading unit vectors, log-likelihoods, the
/// best class match so far and the pruning bound over the map's `L`
/// landmarks (the cloud's for the whole pass, or the block's, built at
/// its first class detection).
pub(super) struct BlockBuf<const L: usize> {
    pub(super) c: [f32; BLOCK],
    pub(super) s: [f32; BLOCK],
    pub(super) ll: [f32; BLOCK],
    pub(super) best: [f32; BLOCK],
    pub(super) bound: BlockBound<L>,
    /// The pass's class candidates for the whole cloud, when
    /// [`ParticleFilter::share_candidates`] found them (then `bound` is
    /// the cloud's, and no block builds its own).
    pub(super) cloud: CloudCands,
    /// The camera pass's view tests the whole cloud decides.
    pub(super) view: ViewSplit,
}

impl<const L: usize> BlockBuf<L> {
    pub(super) fn new() -> Self {
        BlockBuf {
            c: [0.0; BLOCK],
            s: [0.0; BLOCK],
            ll: [0.0; BLOCK],
            best: [0.0; BLOCK],
            bound: BlockBound::UNBUILT,
            cloud: CloudCands::OFF,
            view: ViewSplit::OFF,
        }
    }
}

/// The log-likelihoods of one block of particles (`xs`, `ys`, `ts` of at
/// most [`BLOCK`]) into `buf.ll`, their heading unit vectors into `buf.c`,
/// `buf.s`; the caller masks particles out of the plane ([`finite_only`]).
///
/// For each detection, a branch-free pass over the block. The innovation
/// comes from dot and cross products of the measured direction (heading
/// plus bearing, by rotating the detection's unit vector) with the
/// direction to the landmark — no `atan2` per particle and detection (see
/// [`innovation_sq`]). Each particle sums its terms in detection order.
///
/// Not inlined: it runs once a block, and its specialised loops (by
/// detection grouping and floor form) would otherwise be copied into both
/// callers.
#[inline(never)]
pub(super) fn block_log_likelihoods<const L: usize>(
    xs: &[f32],
    ys: &[f32],
    ts: &[f32],
    pass: &Pass,
    map: &Map<L>,
    buf: &mut BlockBuf<L>,
) {
    let len = xs.len().min(BLOCK);
    let (xs, ys, ts) = (&xs[..len], &ys[..len], &ts[..len]);
    let (cs, sn, acc, best) = (
        &mut buf.c[..len],
        &mut buf.s[..len],
        &mut buf.ll[..len],
        &mut buf.best[..len],
    );
    for k in 0..len {
        (sn[k], cs[k]) = kernel::sin_cos(ts[k]);
        acc[k] = 0.0;
    }
    let (inv2var, floor, fov) = (pass.inv2var, pass.floor, pass.fov);
    let kc = KnownConsts {
        inv2var,
        neg_floor: -floor,
    };
    let dir_scale = pass.behind_floors.unwrap_or(1.0);
    let dets = &pass.dets;
    // Built at the block's first class detection (into `buf.bound`;
    // false: exhaustive).
    let mut built: Option<bool> = None;
    let mut cands: Vec<u16, L> = Vec::new();
    let all_round = fov.is_all_round();
    let lms = map.landmarks();
    // A detection scored by the known sweep: a known one, or a class
    // detection whose term is the known term of one landmark
    // ([`CloudCands::single`]) or, where the lanes gain from it
    // ([`lanes::PAIRED_SLOTS`]), of the nearer of two
    // ([`CloudCands::pair`]).
    let at = |l: usize| lms.get(l).map(|lm| (lm.x, lm.y));
    let as_known = |j: usize| -> Option<KnownDet> {
        let &(cz, sz, target) = dets.get(j)?;
        let (lx, ly) = match target {
            Target::Known { x, y } => (x, y),
            Target::Class(_) => match buf.cloud.single(j) {
                Some(l) => at(l)?,
                None if lanes::PAIRED_SLOTS => at(buf.cloud.pair(j)?[0])?,
                None => return None,
            },
        };
        Some(KnownDet {
            cz: cz * dir_scale,
            sz: sz * dir_scale,
            lx,
            ly,
        })
    };
    // The pair's other landmark, where the known sweep takes pairs.
    let second = |j: usize| -> Option<(f32, f32)> {
        if lanes::PAIRED_SLOTS {
            at(buf.cloud.pair(j)?[1])
        } else {
            None
        }
    };
    let mut i = 0;
    while i < dets.len() {
        if let Some(a) = as_known(i) {
            // Up to four known detections in one sweep: fewer loads and
            // stores, and each particle still adds its terms in detection
            // order (the same bits).
            let first = i;
            i += 1;
            let sw = (xs, ys, &*cs, &*sn, &mut *acc);
            if pass.behind_floors.is_none() {
                // The plain form (a very wide bearing σ): one at a time
                // (no pairs: they take the scaled form).
                known_sweep::<false, 1, 0>(xs, ys, cs, sn, acc, [a], [(a.lx, a.ly)], &kc);
            } else if let (Some(b), Some(c), Some(d)) =
                (as_known(i), as_known(i + 1), as_known(i + 2))
            {
                i += 3;
                let pairs = [first, first + 1, first + 2, first + 3].map(second);
                slots_sweep(sw, [a, b, c, d], pairs, &kc);
            } else if let Some(b) = as_known(i) {
                i += 1;
                slots_sweep(sw, [a, b], [first, first + 1].map(second), &kc);
            } else {
                slots_sweep(sw, [a], [second(first)], &kc);
            }
            continue;
        }
        let (cz, sz, target) = dets[i];
        i += 1;
        match target {
            Target::Known { .. } => {}
            Target::Class(class) => {
                // Skips only landmarks that cannot change the term for any
                // particle of the block (`filter::prune`'s invariant, which
                // a change to this term must keep); `None`: all of them.
                let list = match buf.cloud.of(i - 1) {
                    Some(list) => Some(list),
                    None if *built.get_or_insert_with(|| {
                        !buf.cloud.is_on() && buf.bound.build(xs, ys, ts, &pass.prune, map)
                    }) =>
                    {
                        let b = &buf.bound;
                        b.candidates(b.direction(cz, sz), class, &pass.prune, &mut cands);
                        Some(&cands[..])
                    }
                    None => None,
                };
                let n = list.map_or(lms.len(), <[u16]>::len);
                // The landmarks scored, in map order: position and class term.
                let scored = |c: usize| {
                    let j = match list {
                        Some(l) => usize::from(*l.get(c)?),
                        None => c,
                    };
                    let lm = lms.get(j)?;
                    let class_ll = if lm.class == class {
                        0.0
                    } else if pass.other_class_ll > f32::NEG_INFINITY {
                        pass.other_class_ll
                    } else {
                        return None;
                    };
                    Some(ClassCand {
                        lx: lm.x,
                        ly: lm.y,
                        class_ll,
                    })
                };
                let m = (0..n).filter(|&c| scored(c).is_some()).count();
                let cc = ClassConsts {
                    cz,
                    sz,
                    fov,
                    inv2var,
                    floor,
                    // None in view: as bad as the worst innovation.
                    worst: -2.0 * inv2var,
                    scaled: KnownDet {
                        cz: cz * dir_scale,
                        sz: sz * dir_scale,
                        lx: 0.0,
                        ly: 0.0,
                    },
                    kc,
                };
                let floored = cc.worst <= floor;
                // The scaled form all round only: where a narrow view keeps
                // detections off the known sweep, it would save nothing.
                let scaled = pass.class_scale().is_some();
                let mut done = 0;
                if let (true, true, 2, 2, Some(t1), Some(t2)) =
                    (scaled, all_round, n, m, scored(0), scored(1))
                {
                    let b = (xs, ys, &*cs, &*sn, &mut *acc, &mut *best);
                    class_pair_sweep(b, [t1, t2], &cc);
                    continue;
                }
                for c in 0..n {
                    let Some(t) = scored(c) else { continue };
                    done += 1;
                    let b = (xs, ys, &*cs, &*sn, &mut *acc, &mut *best);
                    // `WORST_FLOORED` matters to the last sweep only, and
                    // holds whenever the scaled form does (`inv2var ≥
                    // −floor`, so `worst = −2·inv2var ≤ floor`).
                    match (scaled, all_round, floored, done == 1, done == m) {
                        // (`scaled` implies `all_round`.)
                        (true, _, _, true, true) => {
                            class_sweep::<true, true, true, true, true>(b, t, &cc)
                        }
                        (true, _, _, true, false) => {
                            class_sweep::<true, true, true, true, false>(b, t, &cc)
                        }
                        (true, _, _, false, true) => {
                            class_sweep::<true, true, true, false, true>(b, t, &cc)
                        }
                        (true, _, _, false, false) => {
                            class_sweep::<true, true, true, false, false>(b, t, &cc)
                        }
                        (false, true, true, true, true) => {
                            class_sweep::<false, true, true, true, true>(b, t, &cc)
                        }
                        (false, true, false, true, true) => {
                            class_sweep::<false, true, false, true, true>(b, t, &cc)
                        }
                        (false, true, _, true, false) => {
                            class_sweep::<false, true, false, true, false>(b, t, &cc)
                        }
                        (false, true, true, false, true) => {
                            class_sweep::<false, true, true, false, true>(b, t, &cc)
                        }
                        (false, true, false, false, true) => {
                            class_sweep::<false, true, false, false, true>(b, t, &cc)
                        }
                        (false, true, _, false, false) => {
                            class_sweep::<false, true, false, false, false>(b, t, &cc)
                        }
                        (false, false, true, true, true) => {
                            class_sweep::<false, false, true, true, true>(b, t, &cc)
                        }
                        (false, false, false, true, true) => {
                            class_sweep::<false, false, false, true, true>(b, t, &cc)
                        }
                        (false, false, _, true, false) => {
                            class_sweep::<false, false, false, true, false>(b, t, &cc)
                        }
                        (false, false, true, false, true) => {
                            class_sweep::<false, false, true, false, true>(b, t, &cc)
                        }
                        (false, false, false, false, true) => {
                            class_sweep::<false, false, false, false, true>(b, t, &cc)
                        }
                        (false, false, _, false, false) => {
                            class_sweep::<false, false, false, false, false>(b, t, &cc)
                        }
                    }
                }
                if m == 0 {
                    let t = kernel::max(cc.worst, floor);
                    for a in acc.iter_mut() {
                        *a += t;
                    }
                }
            }
        }
    }
    if let Some(cam) = &pass.camera {
        cam.add(xs, ys, cs, sn, map, &buf.view, acc);
    }
}

/// A landmark a class detection is scored against: its position and the
/// class term (`0` for the detection's own class, `other_class_ll` for
/// another under confusion).
#[derive(Clone, Copy)]
struct ClassCand {
    lx: f32,
    ly: f32,
    class_ll: f32,
}

/// The constants of one class detection's sweeps.
struct ClassConsts {
    /// The detection's bearing unit vector.
    cz: f32,
    sz: f32,
    fov: FieldOfView,
    inv2var: f32,
    floor: f32,
    /// The term when no landmark is in view.
    worst: f32,
    /// The scaled form's bearing unit vector (times `√inv2var`; its
    /// landmark unused) and constants, as the known sweep takes them.
    scaled: KnownDet,
    kc: KnownConsts,
}

/// A block's lanes for [`class_sweep`]: positions, heading unit vectors,
/// the log-likelihoods and the running best.
type SweepLanes<'a> = (
    &'a [f32],
    &'a [f32],
    &'a [f32],
    &'a [f32],
    &'a mut [f32],
    &'a mut [f32],
);

/// One landmark's sweep of a class detection over the block: each
/// particle's term `class_ll − inv2var · g` (`-inf` out of view) into its
/// running best, `best = max(term, best)`. The first sweep (`FIRST`)
/// starts from `-inf` instead of reading `best`; the last (`LAST`) adds
/// the floored best (`worst` when none is in view) to `acc` instead of
/// storing it. Landmark by landmark, in map order, this is the exhaustive
/// "best over the landmarks, then the floor" bit for bit, with no store and
/// reload of `best` when a detection has one candidate (the common case
/// once `filter::prune` has pruned), and no view test all round.
///
/// With `SCALED` (all round, and the pass's `behind_floors`: a landmark
/// behind the measured direction always scores the floor) the term is `class_ll −
/// min(p, −floor)` with `p` the known sweep's scaled penalty
/// ([`known_penalty`]): the same function of the innovation up to
/// rounding, floored alike. A detection of one landmark of its own class
/// then adds `0 − min(p, −floor) ≥ floor`, which is the known term of that
/// landmark bit for bit (`acc + (0 − q) = acc − q` with `q ≥ +0`, and
/// `acc` never `−0`), so [`block_log_likelihoods`] sweeps it with the
/// known ones.
#[inline(always)]
fn class_sweep<
    const SCALED: bool,
    const ALL_ROUND: bool,
    const WORST_FLOORED: bool,
    const FIRST: bool,
    const LAST: bool,
>(
    (xs, ys, cs, sn, acc, best): SweepLanes<'_>,
    t: ClassCand,
    k: &ClassConsts,
) {
    let len = acc.len();
    let [xs, ys, cs, sn] = trim4(len, [xs, ys, cs, sn]);
    let best = &mut best[..len];
    let lm = KnownDet {
        lx: t.lx,
        ly: t.ly,
        ..k.scaled
    };
    for i in 0..len {
        let (dx, dy) = (t.lx - xs[i], t.ly - ys[i]);
        let v = if SCALED {
            // All round: every landmark is in view.
            t.class_ll - known_penalty::<true>(cs[i], sn[i], xs[i], ys[i], lm, &k.kc)
        } else {
            let (ux, uy) = rotate(cs[i], sn[i], k.cz, k.sz);
            let g = innovation_sq(ux, uy, dx, dy);
            let seen = ALL_ROUND
                || k.fov
                    .contains_direction(cs[i] * dx + sn[i] * dy, dx * dx + dy * dy);
            if seen {
                t.class_ll - k.inv2var * g
            } else {
                f32::NEG_INFINITY
            }
        };
        if FIRST && LAST && WORST_FLOORED {
            // `max(v, -inf)`, `-inf` → `worst`, then `max(·, floor)`: with
            // `worst ≤ floor`, a NaN or `-inf` term gives `floor` either
            // way, so `max(v, floor)` is the same bits.
            acc[i] += kernel::max(v, k.floor);
        } else if FIRST && LAST {
            // `max(v, -inf)`, then `-inf` → `worst`: `v` unless it is
            // `-inf` or NaN.
            let b = if v > f32::NEG_INFINITY { v } else { k.worst };
            acc[i] += kernel::max(b, k.floor);
        } else {
            let prev = if FIRST { f32::NEG_INFINITY } else { best[i] };
            let b = kernel::max(v, prev);
            if LAST && WORST_FLOORED {
                // As above: `-inf` → `worst` changes nothing past the floor.
                acc[i] += kernel::max(b, k.floor);
            } else if LAST {
                let b = if b == f32::NEG_INFINITY { k.worst } else { b };
                acc[i] += kernel::max(b, k.floor);
            } else {
                best[i] = b;
            }
        }
    }
}

/// A class detection with two candidates, all round in the scaled form,
/// in one sweep: the measured direction rotated once for both, and no
/// store and reload of the running best. The same operations, particle by
/// particle, as [`class_sweep`]'s first and last sweeps of the two, so the
/// same bits.
#[inline(always)]
fn class_pair_sweep(
    (xs, ys, cs, sn, acc, _): SweepLanes<'_>,
    [t1, t2]: [ClassCand; 2],
    k: &ClassConsts,
) {
    let len = acc.len();
    let [xs, ys, cs, sn] = trim4(len, [xs, ys, cs, sn]);
    let (scaled, nf) = (k.scaled, k.kc.neg_floor);
    for i in 0..len {
        let (ux, uy) = scaled.rotate(cs[i], sn[i]);
        let v1 = t1.class_ll - scaled_penalty_to(ux, uy, t1.lx - xs[i], t1.ly - ys[i], nf);
        let v2 = t2.class_ll - scaled_penalty_to(ux, uy, t2.lx - xs[i], t2.ly - ys[i], nf);
        let b = kernel::max(v2, kernel::max(v1, f32::NEG_INFINITY));
        acc[i] += kernel::max(b, k.floor);
    }
}

/// A detection of a known landmark: its bearing's unit vector and the
/// landmark's position.
#[derive(Clone, Copy)]
pub(super) struct KnownDet {
    pub(super) cz: f32,
    pub(super) sz: f32,
    pub(super) lx: f32,
    pub(super) ly: f32,
}

impl KnownDet {
    /// The direction a particle with heading unit vector `(c, s)` would
    /// measure this detection in, in the world frame: [`rotate`] by the
    /// bearing's unit vector (scaled by `√inv2var` in the scaled form).
    #[inline(always)]
    pub(super) fn rotate(self, c: f32, s: f32) -> (f32, f32) {
        rotate(c, s, self.cz, self.sz)
    }
}

/// One particle's penalty for a known detection: minus its floored
/// log-likelihood term, `min(inv2var · g, −floor)` (subtracting it adds
/// `max(−inv2var · g, floor)`, bit for bit).
///
/// With `BEHIND_FLOORS` (the pass knows that a landmark behind the measured
/// direction always scores the floor: `inv2var ≥ −floor`) the detection's
/// unit vector comes scaled by `√inv2var`, so the penalty needs no multiply,
/// and "behind" scores the floor directly instead of through `2 − sin² e`:
/// three SIMD operations fewer per particle and detection.
#[inline(always)]
pub(super) fn known_penalty<const BEHIND_FLOORS: bool>(
    c: f32,
    s: f32,
    x: f32,
    y: f32,
    d: KnownDet,
    k: &KnownConsts,
) -> f32 {
    let (ux, uy) = d.rotate(c, s);
    if BEHIND_FLOORS {
        scaled_penalty_to(ux, uy, d.lx - x, d.ly - y, k.neg_floor)
    } else {
        kernel::min(
            k.inv2var * innovation_sq(ux, uy, d.lx - x, d.ly - y),
            k.neg_floor,
        )
    }
}

/// [`known_penalty`]'s scaled form from the measured direction `u`
/// (scaled by `√inv2var`) and the offset `d` to the landmark.
#[inline(always)]
fn scaled_penalty_to(ux: f32, uy: f32, dx: f32, dy: f32, neg_floor: f32) -> f32 {
    let dot = ux * dx + uy * dy;
    let cross = ux * dy - uy * dx;
    let r2 = dx * dx + dy * dy;
    lanes::scaled_penalty(dot > 0.0, cross, r2, neg_floor)
}

/// The pass constants [`known_penalty`] needs.
#[derive(Clone, Copy)]
pub(super) struct KnownConsts {
    pub(super) inv2var: f32,
    pub(super) neg_floor: f32,
}

/// Subtracts each particle's penalties for the `G` detections `d`, in
/// order, from `acc` (one sweep over the block for up to four detections).
///
/// The slots whose bit is set in `P` (scaled form only: `F`) are own-class
/// pairs, `d2` the slot's other landmark: the penalty `min(q₂, q₁)` of the
/// two from one rotation of the measured direction. The class sweeps' pair
/// term is `0 − q` of the larger of `−q₁`, `−q₂`, floored (where no floor
/// binds, `q ≤ −floor`), so subtracting this minimum is the same bits, each
/// particle's terms still in detection order. `P = 0` is the plain known
/// sweep (`d2` unread).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn known_sweep<const F: bool, const G: usize, const P: u32>(
    xs: &[f32],
    ys: &[f32],
    cs: &[f32],
    sn: &[f32],
    acc: &mut [f32],
    d: [KnownDet; G],
    d2: [(f32, f32); G],
    kc: &KnownConsts,
) {
    debug_assert!(F || P == 0, "pairs take the scaled form");
    let len = sweep_len(acc.len());
    let [xs, ys, cs, sn] = trim4(len, [xs, ys, cs, sn]);
    let acc = &mut acc[..len];
    let nf = kc.neg_floor;
    for k in 0..len {
        let (c, s, x, y) = (cs[k], sn[k], xs[k], ys[k]);
        let mut a = acc[k];
        for (j, (det, (lx2, ly2))) in d.into_iter().zip(d2).enumerate() {
            a -= if F && (P >> j) & 1 == 1 {
                let (ux, uy) = det.rotate(c, s);
                let q1 = scaled_penalty_to(ux, uy, det.lx - x, det.ly - y, nf);
                kernel::min(scaled_penalty_to(ux, uy, lx2 - x, ly2 - y, nf), q1)
            } else {
                known_penalty::<F>(c, s, x, y, det, kc)
            };
        }
        acc[k] = a;
    }
}

/// A block's lanes for [`slots_sweep`]: positions, heading unit vectors
/// and the log-likelihoods.
type SlotLanes<'a> = (&'a [f32], &'a [f32], &'a [f32], &'a [f32], &'a mut [f32]);

/// The scaled-form known sweep of `G` detections `d`, each with the other
/// landmark of its own-class pair where it has one ([`CloudCands::pair`]):
/// [`known_sweep`] with the slots' pattern as a constant
/// (one instantiation a pattern, on the targets that take pairs).
#[inline(always)]
fn slots_sweep<const G: usize>(
    (xs, ys, cs, sn, acc): SlotLanes<'_>,
    d: [KnownDet; G],
    pairs: [Option<(f32, f32)>; G],
    kc: &KnownConsts,
) {
    let mut pattern = 0u32;
    for (j, p) in pairs.iter().enumerate() {
        if p.is_some() {
            pattern |= 1 << j;
        }
    }
    let mut d2 = d.map(|det| (det.lx, det.ly));
    if !lanes::PAIRED_SLOTS || pattern == 0 {
        known_sweep::<true, G, 0>(xs, ys, cs, sn, acc, d, d2, kc);
        return;
    }
    for (o, p) in d2.iter_mut().zip(pairs) {
        if let Some(p) = p {
            *o = p;
        }
    }
    macro_rules! by_pattern {
        ($($p:literal)*) => {
            match pattern {
                $($p => known_sweep::<true, G, $p>(xs, ys, cs, sn, acc, d, d2, kc),)*
                _ => known_sweep::<true, G, 15>(xs, ys, cs, sn, acc, d, d2, kc),
            }
        };
    }
    match G {
        1 => by_pattern!(1),
        2 => by_pattern!(1 2 3),
        _ => by_pattern!(1 2 3 4 5 6 7 8 9 10 11 12 13 14),
    }
}

/// A particle's log-likelihood `ll`, or `-inf` when it was thrown out of the
/// plane: it carries no weight.
#[inline(always)]
pub(super) fn finite_only(x: f32, y: f32, ll: f32) -> f32 {
    if x.is_finite() && y.is_finite() {
        ll
    } else {
        f32::NEG_INFINITY
    }
}

/// The heading unit vector `(c, s)` rotated by a bearing's unit vector
/// `(cz, sz)`: the direction, in the world frame, in which a particle
/// with that heading would measure a detection at that bearing (the
/// angle sum `θ + z` as `(cos, sin)`, without a `sin_cos` per particle).
/// It is unit when both are; a scaled `(cz, sz)` scales it alike.
///
/// Written as exactly these operations, in this order: each of the four
/// products rounded to `f32`, then one difference and one sum, `c·cz −
/// s·sz` and `s·cz + c·sz`. Rust never contracts a multiply and an add
/// into a fused multiply-add, and nothing here asks for one (no
/// `mul_add`), so x86 SSE2, the Cortex-M4F's FPU and the M0's soft float
/// all round the same way and every target computes the same bits; an
/// FMA, or a different pairing of products and sums, would move the last
/// bit and with it every trace. One helper for every f32 site (the known,
/// class and pair sweeps, and `prune`'s block centre) keeps them the same
/// operations.
#[inline(always)]
pub(super) fn rotate(c: f32, s: f32, cz: f32, sz: f32) -> (f32, f32) {
    (c * cz - s * sz, s * cz + c * sz)
}

/// A generalised squared innovation between the measured direction `u`
/// (unit) and the direction `d` to the landmark, without `atan2`:
/// `sin² e` while the landmark is ahead of the measured direction
/// (`u·d > 0`), `2 − sin² e` behind it. It equals `e²` to within `e⁴/3`
/// (0.7% at 8°, where the robust floor takes over anyway), grows
/// monotonically with `|e|` up to 2 at `e = π`, and costs one division.
#[inline(always)]
pub fn innovation_sq(ux: f32, uy: f32, dx: f32, dy: f32) -> f32 {
    let dot = ux * dx + uy * dy;
    let cross = ux * dy - uy * dx;
    let q = cross * cross / (dx * dx + dy * dy);
    if dot > 0.0 {
        q
    } else {
        2.0 - q
    }
}
