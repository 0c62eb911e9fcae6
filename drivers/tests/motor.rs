//! DIR+PWM motors: duty mapping, saturation, dead-band and minimum duty,
//! direction pins, NaN, pin errors (with embedded-hal-mock).

use embedded_hal_mock::eh1::digital::{Mock as PinMock, State, Transaction as Pin};
use embedded_hal_mock::eh1::pwm::{Mock as PwmMock, Transaction as Pwm};
use embedded_hal_mock::eh1::MockError;
use firmware::hal::{Error as _, ErrorKind, Motors, WheelSpeeds};
use robot_drivers::motor::{
    Drive, DriveMotors, DutyMap, HBridge, MotorConfig, MotorConfigError, MotorError, PinFault,
    Wheel,
};

const MAX: u16 = 1000;

fn map(max_speed_mps: f32, deadband_mps: f32, min_duty: f32) -> DutyMap {
    DutyMap::new(MotorConfig {
        max_speed_mps,
        deadband_mps,
        min_duty,
    })
    .expect("valid config")
}

fn io_error() -> MockError {
    MockError::Io(std::io::ErrorKind::Other)
}

/// A bridge whose mocks expect `pwm` after the initial max-duty read, and
/// `dir`.
fn bridge(pwm: &[Pwm], dir: &[Pin], inverted: bool) -> HBridge<PwmMock, PinMock> {
    let mut p = vec![Pwm::max_duty_cycle(MAX)];
    p.extend_from_slice(pwm);
    HBridge::new(PwmMock::new(&p), PinMock::new(dir), inverted)
}

fn done(motors: DriveMotors<PwmMock, PinMock, PwmMock, PinMock>) {
    let (l, r) = motors.release();
    for b in [l, r] {
        let (mut p, mut d) = b.release();
        p.done();
        d.done();
    }
}

fn speeds(left_mps: f32, right_mps: f32) -> WheelSpeeds {
    WheelSpeeds {
        left_mps,
        right_mps,
    }
}

#[test]
fn duty_map_is_linear_up_to_full_and_saturates() {
    let m = map(2.0, 0.0, 0.0);
    assert_eq!(m.drive(0.0), Drive::Stop);
    assert_eq!(m.drive(-0.0), Drive::Stop);
    assert_eq!(m.drive(0.5), Drive::Forward(0.25));
    assert_eq!(m.drive(-1.0), Drive::Reverse(0.5));
    assert_eq!(m.drive(2.0), Drive::Forward(1.0));
    assert_eq!(m.drive(2.5), Drive::Forward(1.0));
    assert_eq!(m.drive(-1e9), Drive::Reverse(1.0));
    assert_eq!(m.drive(f32::INFINITY), Drive::Forward(1.0));
    assert_eq!(m.drive(f32::NEG_INFINITY), Drive::Reverse(1.0));
    assert_eq!(m.drive(f32::NAN), Drive::Stop);
    assert_eq!(m.drive(-f32::NAN), Drive::Stop);
}

#[test]
fn dead_band_and_minimum_duty() {
    let m = map(2.0, 0.05, 0.2);
    assert_eq!(m.drive(0.05), Drive::Stop);
    assert_eq!(m.drive(-0.049), Drive::Stop);
    // Just outside the dead-band: at least the minimum duty.
    let Drive::Forward(d) = m.drive(0.051) else {
        panic!("forward expected")
    };
    assert!((d - (0.2 + 0.8 * 0.0255)).abs() < 1e-6, "{d}");
    // Half speed: 0.2 + 0.8 * 0.5.
    assert_eq!(m.drive(-1.0), Drive::Reverse(0.6));
    assert_eq!(m.drive(3.0), Drive::Forward(1.0));
    // Minimum duty alone (no dead-band): any nonzero set-point moves.
    let m = map(1.0, 0.0, 0.3);
    let Drive::Reverse(d) = m.drive(-1e-6) else {
        panic!("reverse expected")
    };
    assert!((d - 0.3).abs() < 1e-5);
}

