//! Stopping the motors when something goes wrong, and when to feed the
//! watchdog.
//!
//! A robot controller must not leave its motors running because the code
//! that steers them hung, failed or lost its inputs. [`Supervisor`] is the
//! board-independent part of that: the control loop tells it when a step
//! completed (or failed) and when the host link or the camera delivered a
//! frame, and it answers with a [`Verdict`]:
//!
//! - **Feed the independent watchdog only on a completed step.** A hang
//!   anywhere in the loop (or a step that keeps failing) stops the feeding,
//!   and the watchdog resets the MCU, whose reset state has the PWM off.
//! - **Stop the motors** on a failed step, and when the host link or the
//!   camera has been silent longer than its configured time (0 disables a
//!   check). They run again once the inputs return and a step completes.
//!
//! Time is passed in (milliseconds, wrapping `u32`), so the logic is tested
//! on the host; the board supplies the clock, the watchdog and the motors.
//!
//! # Examples
//!
//! ```
//! use robot_drivers::safety::{SafetyConfig, StopReason, Supervisor};
//!
//! let cfg = SafetyConfig { link_silence_ms: 0, camera_silence_ms: 1000 };
//! let mut s = Supervisor::new(cfg, 0);
//! s.camera_frame(50);
//! let v = s.step_done(100, true);
//! assert!(v.feed_watchdog && v.stop.is_none());
//! // No frame for more than a second: the motors stop, the loop lives.
//! let v = s.step_done(1100, true);
//! assert_eq!(v.stop, Some(StopReason::CameraSilent));
//! assert!(v.feed_watchdog);
//! // A failed step: stop, and no feed.
//! let v = s.step_done(1200, false);
//! assert_eq!((v.stop, v.feed_watchdog), (Some(StopReason::StepFailed), false));
//! ```

/// The silence limits, ms (0: not checked).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SafetyConfig {
    /// The host link may be silent this long.
    pub link_silence_ms: u32,
    /// The camera may be silent this long.
    pub camera_silence_ms: u32,
}

/// Why the motors must stop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum StopReason {
    /// The control step failed.
    StepFailed,
    /// No host-link frame for longer than `link_silence_ms`.
    LinkSilent,
    /// No camera frame for longer than `camera_silence_ms`.
    CameraSilent,
}

/// What the control loop must do after a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Verdict {
    /// Feed the watchdog (the step completed).
    pub feed_watchdog: bool,
    /// Stop the motors, and why; `None`: the step's set-points may drive.
    pub stop: Option<StopReason>,
}

/// The safety logic of a control loop (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Supervisor {
    config: SafetyConfig,
    last_link_ms: u32,
    last_camera_ms: u32,
}

impl Supervisor {
    /// A supervisor started at `now_ms`: the silences count from here.
    pub fn new(config: SafetyConfig, now_ms: u32) -> Self {
        Supervisor {
            config,
            last_link_ms: now_ms,
            last_camera_ms: now_ms,
        }
    }

    /// The limits.
    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// A valid host-link frame arrived.
    pub fn link_frame(&mut self, now_ms: u32) {
        self.last_link_ms = now_ms;
    }

    /// A valid camera frame arrived.
    pub fn camera_frame(&mut self, now_ms: u32) {
        self.last_camera_ms = now_ms;
    }

    /// Why the motors must stop now for silence, if they must.
    pub fn silence(&self, now_ms: u32) -> Option<StopReason> {
        let silent = |last: u32, limit: u32| limit > 0 && now_ms.wrapping_sub(last) > limit;
        if silent(self.last_link_ms, self.config.link_silence_ms) {
            Some(StopReason::LinkSilent)
        } else if silent(self.last_camera_ms, self.config.camera_silence_ms) {
            Some(StopReason::CameraSilent)
        } else {
            None
        }
    }

    /// A control step ended at `now_ms`, `completed` or failed: feed the
    /// watchdog only if it completed; stop the motors if it failed or an
    /// input has gone silent.
    pub fn step_done(&mut self, now_ms: u32, completed: bool) -> Verdict {
        if !completed {
            return Verdict {
                feed_watchdog: false,
                stop: Some(StopReason::StepFailed),
            };
        }
        Verdict {
            feed_watchdog: true,
            stop: self.silence(now_ms),
        }
    }
}
