//! One run of a scenario for one seed, against its own bound.

use super::metrics::{self, StepMetrics};
use super::scenarios::{scenario_config, Scenario};
use super::{EvalArgs, EvalError};
use crate::output::{Summary, CONVERGED_M};
use crate::pcrb;
use crate::sim;

/// What one run gave.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    /// Scenario name.
    pub scenario: &'static str,
    /// Run seed.
    pub seed: u64,
    /// Steps run.
    pub steps: u32,
    /// First step from which the position error stays below 1 m.
    pub converged_step: Option<u32>,
    /// Position RMSE from the converged step on, metres.
    pub position_rmse_m: Option<f64>,
    /// Heading RMSE from the converged step on, degrees.
    pub heading_rmse_deg: Option<f64>,
    /// The bound's position RMS over the same steps, metres.
    pub pcrb_position_m: Option<f64>,
    /// The bound's heading RMS over the same steps, degrees.
    pub pcrb_heading_deg: Option<f64>,
    /// Errors against the bound over the fixed window (step 100 to the end,
    /// or from 100 steps after a kidnapping), converged or not.
    pub against: pcrb::Against,
    /// Position error at the last step, metres.
    pub final_position_error_m: f64,
    /// Heading error at the last step, degrees.
    pub final_heading_error_deg: f64,
    /// The bound's position part at the last step, metres.
    pub final_pcrb_position_m: f64,
    /// The step the robot was kidnapped before, if it was.
    pub kidnap_step: Option<u32>,
    /// Steps from the kidnapping to the first step from which the position
    /// error stays below 1 m (none: not back by the end).
    pub recovery_steps: Option<u32>,
    /// Mean detections per step.
    pub mean_detections: f64,
    /// Mean wall time of a firmware step, microseconds.
    pub mean_step_us: f64,
    /// Steps whose update needed progressive correction.
    pub tempered_steps: u32,
    /// Steps that resampled.
    pub resampled_steps: u32,
    /// Confidently-wrong, consistent and off-map steps
    /// ([`metrics`]).
    pub metrics: StepMetrics,
    /// Position error of every step, metres (for the figures).
    pub position_error_m: Vec<f32>,
    /// The bound's position part at every step, metres (for the figures).
    pub pcrb_position_series_m: Vec<f32>,
}

impl RunResult {
    /// Position RMSE over the bound (none if the run did not converge).
    pub fn position_ratio(&self) -> Option<f64> {
        Some(self.position_rmse_m? / self.pcrb_position_m?)
    }

    /// Heading RMSE over the bound (none if the run did not converge).
    pub fn heading_ratio(&self) -> Option<f64> {
        Some(self.heading_rmse_deg? / self.pcrb_heading_deg?)
    }

    /// Whether the run converged to the right pose within
    /// [`RIGHT_WITHIN_STEPS`](metrics::RIGHT_WITHIN_STEPS) of its start (or
    /// its kidnapping).
    pub fn converged_right(&self) -> bool {
        metrics::converged_right(self.converged_step, self.kidnap_step)
    }
}

/// Runs one scenario for one seed.
pub fn run_one(args: &EvalArgs, sc: &'static Scenario, seed: u64) -> Result<RunResult, EvalError> {
    let cfg = scenario_config(args, sc, seed);
    let rec = match args.arith {
        sim::Arith::Float => sim::run(&cfg, &mut |_, _| {}),
        arith => sim::run_with(
            &cfg,
            &sim::RunOptions {
                target: sim::Target::Direct,
                faults: None,
                arith,
            },
            &mut |_, _| {},
        )
        .map(|o| o.record),
    }
    .map_err(|error| EvalError::Run {
        scenario: sc.name,
        seed,
        error,
    })?;
    let summary = Summary::of(&rec, &cfg, true);
    let bound = pcrb::of_run(&rec, &cfg);
    let errors: Vec<f32> = rec.steps.iter().map(|s| s.position_error_m).collect();
    let from = summary
        .converged_step
        .and_then(|k| rec.steps.iter().position(|s| s.step == k));
    let rms = |v: &mut dyn Iterator<Item = f64>| {
        let (n, sum) = v.fold((0usize, 0.0), |(n, s), x| (n + 1, s + x * x));
        (sum / n.max(1) as f64).sqrt()
    };
    let pcrb_position_m = from.map(|i| rms(&mut bound[i..].iter().map(|b| b.position_m())));
    let pcrb_heading_deg =
        from.map(|i| rms(&mut bound[i..].iter().map(|b| b.heading_rad())).to_degrees());
    let kidnap_step = cfg.kidnap_at;
    let recovery_steps = kidnap_step.and_then(|k| {
        let steps: Vec<u32> = rec.steps.iter().map(|s| s.step).collect();
        recovery(&steps, &errors, k)
    });
    Ok(RunResult {
        scenario: sc.name,
        seed,
        steps: summary.steps,
        converged_step: summary.converged_step,
        position_rmse_m: summary.position_rmse_m,
        heading_rmse_deg: summary.heading_rmse_deg,
        pcrb_position_m,
        pcrb_heading_deg,
        against: pcrb::Against::of(&rec, &bound, pcrb::Against::from_step(cfg.kidnap_at)),
        final_position_error_m: summary.final_position_error_m,
        final_heading_error_deg: summary.final_heading_error_deg,
        final_pcrb_position_m: bound.last().map_or(f64::NAN, |b| b.position_m()),
        kidnap_step,
        recovery_steps,
        mean_detections: summary.mean_detections,
        mean_step_us: summary.mean_step_us,
        tempered_steps: summary.tempered_steps,
        resampled_steps: summary.resampled_steps,
        metrics: metrics::of_run(&rec, summary.converged_step),
        pcrb_position_series_m: bound.iter().map(|b| b.position_m() as f32).collect(),
        position_error_m: errors,
    })
}

/// Steps from the kidnapping before step `kidnap` to the first step at or
/// after it from which `errors` stay below [`CONVERGED_M`] to the end; none
/// if the last step is not below it.
pub fn recovery(steps: &[u32], errors: &[f32], kidnap: u32) -> Option<u32> {
    let start = steps.iter().position(|&s| s >= kidnap)?;
    let tail = &errors[start..];
    let first_good = match tail.iter().rposition(|e| e.is_nan() || *e >= CONVERGED_M) {
        None => 0,
        Some(i) if i + 1 < tail.len() => i + 1,
        Some(_) => return None,
    };
    Some(steps[start + first_good] - kidnap)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovery_is_the_first_step_staying_under_a_metre() {
        let steps: Vec<u32> = (1..=10).collect();
        let e = [0.1, 0.1, 30.0, 20.0, 0.5, 2.0, 0.9, 0.8, 0.7, 0.6];
        assert_eq!(recovery(&steps, &e, 3), Some(4));
        let bad = [0.1, 0.1, 30.0, 20.0, 0.5, 2.0, 0.9, 0.8, 0.7, 1.6];
        assert_eq!(recovery(&steps, &bad, 3), None);
        let never_lost = [0.1; 10];
        assert_eq!(recovery(&steps, &never_lost, 3), Some(0));
    }
}