#[test]
fn config_is_checked() {
    let bad = |max, dead, min| {
        DutyMap::new(MotorConfig {
            max_speed_mps: max,
            deadband_mps: dead,
            min_duty: min,
        })
    };
    assert_eq!(bad(0.0, 0.0, 0.0), Err(MotorConfigError::MaxSpeed));
    assert_eq!(bad(f32::NAN, 0.0, 0.0), Err(MotorConfigError::MaxSpeed));
    assert_eq!(
        bad(f32::INFINITY, 0.0, 0.0),
        Err(MotorConfigError::MaxSpeed)
    );
    assert_eq!(bad(1.0, -0.1, 0.0), Err(MotorConfigError::Deadband));
    assert_eq!(bad(1.0, 1.0, 0.0), Err(MotorConfigError::Deadband));
    assert_eq!(bad(1.0, f32::NAN, 0.0), Err(MotorConfigError::Deadband));
    assert_eq!(bad(1.0, 0.0, 1.0), Err(MotorConfigError::MinDuty));
    assert_eq!(bad(1.0, 0.0, -0.01), Err(MotorConfigError::MinDuty));
    assert!(bad(1.0, 0.1, 0.99).is_ok());
    assert!(DutyMap::new(MotorConfig::default()).is_ok());
}

#[test]
fn duty_counts_round_and_clamp() {
    let b = bridge(&[], &[], false);
    assert_eq!(b.max_duty(), MAX);
    assert_eq!(b.duty_counts(0.0), 0);
    assert_eq!(b.duty_counts(0.0004), 0);
    assert_eq!(b.duty_counts(0.0005), 1);
    assert_eq!(b.duty_counts(0.3333), 333);
    assert_eq!(b.duty_counts(0.9996), 1000);
    assert_eq!(b.duty_counts(1.0), 1000);
    assert_eq!(b.duty_counts(7.0), 1000);
    assert_eq!(b.duty_counts(-1.0), 0);
    assert_eq!(b.duty_counts(f32::NAN), 0);
    let (mut p, mut d) = b.release();
    p.done();
    d.done();
}

#[test]
fn forward_reverse_and_direction_pins() {
    let left = bridge(
        &[Pwm::set_duty_cycle(250), Pwm::set_duty_cycle(500)],
        &[Pin::set(State::High), Pin::set(State::Low)],
        false,
    );
    let right = bridge(
        &[Pwm::set_duty_cycle(250), Pwm::set_duty_cycle(1000)],
        &[Pin::set(State::High), Pin::set(State::High)],
        false,
    );
    let mut motors = DriveMotors::new(map(2.0, 0.0, 0.0), left, right);
    motors.set_wheel_speeds(speeds(0.5, 0.5)).unwrap();
    assert_eq!(motors.signed_duties(), (250, 250));
    motors.set_wheel_speeds(speeds(-1.0, 4.0)).unwrap();
    assert_eq!(motors.signed_duties(), (-500, 1000));
    done(motors);
}

#[test]
fn inverted_bridge_swaps_the_direction_pin_only() {
    let left = bridge(
        &[Pwm::set_duty_cycle(750), Pwm::set_duty_cycle(0)],
        &[Pin::set(State::High)],
        false,
    );
    // Mirrored right motor: forward is DIR low, backward DIR high.
    let right = bridge(
        &[Pwm::set_duty_cycle(750), Pwm::set_duty_cycle(100)],
        &[Pin::set(State::Low), Pin::set(State::High)],
        true,
    );
    let mut motors = DriveMotors::new(map(1.0, 0.0, 0.0), left, right);
    motors.set_wheel_speeds(speeds(0.75, 0.75)).unwrap();
    assert_eq!(motors.signed_duties(), (750, 750));
    // Left stops (duty 0, no DIR write), right backward.
    motors.set_wheel_speeds(speeds(0.0, -0.1)).unwrap();
    assert_eq!(motors.signed_duties(), (0, -100));
    done(motors);
}

