//! Per-step metrics that do not flatter: whether the filter's claimed
//! certainty matches its error, and whether the true robot stayed on the
//! map.
//!
//! RMSE from the converged step on says nothing about a run that never
//! converged, nor about a filter that is sure of the wrong place. These
//! count, over *every* step of a run:
//!
//! - **confidently wrong** steps: the estimate claims a position σ
//!   `√(σx² + σy²)` under [`CONFIDENT_SIGMA_M`] while the position error is
//!   over [`WRONG_M`];
//! - **consistent** steps: the position error lies inside the reported
//!   covariance's 99 % ellipse, `NEES = eᵀ Σ⁻¹ e < χ²₂(0.99)`
//!   ([`CHI2_2_99`]), with `Σ` the 2×2 position block of the record's
//!   `cov` (`[xx, xy, xθ, yy, yθ, θθ]`); counted from the converged step on,
//!   and over every step after [`CONSISTENCY_AFTER_STEP`];
//! - **off-map** steps: the true robot outside the map's bounds.
//!
//! A NaN estimate or a covariance that is not positive definite is never
//! inside the ellipse (it claims what no error can meet), and never
//! confidently wrong (it claims nothing).
//!
//! # Examples
//!
//! ```
//! use host_sim::eval::metrics::{inside_99, nees_xy};
//!
//! // σx = 1 m, σy = 0.5 m, uncorrelated: an error of (2, 1) m is NEES 8.
//! let cov = [1.0, 0.0, 0.0, 0.25, 0.0, 0.01];
//! assert!((nees_xy([2.0, 1.0], cov) - 8.0).abs() < 1e-9);
//! assert!(inside_99([2.0, 1.0], cov));
//! assert!(!inside_99([3.0, 1.0], cov)); // NEES 13
//! assert!(!inside_99([0.0, 0.0], [0.0; 6])); // a degenerate claim
//! ```

use crate::record::{RunRecord, StepRecord};
use firmware::map::Bounds;

/// A position σ under this claims to know where the robot is, metres.
pub const CONFIDENT_SIGMA_M: f32 = 0.5;
/// A position error over this is wrong, metres.
pub const WRONG_M: f32 = 2.0;
/// The 99 % quantile of χ² with two degrees of freedom (`−2 ln 0.01`).
pub const CHI2_2_99: f64 = 9.2103;
/// The second consistency count takes the steps after this one.
pub const CONSISTENCY_AFTER_STEP: u32 = 100;
/// A run converged to the right pose if its error stays under 1 m from a
/// step at most this many steps after the start (or after a kidnapping).
pub const RIGHT_WITHIN_STEPS: u32 = 300;

/// `hits` of `of` steps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Count {
    /// Steps that met the condition.
    pub hits: u64,
    /// Steps counted.
    pub of: u64,
}

impl Count {
    /// `hits / of`; NaN when nothing was counted.
    pub fn share(self) -> f64 {
        if self.of == 0 {
            f64::NAN
        } else {
            self.hits as f64 / self.of as f64
        }
    }
}

impl std::ops::Add for Count {
    type Output = Count;

    /// Both counts summed (pooling runs).
    fn add(self, other: Count) -> Count {
        Count {
            hits: self.hits + other.hits,
            of: self.of + other.of,
        }
    }
}

/// The per-step metrics of one run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepMetrics {
    /// Confidently-wrong steps of all steps.
    pub confidently_wrong: Count,
    /// Steps inside the 99 % ellipse, from the converged step on (none
    /// counted if the run did not converge).
    pub consistent_converged: Count,
    /// Steps inside the 99 % ellipse, of the steps after
    /// [`CONSISTENCY_AFTER_STEP`].
    pub consistent_after: Count,
    /// Steps with the true robot outside the map.
    pub off_map_steps: u64,
}

/// `eᵀ Σ⁻¹ e` for the position error `e` (estimate − truth, metres) and the
/// position block of `cov` (`[xx, xy, xθ, yy, yθ, θθ]`); infinite when that
/// block is not positive definite, NaN when anything is NaN.
pub fn nees_xy(e: [f64; 2], cov: [f32; 6]) -> f64 {
    let (xx, xy, yy) = (f64::from(cov[0]), f64::from(cov[1]), f64::from(cov[3]));
    let det = xx * yy - xy * xy;
    if det.is_nan() || e.iter().any(|v| v.is_nan()) {
        return f64::NAN;
    }
    if xx <= 0.0 || det <= 0.0 {
        return f64::INFINITY;
    }
    (yy * e[0] * e[0] - 2.0 * xy * e[0] * e[1] + xx * e[1] * e[1]) / det
}

/// Whether the error `e` lies inside the 99 % ellipse of `cov`.
pub fn inside_99(e: [f64; 2], cov: [f32; 6]) -> bool {
    nees_xy(e, cov) < CHI2_2_99
}

fn error_xy(s: &StepRecord) -> [f64; 2] {
    [
        f64::from(s.estimate.x) - f64::from(s.truth.x),
        f64::from(s.estimate.y) - f64::from(s.truth.y),
    ]
}

/// Whether a step claims a position σ under [`CONFIDENT_SIGMA_M`] with an
/// error over [`WRONG_M`].
pub fn confidently_wrong(s: &StepRecord) -> bool {
    let sigma = (s.cov[0] + s.cov[3]).sqrt();
    sigma < CONFIDENT_SIGMA_M && s.position_error_m > WRONG_M
}

/// Whether the true robot is outside `bounds`.
pub fn off_map(s: &StepRecord, bounds: &Bounds) -> bool {
    !bounds.contains(s.truth.x, s.truth.y)
}

