//! Standalone mode: the real encoders, camera and motors, the map and plan
//! of [`crate::mission`], one `App::step` per TIM5 period.
//!
//! Each step logs at info: the step number, the estimate (x, y, θ), its
//! position and heading σ, N_eff, the detections used, the wheel
//! set-points and the step's duration. Camera errors other than "no new
//! frame" are logged at warn with the parser's counters (the core itself
//! warns on every sensor error).
//!
//! The wheels run closed loop: the step's set-points are the targets of
//! the 100 Hz wheel-speed loop in TIM5's interrupt ([`crate::wheels`]).
//! Safety ([`robot_drivers::safety::Supervisor`], limits from
//! `robot.toml`): the independent watchdog is fed only after a step that
//! completed; a failed step stops the motors; a camera silent for longer
//! than `camera_silence_ms` holds them stopped (the filter keeps running)
//! until frames return.

use crate::board::Board;
use crate::mission;
use crate::robot;
use crate::tick;
use crate::wheels::{self, SharedEncoders, SharedMotors};
use firmware::app::App;
use firmware::driver::{Plan, Progress};
use firmware::hal::ErrorKind;
use robot_drivers::safety::Supervisor;
use stm32f4xx_hal::prelude::*;

type MissionApp = App<{ robot::PARTICLES }, { robot::LANDMARKS_CAP }, { robot::PLAN_CAP }>;

/// Why the mission could not start (the constants in `mission.rs`).
#[derive(Clone, Copy, Debug, defmt::Format)]
enum MissionError {
    /// The app was set up twice.
    Taken,
    /// The configuration, map or reset was refused.
    Config(firmware::app::ConfigError),
    /// The plan was refused.
    Plan(firmware::driver::DriverError),
    /// robot.toml's wheel-speed loop was refused.
    SpeedLoop(robot_drivers::speed::SpeedConfigError),
}

/// The app in a static (it is ~22 KiB: in `.bss`, counted by the linker,
/// not on the stack), set up from `mission.rs` by the core's one set-up
/// ([`App::set_up`]).
fn setup() -> Result<&'static mut MissionApp, MissionError> {
    let app = cortex_m::singleton!(: MissionApp = MissionApp::unconfigured(mission::BOUNDS))
        .ok_or(MissionError::Taken)?;
    let plan = Plan::waypoints(&mission::WAYPOINTS).map_err(MissionError::Plan)?;
    app.set_up(
        mission::config(),
        mission::BOUNDS,
        &mission::LANDMARKS,
        plan,
    )
    .map_err(MissionError::Config)?;
    Ok(app)
}

/// Runs the mission forever.
pub fn run(board: Board) -> ! {
    let Board {
        encoders,
        mut motors,
        mut camera,
        mut led,
        mut watchdog,
        ..
    } = board;
    let speed = match robot::speed_loop() {
        Ok(s) => s,
        Err(e) => {
            let _ = motors.stop();
            crate::halt(defmt::intern!("speed loop"), MissionError::SpeedLoop(e))
        }
    };
    wheels::start(encoders, motors, speed);
    let (mut encoders, mut motors) = (SharedEncoders, SharedMotors { hold: false });
    let app = match setup() {
        Ok(app) => app,
        Err(e) => {
            wheels::stop();
            crate::halt(defmt::intern!("mission setup failed"), e)
        }
    };
    watchdog.start(robot::WATCHDOG_MS.millis());
    let mut supervisor = Supervisor::new(robot::SAFETY, tick::now_ms());
    let mut stopped = None;
    defmt::info!(
        "standalone: {} particles (capacity {}), {} landmarks, {} waypoints, {} Hz",
        mission::ACTIVE_PARTICLES,
        robot::PARTICLES,
        mission::LANDMARKS.len(),
        mission::WAYPOINTS.len(),
        tick::CONTROL_HZ
    );

    let mut last = tick::now();
    let mut done_logged = false;
    loop {
        let now = tick::wait_for_tick(last);
        let periods = now.wrapping_sub(last);
        last = now;
        if periods > 1 {
            defmt::warn!("control loop overran by {} periods", periods - 1);
        }
        let dt = periods as f32 * tick::PERIOD_S;
        let t0 = tick::cycles();
        motors.hold = supervisor.silence(tick::now_ms()).is_some();
        let result = app.step(dt, &mut encoders, &mut camera, &mut motors);
        let us = tick::cycles().wrapping_sub(t0) / tick::CYCLES_PER_US;
        let now_ms = tick::now_ms();
        if matches!(&result, Ok(o) if o.sensor_error.is_none()) {
            supervisor.camera_frame(now_ms);
        }
        let verdict = supervisor.step_done(now_ms, result.is_ok());
        if let Some(why) = verdict.stop {
            motors.stop();
            if stopped != Some(why) {
                defmt::warn!("motors stopped: {}", why);
            }
        } else if stopped.is_some() {
            defmt::info!("motors released");
        }
        stopped = verdict.stop;
        if verdict.feed_watchdog {
            watchdog.feed();
        }
        led.toggle();
        match result {
            Ok(o) => {
                let e = &o.estimate;
                let (meas, duty) = wheels::status().unwrap_or_default();
                defmt::info!(
                    "step {}: x={} y={} th={} sxy={} sth={} n_eff={} used={} wheels=({}, {}) meas=({}, {}) duty=({}, {}) {}us",
                    o.step,
                    e.pose.x,
                    e.pose.y,
                    e.pose.theta,
                    e.position_sigma(),
                    e.heading_sigma(),
                    o.update.n_eff,
                    o.update.used,
                    o.wheels.left_mps,
                    o.wheels.right_mps,
                    meas.left_mps,
                    meas.right_mps,
                    duty.left,
                    duty.right,
                    us
                );
                if let Some(kind) = o.sensor_error {
                    if kind != ErrorKind::NotReady {
                        defmt::warn!("camera {}: parser {}", kind, camera.stats());
                    }
                }
                if o.progress == Progress::Done && !done_logged {
                    defmt::info!("plan done at step {}", o.step);
                    done_logged = true;
                }
            }
            Err(e) => {
                defmt::warn!("step failed: {}; motors stopped", e);
            }
        }
    }
}