#[test]
fn nan_and_dead_band_stop_without_touching_direction() {
    let left = bridge(
        &[
            Pwm::set_duty_cycle(600),
            Pwm::set_duty_cycle(0),
            Pwm::set_duty_cycle(0),
        ],
        &[Pin::set(State::Low)],
        false,
    );
    let right = bridge(
        &[
            Pwm::set_duty_cycle(0),
            Pwm::set_duty_cycle(0),
            Pwm::set_duty_cycle(0),
        ],
        &[],
        false,
    );
    let mut motors = DriveMotors::new(map(1.0, 0.02, 0.2), left, right);
    motors.set_wheel_speeds(speeds(-0.5, 0.01)).unwrap();
    assert_eq!(motors.signed_duties(), (-600, 0));
    motors.set_wheel_speeds(speeds(f32::NAN, f32::NAN)).unwrap();
    assert_eq!(motors.signed_duties(), (0, 0));
    motors.stop().unwrap();
    done(motors);
}

#[test]
fn direction_pin_error_stops_that_wheel_and_reports_it() {
    let left = bridge(
        &[Pwm::set_duty_cycle(0)],
        &[Pin::set(State::High).with_error(io_error())],
        false,
    );
    let right = bridge(&[Pwm::set_duty_cycle(500)], &[Pin::set(State::High)], false);
    let mut motors = DriveMotors::new(map(1.0, 0.0, 0.0), left, right);
    let e = motors.set_wheel_speeds(speeds(0.5, 0.5)).unwrap_err();
    assert_eq!(
        e,
        MotorError {
            wheel: Wheel::Left,
            fault: PinFault::Direction(embedded_hal::digital::ErrorKind::Other),
        }
    );
    assert_eq!(e.kind(), ErrorKind::Other);
    // The right wheel was still set.
    assert_eq!(motors.signed_duties(), (0, 500));
    done(motors);
}

#[test]
fn pwm_error_is_reported_for_its_wheel() {
    let left = bridge(&[Pwm::set_duty_cycle(500)], &[Pin::set(State::High)], false);
    let right = bridge(
        &[Pwm::set_duty_cycle(500).with_error(io_error())],
        &[Pin::set(State::High)],
        false,
    );
    let mut motors = DriveMotors::new(map(1.0, 0.0, 0.0), left, right);
    let e = motors.set_wheel_speeds(speeds(0.5, 0.5)).unwrap_err();
    assert_eq!(e.wheel, Wheel::Right);
    assert!(matches!(e.fault, PinFault::Pwm(_)));
    assert_eq!(e.kind(), ErrorKind::Other);
    done(motors);
}

#[test]
fn app_step_drives_the_real_motor_driver() {
    // The core's step sets the motors through the driver: with no plan the
    // set-point is zero, so both duties go to 0.
    use core::convert::Infallible;
    use firmware::app::{App, AppConfig};
    use firmware::hal::{BearingSensor, Detections, EncoderCounts, ErrorType, WheelEncoders};
    use firmware::map::{Bounds, Class, Landmark};
    struct Still;
    impl ErrorType for Still {
        type Error = Infallible;
    }
    impl WheelEncoders for Still {
        fn read_counts(&mut self) -> Result<EncoderCounts, Infallible> {
            Ok(EncoderCounts::default())
        }
    }
    impl BearingSensor for Still {
        fn read_detections(&mut self, out: &mut Detections) -> Result<(), Infallible> {
            out.clear();
            Ok(())
        }
    }
    let cfg = AppConfig {
        particles: 50,
        ..AppConfig::default()
    };
    let mut app: App<50, 4, 4> = App::new(cfg, Bounds::square(5.0)).unwrap();
    app.map_mut()
        .push(Landmark::new(0, 1.0, 1.0, Class::Red))
        .unwrap();
    app.reset().unwrap();
    let left = bridge(&[Pwm::set_duty_cycle(0)], &[], false);
    let right = bridge(&[Pwm::set_duty_cycle(0)], &[], true);
    let mut motors = DriveMotors::new(map(1.5, 0.0, 0.0), left, right);
    let out = app.step(0.1, &mut Still, &mut Still, &mut motors).unwrap();
    assert_eq!(out.wheels, WheelSpeeds::STOP);
    done(motors);
}
