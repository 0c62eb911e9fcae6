//! A second opinion on the refined track where one update says too little
//! to judge it: a track of its own from a wide prior, fed the same
//! detections, compared with the track once it has absorbed
//! [`PROBE_DETECTIONS`] of them.
//!
//! The refinement's own tests (`filter::refine`: the local search, a track
//! that fits better, a track the step refuses) judge one update's
//! detections, at least four of them. With one bearing a step (obs-one)
//! none can: a cloud that converged a few decimetres off in the first
//! steps, tighter than its error (a cloud short of distinct samples), is
//! carried into the track, and a far bearing then moves a track of a few
//! centimetres' σ by a millimetre. Seeds 35 and 126 of the tuning set sat
//! 0.5 m off, ten times their σ, for 600 steps, every bearing fitting
//! within its noise; seed 161 2 m off for 200.
//!
//! The probe starts at the track's mean with the track's covariance
//! widened by the local search's prior (`refine::LOCAL_PRIOR`: a metre, 0.1
//! rad), so it does not inherit the track's certainty, and is predicted and
//! updated as the track is (the same gated Gauss–Newton step). If the track
//! is right and its covariance honest, the track is the efficient estimate
//! and the probe an inefficient one on a subset of its information, so
//! their difference has the covariance `Pprobe − Ptrack` (Hausman's test);
//! when its NEES exceeds [`DISAGREE_NEES`], the track's certainty is not
//! what the detections support, and the cloud is moved onto the probe
//! (widened as the local search widens it) and the track restarts from the
//! cloud, and a new probe starts from it; otherwise the probe keeps what it
//! has learnt and is judged again after as many detections more (a probe
//! restarted at each judgement pooled obs-one 1.24 on seeds 1–200, 1.21
//! kept).
//!
//! It runs only through updates with fewer than
//! [`MIN_DETECTIONS_TO_DISAGREE`] detections, all with ids, and a view all
//! round: an update the one-update tests can judge drops it (with every
//! landmark in view a probe would be as certain as the track after its
//! first update), and so does a narrow view, whose sparse stretches are
//! long stares at one or two landmarks: there the probe's Laplace
//! covariance, on the curved ridge of poses that see one landmark at the
//! same bearings, moved right tracks (fov-60 on seeds 1–200 pooled 1.16 →
//! 1.20 with it; seed 34 0.23 → 0.49 m), and a narrow-view robot has its
//! own remedy, it looks around when its cloud spreads (`app::drive`). Its
//! cost is the track's: one Gauss–Newton update a step.

use super::measurement::{Assoc, Target};
use super::refine::{
    diff, inverse, nees, DISAGREE_NEES, LOCAL_PRIOR, MIN_DETECTIONS_TO_DISAGREE, REFINE_BELOW_M,
    REFINE_BELOW_RAD,
};
use super::{Arith, Estimate, ParticleFilter};
use crate::map::Map;
use crate::math;

/// The probe is compared with the track once it has absorbed this many
/// detections (ten seconds of one bearing a step).
pub const PROBE_DETECTIONS: u16 = 100;

impl<const N: usize, A: Arith> ParticleFilter<N, A> {
    /// Starts, feeds or judges the probe after the update's refinement
    /// (see the module docs).
    pub(super) fn follow_probe<const L: usize>(&mut self, assoc: &[Assoc], map: &Map<L>) {
        let Some(track) = self.track else {
            self.probe = None;
            return;
        };
        let known = !assoc.is_empty()
            && assoc
                .iter()
                .all(|a| matches!(a.target, Target::Known { .. }));
        let all_round = self.config.fov_half_rad >= math::PI;
        if !known || !all_round || assoc.len() >= MIN_DETECTIONS_TO_DISAGREE {
            // The one-update tests judge this update (or it has no ids, or
            // the view is narrow: see the module docs).
            self.probe = None;
            return;
        }
        let Some((probe, absorbed)) = self.probe else {
            let mut cov = track.cov;
            for (v, w) in cov.iter_mut().zip(&LOCAL_PRIOR) {
                *v += *w;
            }
            self.probe = Some((Estimate { cov, ..track }, 0));
            return;
        };
        let probe = match self.gauss_newton(probe, assoc, map) {
            Some((p, _)) if p.pose.is_finite() => p,
            _ => probe,
        };
        // At most MAX_DETECTIONS an update: cannot reach u16::MAX.
        let absorbed = absorbed.saturating_add(assoc.len() as u16);
        if absorbed < PROBE_DETECTIONS {
            self.probe = Some((probe, absorbed));
            return;
        }
        let d = diff(probe.pose, track.pose);
        let mut apart_cov = probe.cov;
        for (v, t) in apart_cov.iter_mut().zip(&track.cov) {
            *v -= *t;
        }
        // Where the difference of the covariances is not positive definite
        // (the track less certain than the probe somewhere), the probe's
        // own: a looser test, never a tighter one.
        let apart = if inverse(&apart_cov).is_some() {
            nees(&apart_cov, d)
        } else {
            nees(&probe.cov, d)
        };
        // The probe judges only once its window has pinned it as the cloud
        // must be pinned to be refined: a window of one landmark's bearings
        // (a narrow view's long stare) leaves it a metre wide along the
        // line of sight, and its Laplace covariance on that curved ridge
        // says little.
        let pinned =
            probe.position_sigma() < REFINE_BELOW_M && probe.heading_sigma() < REFINE_BELOW_RAD;
        if pinned && apart >= DISAGREE_NEES {
            let cloud = self.cloud_estimate();
            self.move_cloud(&cloud, &probe);
            self.track = None;
            self.search = None;
            self.probe = None;
        } else {
            // Not apart (yet): the probe keeps what it has learnt, and is
            // judged again after as many detections more.
            self.probe = Some((probe, 0));
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::filter::{FilterConfig, ParticleFilter};
    use crate::hal::Detection;
    use crate::math;
    use crate::model::Pose;
    use rand_core::SeedableRng;

    #[test]
    fn a_track_stuck_half_a_metre_off_on_one_bearing_a_step_is_found_out() {
        // Eight landmarks 15 m all round, one exact bearing an update from
        // the origin; the cloud (and the track from it) 2 cm wide about a
        // pose half a metre off, where each bearing is about 1σ off: no
        // single update can tell, the cloud cannot diffuse, and the
        // track's Kalman gain moves it a few per cent in a hundred.
        let map = crate::filter::tests::red_ring_of_eight();
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(11);
        let mut pf: ParticleFilter<500> = ParticleFilter::new(FilterConfig::default());
        let off = Pose {
            x: 0.5,
            ..Pose::ORIGIN
        };
        pf.init_around(off, [0.02, 0.02, 0.002], 500, &mut rng)
            .unwrap();
        let mut errors = [0.0f32; 2];
        for k in 0..250usize {
            let l = map.landmarks()[(3 * k) % 8];
            let d = Detection::with_id(Pose::ORIGIN.bearing_to(l.x, l.y), l.class, l.id);
            pf.update(&[d], &map, &mut rng).unwrap();
            let e = pf.estimate().pose;
            let err = math::sqrt(e.x * e.x + e.y * e.y);
            if k == 50 {
                errors[0] = err;
            }
            errors[1] = err;
        }
        // Still off before the probe's first judgement, near the truth after.
        assert!(errors[0] > 0.3, "{errors:?}");
        assert!(errors[1] < 0.15, "{errors:?}");
    }
}
