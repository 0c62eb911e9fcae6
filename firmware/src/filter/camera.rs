//! The camera terms of the likelihood: what a colour-only, narrow-view
//! sensor says by what it did *not* see, and where the robot cannot be.
//!
//! A detection with a class but no id is matched, per particle, to the
//! best-fitting landmark of its class in view (the module docs of
//! [`super`]). With a narrow view that alone lets a wrong pose explain the
//! bearings well enough: a handful of same-coloured landmarks fit some
//! other place on the map too. What the wrong pose cannot fake is the
//! *count*: from it, the landmarks of each class that must be in view are
//! a different number than the camera reported. So each class-only update
//! adds, per particle and per class `c`, with `in_c` the landmarks of class
//! `c` surely in view (bearing inside the field of view shrunk by
//! `edge_margin_rad`), `maybe_c` those possibly in view (the view grown by
//! the margin) and `k_c` the detections reported as class `c`:
//!
//! `max(0, in_c − k_c) · ln p_miss + max(0, k_c − maybe_c) · ln p_extra`
//!
//! — a landmark that should have been seen and was not, and a detection
//! more than the landmarks that could explain it. `p_miss` is the
//! probability that a landmark in view is not reported as its own class
//! (a miss, or a confusion: `1 − (1 − miss_prob)(1 − class_confusion)`),
//! `p_extra` that of a detection beyond those (an outlier or a confusion).
//! The margin keeps a landmark on the edge of the view from deciding a
//! particle's fate on a fraction of a degree.
//!
//! A particle outside the map's bounds (where the robot cannot be) adds
//! `outside_ll` per update, so a cloud that wandered out of the map dies
//! there as soon as any particle inside explains the view as well.
//!
//! With a view all round the count terms are off (every pose sees every
//! landmark: the counts carry no information).
//!
//! All of this runs only in updates whose detections all carry a class and
//! no id (the known-id path is untouched), costs two field-of-view tests
//! per particle and landmark whose tests the cloud does not decide
//! ([`ViewSplit`]: for a tracking cloud, the few landmarks near the edges
//! of its view), and uses only `crate::math` and comparisons, so x86 and
//! the Cortex-M4F compute the same bits.

use super::lanes::{trim4, BLOCK};
use super::prune::{Spread, MARGIN_RAD};
use super::Estimate;
use crate::geometry::wrap;
use crate::geometry::FieldOfView;
use crate::map::{Bounds, Class, Map};
use crate::math::{self, PI};

/// Settings of the camera terms (see the module docs of `filter::camera`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct Camera {
    /// Whether class-only updates add the camera terms.
    pub enabled: bool,
    /// Probability that a landmark in view is not detected at all.
    pub miss_prob: f32,
    /// Probability of a detection beyond the landmarks in view (clutter).
    pub extra_prob: f32,
    /// Half-width of the band about the edge of the view in which a
    /// landmark may or may not be seen, radians.
    pub edge_margin_rad: f32,
    /// Log-likelihood a particle outside the map's bounds gets per update
    /// (≤ 0; 0 disables it).
    pub outside_ll: f32,
    /// Lost test of class-only updates: augmented MCL's long-term average
    /// is held at least at this per-detection likelihood (what a pose that
    /// explains the view scores), so a cloud that converged on a wrong pose
    /// from the start is still found out (0 disables it).
    pub lik_reference: f32,
    /// The lost test injects only while the cloud's position spread is below
    /// this, metres (a spread cloud is still searching, and says so).
    pub lost_spread_m: f32,
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            enabled: true,
            miss_prob: 0.05,
            extra_prob: 0.1,
            edge_margin_rad: 0.07,
            outside_ll: -20.0,
            lik_reference: 0.2,
            lost_spread_m: 2.0,
        }
    }
}

impl Camera {
    /// Whether the settings are usable.
    pub fn is_valid(&self) -> bool {
        let open = |p: f32| p.is_finite() && p > 0.0 && p < 1.0;
        open(self.miss_prob)
            && open(self.extra_prob)
            && self.edge_margin_rad.is_finite()
            && self.edge_margin_rad >= 0.0
            && self.outside_ll.is_finite()
            && self.outside_ll <= 0.0
            && self.lik_reference.is_finite()
            && (0.0..=1.0).contains(&self.lik_reference)
            && self.lost_spread_m.is_finite()
            && self.lost_spread_m >= 0.0
    }
}

