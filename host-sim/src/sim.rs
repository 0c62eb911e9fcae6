//! The software-in-the-loop run: the firmware's [`App`] linked in-process,
//! stepped against the simulated [`World`].
//!
//! Each step the world produces what the hardware would read (encoder
//! counts, detections), the app runs one control step on them, and the world
//! applies the app's motor set-points for `dt`. Everything is recorded in a
//! [`RunRecord`].

use crate::config::{Mode, SimConfig, MAX_PARTICLES, MAX_PLAN};
use crate::record::{ParticleSnapshot, RunRecord, StepRecord};
use crate::world::{stream_seed, SimEncoders, SimMotors, SimSensor, World};
use firmware::app::{App, AppConfig, InitMode};
use firmware::driver::{Plan, Progress};
use firmware::map::Bounds;
use firmware::math::wrap_angle;
use firmware::model::Pose;
use std::fmt;
use std::time::Instant;

/// Landmark capacity of the simulator's firmware build.
pub const LANDMARK_CAPACITY: usize = crate::config::MAX_LANDMARKS as usize;

const DRIVER_STREAM: u64 = 0x6472_7600;
const FILTER_STREAM: u64 = 0x7066_0000;

/// A run that could not be carried out.
#[derive(Debug)]
pub enum SimError {
    /// The configuration was refused (by the simulator or the firmware).
    Config(String),
    /// The firmware step failed.
    Step(String),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Config(s) => write!(f, "configuration refused: {s}"),
            SimError::Step(s) => write!(f, "firmware step failed: {s}"),
        }
    }
}

impl std::error::Error for SimError {}

/// Per-step hook for progress reporting.
pub type OnStep<'a> = &'a mut (dyn FnMut(u32, u32) + Send);

/// The firmware configuration a simulation runs with.
pub fn app_config(cfg: &SimConfig) -> AppConfig {
    AppConfig {
        robot: cfg.robot,
        filter: cfg.filter_config(),
        driver: cfg.driver,
        particles: cfg.particles,
        init: InitMode::Global,
        start_pose: Pose::new(cfg.start[0], cfg.start[1], cfg.start[2]),
        seed: stream_seed(cfg.seed, FILTER_STREAM),
        ..AppConfig::default()
    }
}

/// The driver plan of a simulation.
pub fn plan(cfg: &SimConfig) -> Result<Plan<MAX_PLAN>, SimError> {
    let p = match cfg.mode {
        Mode::Random => Plan::random(
            Bounds::square(cfg.map_half),
            0.1 * cfg.map_half,
            stream_seed(cfg.seed, DRIVER_STREAM),
        ),
        Mode::Chosen => {
            let pts: Vec<(f32, f32)> = cfg.waypoints.iter().map(|w| (w[0], w[1])).collect();
            Plan::waypoints(&pts)
        }
        Mode::Specific => Plan::commands(&cfg.segments()),
    };
    p.map_err(|e| SimError::Config(e.to_string()))
}

/// Runs a validated configuration to the end (on a thread with a stack large
/// enough for the biggest filter).
pub fn run(cfg: &SimConfig, on_step: OnStep<'_>) -> Result<RunRecord, SimError> {
    cfg.validate().map_err(|e| SimError::Config(e.0))?;
    std::thread::scope(|s| {
        std::thread::Builder::new()
            .name("sim".into())
            .stack_size(64 << 20)
            .spawn_scoped(s, || match cfg.particles {
                n if n <= 1024 => run_n::<1024>(cfg, on_step),
                n if n <= 16_384 => run_n::<16_384>(cfg, on_step),
                _ => run_n::<{ MAX_PARTICLES as usize }>(cfg, on_step),
            })
            .map_err(|e| SimError::Step(format!("cannot start the simulation thread: {e}")))?
            .join()
            .unwrap_or_else(|_| Err(SimError::Step("the simulation thread panicked".into())))
    })
}

fn snapshot<const N: usize>(
    app: &App<N, LANDMARK_CAPACITY, MAX_PLAN>,
    step: u32,
) -> ParticleSnapshot {
    let f = app.filter();
    ParticleSnapshot {
        step,
        x: f.xs().to_vec(),
        y: f.ys().to_vec(),
        theta: f.thetas().to_vec(),
        log_w: f.log_weights().to_vec(),
    }
}

fn run_n<const N: usize>(cfg: &SimConfig, on_step: OnStep<'_>) -> Result<RunRecord, SimError> {
    let mut world = World::new(cfg);
    let mut app: Box<App<N, LANDMARK_CAPACITY, MAX_PLAN>> = Box::new(
        App::new(app_config(cfg), world.bounds()).map_err(|e| SimError::Config(e.to_string()))?,
    );
    for lm in world.landmarks() {
        app.map_mut()
            .push(*lm)
            .map_err(|e| SimError::Config(format!("landmark {}: {e}", lm.id)))?;
    }
    app.set_plan(plan(cfg)?);
    app.reset().map_err(|e| SimError::Config(e.to_string()))?;

    let total = cfg.planned_steps();
    let mut rec = RunRecord {
        mode: cfg.mode.name().to_string(),
        seed: cfg.seed,
        dt_s: cfg.dt,
        fov_half_rad: (0.5 * cfg.fov_deg).to_radians(),
        bounds: world.bounds(),
        landmarks: world.landmarks().to_vec(),
        waypoints: match cfg.mode {
            Mode::Chosen => cfg.waypoints.iter().map(|w| (w[0], w[1])).collect(),
            _ => Vec::new(),
        },
        steps: Vec::with_capacity(total as usize),
        snapshots: vec![snapshot(&app, 0)],
    };
    let mut motors = SimMotors::default();
    let mut sensor = SimSensor::default();
    for k in 1..=total {
        if cfg.kidnap_at == Some(k) {
            world.kidnap();
        }
        let truth = world.truth();
        let mut encoders = SimEncoders(world.encoder_counts());
        let detections = world.sense(&mut sensor.0);
        let t0 = Instant::now();
        let out = app
            .step(cfg.dt, &mut encoders, &mut sensor, &mut motors)
            .map_err(|e| SimError::Step(format!("step {k}: {e:?}")))?;
        let step_us = t0.elapsed().as_secs_f64() * 1e6;
        world.apply(motors.0, cfg.dt);

        let goal = app.driver().goal();
        if cfg.mode == Mode::Random {
            if let Some(g) = goal {
                if rec.waypoints.last() != Some(&g) {
                    rec.waypoints.push(g);
                }
            }
        }
        let est = out.estimate;
        rec.steps.push(StepRecord {
            step: k,
            t_s: f64::from(k) * f64::from(cfg.dt),
            truth,
            odometry: out.odometry,
            estimate: est.pose,
            cov: est.cov,
            n_eff: out.update.n_eff,
            detections,
            position_error_m: est.pose.distance_to(&truth),
            heading_error_rad: wrap_angle(est.pose.theta - truth.theta),
            stages: out.update.stages,
            resampled: out.update.resampled,
            goal,
            step_us,
        });
        let done = out.progress == Progress::Done && cfg.mode != Mode::Random;
        if done || k == total || (cfg.snapshot_every > 0 && k % cfg.snapshot_every == 0) {
            rec.snapshots.push(snapshot(&app, k));
        }
        on_step(k, total);
        if done {
            break;
        }
    }
    Ok(rec)
}
