//! The one path from wire input to the [`App`]: a [`StepInput`] played
//! through the replay devices into [`App::step`], and its result as the
//! [`StepOutput`] the host reads. The HIL node and `host-sim --target
//! direct` both call [`step_app`], so the two cannot drift apart.
//!
//! # Examples
//!
//! ```
//! use firmware::app::{App, AppConfig};
//! use firmware::driver::Plan;
//! use firmware::hil::step_app;
//! use firmware::map::{Bounds, Class, Landmark};
//! use hil_protocol::{StepInput, StepOutput};
//!
//! let mut app: App<100, 4, 4> = App::unconfigured(Bounds::square(10.0));
//! let config = AppConfig { particles: 100, ..AppConfig::default() };
//! let map = [Landmark::new(0, 1.0, 1.0, Class::Red)];
//! app.set_up(config, Bounds::square(10.0), &map, Plan::Idle).unwrap();
//! let input = StepInput {
//!     seq: 1,
//!     dt_s: 0.1,
//!     left_ticks: 0,
//!     right_ticks: 0,
//!     sensor_error: None,
//!     detections: Default::default(),
//! };
//! let out = step_app(&mut app, &input, input.dt_s, 0).unwrap();
//! assert_eq!(out.seq, 1);
//! assert!(out.has(StepOutput::FLAG_PLAN_DONE)); // an idle plan is done
//! ```

use super::replay::{ReplayEncoders, ReplayMotors, ReplaySensor};
use super::wire::wire_output;
use crate::app::{App, StepError};
use crate::hal::{EncoderCounts, ErrorKind, WheelSpeeds};
use hil_protocol::{StepInput, StepOutput};

/// Runs one control step of `dt_s` seconds on `input`'s readings (the
/// caller decides `dt_s`: the HIL node stretches it over lost steps) and
/// returns the step's wire output, `dropped_frames` reported in it.
/// Detections the app could not read count as rejected.
pub fn step_app<const N: usize, const L: usize, const W: usize, A: crate::filter::Arith>(
    app: &mut App<N, L, W, A>,
    input: &StepInput,
    dt_s: f32,
    dropped_frames: u32,
) -> Result<StepOutput, StepError<ErrorKind, ErrorKind>> {
    let mut encoders = ReplayEncoders(EncoderCounts {
        left: input.left_ticks,
        right: input.right_ticks,
    });
    let mut sensor = ReplaySensor::new(&input.detections, input.sensor_error);
    let mut motors = ReplayMotors(WheelSpeeds::STOP);
    let mut o = app.step(dt_s, &mut encoders, &mut sensor, &mut motors)?;
    o.update.rejected = o.update.rejected.saturating_add(sensor.unreadable());
    Ok(wire_output(input.seq, &o, dropped_frames))
}