/// The camera terms of one update, prepared once.
#[derive(Clone, Copy, Debug)]
pub(super) struct CameraPass {
    /// Detections reported per class.
    counts: [f32; Class::COUNT],
    ln_miss: f32,
    ln_extra: f32,
    inner: FieldOfView,
    outer: FieldOfView,
    outside_ll: f32,
    bounds: Bounds,
    /// Whether the count terms apply (a view all round sees every landmark
    /// from every pose: the counts say nothing, only add noise).
    counts_on: bool,
}

impl CameraPass {
    /// The pass for detections of these classes (`None` when disabled).
    pub(super) fn new(
        camera: &Camera,
        fov_half_rad: f32,
        class_confusion: f32,
        classes: impl Iterator<Item = Class>,
        bounds: Bounds,
    ) -> Option<Self> {
        if !camera.enabled {
            return None;
        }
        let mut counts = [0.0f32; Class::COUNT];
        for c in classes {
            counts[c as usize] += 1.0;
        }
        let p_miss = 1.0 - (1.0 - camera.miss_prob) * (1.0 - class_confusion);
        let p_extra = camera.extra_prob.max(class_confusion);
        let inner = (fov_half_rad - camera.edge_margin_rad).max(0.0);
        let outer = fov_half_rad + camera.edge_margin_rad;
        Some(CameraPass {
            counts,
            ln_miss: math::ln(p_miss),
            ln_extra: math::ln(p_extra),
            inner: FieldOfView::new(inner),
            outer: FieldOfView::new(outer),
            outside_ll: camera.outside_ll,
            bounds,
            counts_on: fov_half_rad < PI,
        })
    }

    /// Adds the camera terms of one block of particles to `acc`; `cs`, `sn`
    /// are the particles' heading unit vectors, `split` the view tests the
    /// cloud decides ([`ViewSplit::OFF`]: none).
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn add<const L: usize>(
        &self,
        xs: &[f32],
        ys: &[f32],
        cs: &[f32],
        sn: &[f32],
        map: &Map<L>,
        split: &ViewSplit,
        acc: &mut [f32],
    ) {
        let len = xs.len().min(BLOCK).min(acc.len());
        let [xs, ys, cs, sn] = trim4(len, [xs, ys, cs, sn]);
        let acc = &mut acc[..len];
        let (mut sure, mut maybe) = ([0.0f32; BLOCK], [0.0f32; BLOCK]);
        for class in Class::ALL {
            if !self.counts_on {
                break;
            }
            // The landmarks every particle sees or misses alike, counted
            // once; the rest tested particle by particle. Counts are small
            // integers, exact in any order: the same bits as testing all.
            let (s0, m0) = split.decided(class);
            sure[..len].fill(s0);
            maybe[..len].fill(m0);
            let tested = map
                .iter()
                .enumerate()
                .filter(|(j, l)| l.class == class && split.open(*j));
            for (_, lm) in tested {
                for k in 0..len {
                    let (dx, dy) = (lm.x - xs[k], lm.y - ys[k]);
                    let along = cs[k] * dx + sn[k] * dy;
                    let r2 = dx * dx + dy * dy;
                    sure[k] += if self.inner.contains_direction(along, r2) {
                        1.0
                    } else {
                        0.0
                    };
                    maybe[k] += if self.outer.contains_direction(along, r2) {
                        1.0
                    } else {
                        0.0
                    };
                }
            }
            let kc = self.counts[class as usize];
            for k in 0..len {
                let missed = (sure[k] - kc).max(0.0);
                let extra = (kc - maybe[k]).max(0.0);
                acc[k] += missed * self.ln_miss + extra * self.ln_extra;
            }
        }
        if self.outside_ll < 0.0 {
            let b = &self.bounds;
            for k in 0..len {
                if !b.contains(xs[k], ys[k]) {
                    acc[k] += self.outside_ll;
                }
            }
        }
    }
}

/// The camera pass's view tests that the whole cloud decides: a landmark
/// surely inside the inner view (or surely outside the outer) from every
/// particle adds the same count to each, so it is counted once a pass and
/// not tested per particle.
///
/// From the cloud's [`Spread`]: its positions lie in a disk (centre `c`,
/// radius `ρ`), its headings in `tc ± ht`. The angle from a particle's
/// heading to a landmark at distance `D > ρ` from `c` is within
/// `T = asin(ρ/D) + ht` of the angle `ψ` from the centre's, and
/// `asin(x) ≤ πx/2`; with a margin ([`MARGIN_RAD`], far above the f32
/// rounding of the per-particle test and of the headings' unit vectors) a
/// view of half-angle `h` holds the landmark for every particle when
/// `ψ + T < h`, and for none when `ψ − T > h`.
#[derive(Clone, Copy, Debug)]
pub(super) struct ViewSplit {
    /// Per class: landmarks in the inner view, and in the outer, for
    /// every particle (decided ones only).
    sure: [f32; Class::COUNT],
    maybe: [f32; Class::COUNT],
    /// Bit `j`: landmark `j` is tested per particle (all set: off).
    open: u64,
}

