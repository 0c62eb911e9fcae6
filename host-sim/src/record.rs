//! What a run records: per-step truth, odometry, estimate and detections,
//! and particle snapshots. The CSV/JSON writers and the figures read it.

use firmware::app::DriveMode;
use firmware::map::{Bounds, Class, Landmark};
use firmware::model::Pose;

/// One detection as the firmware received it, with the truth beside it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DetectionRecord {
    /// Measured bearing relative to the heading, radians.
    pub bearing_rad: f32,
    /// Reported class (may be confused).
    pub class: Class,
    /// Reported landmark id, if the sensor gives ids.
    pub landmark_id: Option<u16>,
    /// The noise-free bearing of the landmark that caused it (NaN for a
    /// spurious detection).
    pub true_bearing_rad: f32,
}

/// One control step.
#[derive(Clone, Debug, PartialEq)]
pub struct StepRecord {
    /// Step number, from 1.
    pub step: u32,
    /// Simulated time at the end of the step, seconds.
    pub t_s: f64,
    /// True pose (the world's) at the time of the step's readings.
    pub truth: Pose,
    /// Dead-reckoned pose (the firmware's odometry).
    pub odometry: Pose,
    /// The filter's estimate.
    pub estimate: Pose,
    /// Estimate covariance `[xx, xy, xθ, yy, yθ, θθ]`.
    pub cov: [f32; 6],
    /// Effective sample size after the update.
    pub n_eff: f32,
    /// The detections of the step.
    pub detections: Vec<DetectionRecord>,
    /// Distance between estimate and truth, metres.
    pub position_error_m: f32,
    /// Wrapped heading error (estimate − truth), radians.
    pub heading_error_rad: f32,
    /// Progressive-correction stages the update needed.
    pub stages: u8,
    /// Whether the filter resampled after the update.
    pub resampled: bool,
    /// Whether this step's output reached the host (else the estimate is
    /// the last one that did).
    pub answered: bool,
    /// Whether the filter considered itself localised (the step output's
    /// `FLAG_LOCALISED`).
    pub localised: bool,
    /// What the driving part of the step did (`None` before any answer or
    /// for an unknown code).
    pub drive_mode: Option<DriveMode>,
    /// The driver's current goal, if it has one.
    pub goal: Option<(f32, f32)>,
    /// Wall time the firmware step took on the host, microseconds.
    pub step_us: f64,
    /// The step's time as the target measured it (`StepOutput::step_cycles`:
    /// DWT cycles on a board, instructions in QEMU), 0 when unmeasured or
    /// unanswered. Not in `trace.csv`, which is equal across targets; in
    /// `summary.json`.
    pub step_cycles: u32,
}

/// The particle cloud at one moment.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleSnapshot {
    /// Step after which it was taken (0: after initialisation, before any
    /// step).
    pub step: u32,
    /// x, metres.
    pub x: Vec<f32>,
    /// y, metres.
    pub y: Vec<f32>,
    /// Heading, radians.
    pub theta: Vec<f32>,
    /// Log-weights (the largest is 0).
    pub log_w: Vec<f32>,
}

/// Everything a run produced, for the writers and the figures.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRecord {
    /// `random`, `chosen` or `specific`.
    pub mode: String,
    /// The run's seed.
    pub seed: u64,
    /// Control period, seconds.
    pub dt_s: f32,
    /// Sensor field-of-view half-angle, radians.
    pub fov_half_rad: f32,
    /// Map bounds.
    pub bounds: Bounds,
    /// The landmarks.
    pub landmarks: Vec<Landmark>,
    /// The waypoints the robot was given (chosen mode) or the goals it drew
    /// (random mode), in order; empty for command runs.
    pub waypoints: Vec<(f32, f32)>,
    /// One record per step.
    pub steps: Vec<StepRecord>,
    /// Particle snapshots in step order: the first after initialisation,
    /// the last after the final step, others every few steps between.
    pub snapshots: Vec<ParticleSnapshot>,
}