/// Counts the metrics of a run whose converged step is `converged_step`.
pub fn of_run(rec: &RunRecord, converged_step: Option<u32>) -> StepMetrics {
    let mut m = StepMetrics::default();
    let bump = |c: &mut Count, hit: bool| {
        c.of += 1;
        c.hits += u64::from(hit);
    };
    for s in &rec.steps {
        let inside = inside_99(error_xy(s), s.cov);
        bump(&mut m.confidently_wrong, confidently_wrong(s));
        if converged_step.is_some_and(|k| s.step >= k) {
            bump(&mut m.consistent_converged, inside);
        }
        if s.step > CONSISTENCY_AFTER_STEP {
            bump(&mut m.consistent_after, inside);
        }
        m.off_map_steps += u64::from(off_map(s, &rec.bounds));
    }
    m
}

/// Whether a run converged to the right pose in time: its converged step
/// is at most [`RIGHT_WITHIN_STEPS`] after the start, or after the
/// kidnapping for a kidnapped run (a run shorter than that: converged at
/// all).
pub fn converged_right(converged_step: Option<u32>, kidnap_step: Option<u32>) -> bool {
    let start = kidnap_step.map_or(0, |k| k.saturating_sub(1));
    converged_step.is_some_and(|k| k <= start.saturating_add(RIGHT_WITHIN_STEPS))
}

#[cfg(test)]
mod tests {
    use super::*;
    use firmware::model::Pose;

    fn step(step: u32, truth: (f32, f32), est: (f32, f32), cov: [f32; 6]) -> StepRecord {
        let pose = |(x, y): (f32, f32)| Pose { x, y, theta: 0.0 };
        StepRecord {
            step,
            t_s: 0.1 * f64::from(step),
            truth: pose(truth),
            odometry: pose(truth),
            estimate: pose(est),
            cov,
            n_eff: 100.0,
            detections: Vec::new(),
            position_error_m: (est.0 - truth.0).hypot(est.1 - truth.1),
            heading_error_rad: 0.0,
            stages: 0,
            resampled: false,
            answered: true,
            localised: true,
            drive_mode: None,
            goal: None,
            step_us: 1.0,
            step_cycles: 0,
        }
    }

    #[test]
    fn nees_uses_the_correlation_and_refuses_degenerate_covariances() {
        // Σ = [[2, 1], [1, 2]]: Σ⁻¹ = [[2, −1], [−1, 2]] / 3.
        let cov = [2.0, 1.0, 0.0, 2.0, 0.0, 0.0];
        assert!((nees_xy([1.0, 1.0], cov) - 2.0 / 3.0).abs() < 1e-12);
        assert!((nees_xy([1.0, -1.0], cov) - 2.0).abs() < 1e-12);
        // Perfectly correlated: no inverse.
        assert_eq!(
            nees_xy([0.1, 0.1], [1.0, 1.0, 0.0, 1.0, 0.0, 0.0]),
            f64::INFINITY
        );
        assert!(nees_xy([f64::NAN, 0.0], cov).is_nan());
        assert!(!inside_99([f64::NAN, 0.0], cov));
        // On the 99 % contour of a unit circle: radius √9.2103.
        let r = CHI2_2_99.sqrt();
        let unit = [1.0, 0.0, 0.0, 1.0, 0.0, 0.0];
        assert!(inside_99([0.999 * r, 0.0], unit));
        assert!(!inside_99([1.001 * r, 0.0], unit));
    }

    #[test]
    fn a_run_counts_confident_errors_consistency_and_the_map_edge() {
        let tight = [0.01, 0.0, 0.0, 0.01, 0.0, 0.0]; // σ ≈ 0.14 m
        let loose = [4.0, 0.0, 0.0, 4.0, 0.0, 0.0]; // σ ≈ 2.8 m
        let mut steps = Vec::new();
        // Steps 1–99: sure and 3 m off (confidently wrong, inconsistent).
        for k in 1..100 {
            steps.push(step(k, (0.0, 0.0), (3.0, 0.0), tight));
        }
        // Step 100: unsure and 3 m off: wrong but honest.
        steps.push(step(100, (0.0, 0.0), (3.0, 0.0), loose));
        // Steps 101–200: right; the last 10 with the truth off the map.
        for k in 101..=200 {
            let x = if k > 190 { 50.5 } else { 10.0 };
            steps.push(step(k, (x, 0.0), (x + 0.05, 0.0), tight));
        }
        let rec = RunRecord {
            mode: "random".into(),
            seed: 1,
            dt_s: 0.1,
            fov_half_rad: 1.0,
            bounds: Bounds::square(50.0),
            landmarks: Vec::new(),
            waypoints: Vec::new(),
            steps,
            snapshots: Vec::new(),
        };
        let m = of_run(&rec, Some(101));
        assert_eq!(m.confidently_wrong, Count { hits: 99, of: 200 });
        assert_eq!(m.consistent_converged, Count { hits: 100, of: 100 });
        assert_eq!(m.consistent_after, Count { hits: 100, of: 100 });
        assert_eq!(m.off_map_steps, 10);
        // From step 100 on, the honest step counts as consistent.
        let m = of_run(&rec, Some(100));
        assert_eq!(m.consistent_converged, Count { hits: 101, of: 101 });
        assert_eq!(of_run(&rec, None).consistent_converged, Count::default());
        assert!(Count::default().share().is_nan());
    }

    #[test]
    fn right_within_300_steps_of_the_start_or_the_kidnap() {
        assert!(converged_right(Some(300), None));
        assert!(!converged_right(Some(301), None));
        assert!(!converged_right(None, None));
        // Kidnapped before step 300: back within 300 steps of it.
        assert!(converged_right(Some(599), Some(300)));
        assert!(!converged_right(Some(600), Some(300)));
    }
}