impl ViewSplit {
    /// Nothing decided: every landmark tested per particle.
    pub(super) const OFF: ViewSplit = ViewSplit {
        sure: [0.0; Class::COUNT],
        maybe: [0.0; Class::COUNT],
        open: u64::MAX,
    };

    /// The split for the particles `spread` has seen (off for a map of
    /// more than 64 landmarks, a cloud not finite, or counts off).
    pub(super) fn new<const L: usize>(cam: &CameraPass, spread: &Spread, map: &Map<L>) -> Self {
        let mut split = Self::OFF;
        let Some((cx, cy, rho, tc, ht)) = spread.disk() else {
            return split;
        };
        if !cam.counts_on || map.len() > 64 {
            return split;
        }
        // `Some(in view)` for every particle, `None`: undecided.
        let decide = |fov: &FieldOfView, psi: f32, t: f32| {
            if fov.is_all_round() || psi + t < fov.half() {
                Some(true)
            } else if psi - t > fov.half() {
                Some(false)
            } else {
                None
            }
        };
        for (j, lm) in map.iter().enumerate() {
            let (dx, dy) = (lm.x - cx, lm.y - cy);
            let d = math::sqrt(dx * dx + dy * dy);
            // Well outside the disk (no particle at the landmark; NaN
            // decides nothing).
            let outside = d > 1.01 * rho + 1e-3;
            if !outside {
                continue;
            }
            let t = 0.5 * PI * (rho / d) + ht + MARGIN_RAD;
            let psi = math::abs(wrap(math::atan2(dy, dx) - tc));
            let c = lm.class as usize;
            if let (Some(i), Some(o), Some(s), Some(m)) = (
                decide(&cam.inner, psi, t),
                decide(&cam.outer, psi, t),
                split.sure.get_mut(c),
                split.maybe.get_mut(c),
            ) {
                *s += if i { 1.0 } else { 0.0 };
                *m += if o { 1.0 } else { 0.0 };
                split.open &= !(1u64 << j);
            }
        }
        split
    }

    /// The decided counts of `class`: `(inner, outer)`.
    fn decided(&self, class: Class) -> (f32, f32) {
        let c = class as usize;
        (
            self.sure.get(c).copied().unwrap_or(0.0),
            self.maybe.get(c).copied().unwrap_or(0.0),
        )
    }

    /// How many landmarks are decided for the whole cloud.
    #[cfg(test)]
    pub(super) fn decided_count(&self) -> u32 {
        self.open.count_zeros()
    }

    /// Whether landmark `j` is tested per particle.
    fn open(&self, j: usize) -> bool {
        j >= 64 || (self.open >> j) & 1 == 1
    }
}

impl<const N: usize, A: super::Arith> super::ParticleFilter<N, A> {
    /// The lost test of a class-only update: the fraction of the particles
    /// to replace by random poses, `1 − w_fast / (ratio · max(w_slow,
    /// lik_reference))`, when the cloud claims to be localised (spread
    /// below `lost_spread_m`), else 0.
    pub(super) fn camera_lost_fraction(&self) -> f32 {
        let r = self.config.recovery;
        let cam = self.config.camera;
        let reference = self.w_slow.max(cam.lik_reference);
        let frac = (1.0 - self.w_fast / (r.ratio * reference)).clamp(0.0, r.max_fraction);
        if frac <= 0.0 || self.estimate().position_sigma() >= cam.lost_spread_m {
            return 0.0;
        }
        frac
    }

    /// Whether the filter considers itself localised: its position spread
    /// below the camera's `lost_spread_m` and, when the last update was
    /// class-only with the camera terms on, the short-term likelihood
    /// average at least `ratio ×` the reference (the lost test passes).
    pub fn is_localised(&self) -> bool {
        self.is_localised_with(&self.estimate())
    }

    /// [`Self::is_localised`] given the filter's current [`Self::estimate`]
    /// (a caller that holds it saves computing it again).
    pub fn is_localised_with(&self, estimate: &Estimate) -> bool {
        let r = self.config.recovery;
        let cam = self.config.camera;
        let spread_ok = estimate.position_sigma() < cam.lost_spread_m;
        let lik_ok = !self.class_only
            || cam.lik_reference <= 0.0
            || self.w_fast >= r.ratio * self.w_slow.max(cam.lik_reference);
        spread_ok && lik_ok
    }
}
