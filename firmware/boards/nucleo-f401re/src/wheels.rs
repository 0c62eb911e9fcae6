//! The wheel-speed loop in the timer interrupt, and the core's encoders and
//! motors as views of it.
//!
//! TIM5 interrupts at `robot.toml`'s `speed_control.rate_hz` (100 Hz); each
//! interrupt ([`on_tick`]) runs one period of
//! [`robot_drivers::speed::SpeedLoop`]: it reads the encoder timers, sets
//! both duties, and publishes the cumulative counts. The 10 Hz control step
//! in the main loop talks to it only through [`SharedEncoders`] (the
//! counts the interrupt published) and [`SharedMotors`] (the set-points
//! become the loop's targets), so the core's `App::step` is unchanged and
//! the loop runs at its fixed rate whatever the step costs.
//!
//! A motor-pin error in the interrupt stops both motors (best effort),
//! clears the targets and latches a fault that the next
//! [`SharedMotors::set_wheel_speeds`] returns, so the step fails and the
//! main loop's error path runs.

use crate::board::{Encoders, Motors};
use core::cell::RefCell;
use core::convert::Infallible;
use critical_section::Mutex;
use firmware::hal::{self, EncoderCounts, ErrorType};
#[cfg(not(feature = "hil-link"))]
use firmware::hal::{ErrorKind, Motors as _, WheelSpeeds};
use robot_drivers::motor::MotorError;
use robot_drivers::speed::{DutyMotors, SpeedLoop};

/// What the interrupt owns.
struct Wheels {
    encoders: Encoders,
    motors: Motors,
    speed: SpeedLoop,
    counts: EncoderCounts,
    fault: Option<MotorError>,
}

static WHEELS: Mutex<RefCell<Option<Wheels>>> = Mutex::new(RefCell::new(None));

/// Hands the encoders and motors to the interrupt (motors stopped).
pub fn start(encoders: Encoders, mut motors: Motors, speed: SpeedLoop) {
    let _ = motors.stop();
    critical_section::with(|cs| {
        WHEELS.borrow(cs).replace(Some(Wheels {
            encoders,
            motors,
            speed,
            counts: EncoderCounts::default(),
            fault: None,
        }))
    });
}

/// One period of the speed loop (called by the TIM5 interrupt).
pub fn on_tick() {
    critical_section::with(|cs| {
        let mut w = WHEELS.borrow_ref_mut(cs);
        let Some(w) = w.as_mut() else {
            return;
        };
        let Ok(counts) = hal::WheelEncoders::read_counts(&mut w.encoders);
        w.counts = counts;
        if w.fault.is_some() {
            let _ = w.motors.stop();
            return;
        }
        let duties = w.speed.update(counts);
        if let Err(e) = w.motors.set_duties(duties) {
            w.fault = Some(e);
            w.speed.reset();
            let _ = w.motors.stop();
        }
    });
}

/// Stops both motors now and clears the targets (any error path).
pub fn stop() {
    critical_section::with(|cs| {
        if let Some(w) = WHEELS.borrow_ref_mut(cs).as_mut() {
            w.speed.reset();
            let _ = w.motors.stop();
        }
    });
}

/// The measured wheel speeds and the duties of the last period.
#[cfg(not(feature = "hil-link"))]
pub fn status() -> Option<(WheelSpeeds, robot_drivers::speed::Duties)> {
    critical_section::with(|cs| {
        WHEELS
            .borrow_ref(cs)
            .as_ref()
            .map(|w| (w.speed.measured(), w.speed.duties()))
    })
}

/// The core's encoders: the counts the interrupt read last.
pub struct SharedEncoders;

impl ErrorType for SharedEncoders {
    type Error = Infallible;
}

impl hal::WheelEncoders for SharedEncoders {
    fn read_counts(&mut self) -> Result<EncoderCounts, Infallible> {
        Ok(critical_section::with(|cs| {
            WHEELS
                .borrow_ref(cs)
                .as_ref()
                .map_or(EncoderCounts::default(), |w| w.counts)
        }))
    }
}

/// The core's motors: set-points to the loop's targets.
#[cfg(not(feature = "hil-link"))]
pub struct SharedMotors {
    /// While set, every set-point is taken as a stop (an input has gone
    /// silent: the step still runs the filter, the wheels stay still).
    pub hold: bool,
}

/// The motors failed in the interrupt (latched until reset).
#[cfg(not(feature = "hil-link"))]
#[derive(Clone, Copy, Debug, defmt::Format)]
pub struct WheelFault(pub robot_drivers::motor::Wheel);

#[cfg(not(feature = "hil-link"))]
impl hal::Error for WheelFault {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}

#[cfg(not(feature = "hil-link"))]
impl ErrorType for SharedMotors {
    type Error = WheelFault;
}

#[cfg(not(feature = "hil-link"))]
impl hal::Motors for SharedMotors {
    fn set_wheel_speeds(&mut self, speeds: WheelSpeeds) -> Result<(), WheelFault> {
        critical_section::with(|cs| {
            let mut w = WHEELS.borrow_ref_mut(cs);
            let Some(w) = w.as_mut() else {
                return Ok(());
            };
            if let Some(e) = w.fault {
                return Err(WheelFault(e.wheel));
            }
            w.speed
                .set_targets(if self.hold { WheelSpeeds::STOP } else { speeds });
            Ok(())
        })
    }
}

#[cfg(not(feature = "hil-link"))]
impl SharedMotors {
    /// Stop set-points (as the core would send), ignoring a latched fault.
    pub fn stop(&mut self) {
        let _ = self.set_wheel_speeds(WheelSpeeds::STOP);
        stop();
    }
}
