//! The wheel-speed PI: feed-forward, saturation, anti-windup, stops, the
//! speed measurement across the `i32` wrap, and the hardware loop's error
//! paths. (Step responses against a motor with inertia, dead band and a
//! load step are in host-sim: `host-sim/src/world/motor.rs`.)

use core::convert::Infallible;
use firmware::hal::{self, EncoderCounts, ErrorKind, ErrorType, WheelEncoders, WheelSpeeds};
use robot_drivers::speed::{
    Duties, DutyMotors, SpeedConfigError, SpeedGains, SpeedLoop, SpeedLoopConfig, SpeedLoopError,
    WheelPi,
};

const GAINS: SpeedGains = SpeedGains {
    kp: 0.4,
    ki: 4.0,
    ff_slope: 1.5,
    ff_offset: 0.08,
    max_duty: 1.0,
};

fn config() -> SpeedLoopConfig {
    SpeedLoopConfig {
        rate_hz: 100.0,
        metres_per_tick: 1e-4,
        gains: GAINS,
        stop_below_mps: 0.005,
        speed_filter: 1.0,
        reference_time_constant_s: 0.0,
    }
}

#[test]
fn feed_forward_is_the_measured_line_with_the_sign_of_the_set_point() {
    let pi = WheelPi::new(GAINS, 0.005);
    assert!((pi.feed_forward(0.4) - (0.08 + 0.6)).abs() < 1e-6);
    assert!((pi.feed_forward(-0.4) + (0.08 + 0.6)).abs() < 1e-6);
    assert_eq!(pi.feed_forward(0.004), 0.0);
    assert_eq!(pi.feed_forward(f32::NAN), 0.0);
    assert_eq!(pi.feed_forward(5.0), 1.0); // saturated
}

#[test]
fn at_the_set_point_the_output_is_the_feed_forward() {
    let mut pi = WheelPi::new(GAINS, 0.005);
    let u = pi.update(0.3, 0.3, 0.01);
    assert!((u - pi.feed_forward(0.3)).abs() < 1e-6);
    assert_eq!(pi.integral(), 0.0);
}

#[test]
fn the_integral_removes_a_constant_error() {
    let mut pi = WheelPi::new(GAINS, 0.005);
    // Measured 0.05 m/s short for 0.5 s: the integral grows by ki·e·t.
    for _ in 0..50 {
        pi.update(0.3, 0.25, 0.01);
    }
    assert!(
        (pi.integral() - 4.0 * 0.05 * 0.5).abs() < 1e-4,
        "{}",
        pi.integral()
    );
}

#[test]
fn output_saturates_and_the_integral_does_not_wind_up() {
    let mut pi = WheelPi::new(GAINS, 0.005);
    // A stalled wheel for 5 s: output pinned at max_duty.
    for _ in 0..500 {
        let u = pi.update(0.5, 0.0, 0.01);
        assert!(u <= 1.0);
    }
    assert!(pi.is_saturated());
    // Without anti-windup the integral would be ki·e·t = 4·0.5·5 = 10.
    let wound = pi.integral();
    assert!(wound <= 1.0 - pi.feed_forward(0.5) + 1e-6, "{wound}");
    // Released: at the set-point the output leaves saturation at once.
    let u = pi.update(0.5, 0.5, 0.01);
    assert!(u < 1.0 && !pi.is_saturated(), "{u}");
}

#[test]
fn saturated_output_may_integrate_back_inside() {
    let mut pi = WheelPi::new(GAINS, 0.005);
    for _ in 0..500 {
        pi.update(0.5, 0.0, 0.01);
    }
    let before = pi.integral();
    // Overshoot while saturated by the p term: the integral shrinks.
    pi.update(0.5, 0.9, 0.01);
    assert!(pi.integral() < before);
}

#[test]
fn a_stop_set_point_gives_zero_and_clears_the_integral() {
    let mut pi = WheelPi::new(GAINS, 0.005);
    for _ in 0..20 {
        pi.update(0.3, 0.1, 0.01);
    }
    assert!(pi.integral() > 0.0);
    assert_eq!(pi.update(0.0, 0.3, 0.01), 0.0);
    assert_eq!(pi.integral(), 0.0);
    assert_eq!(pi.update(f32::NAN, 0.0, 0.01), 0.0);
    assert_eq!(pi.update(0.3, f32::INFINITY, 0.01), 0.0);
}

#[test]
fn reverse_set_points_drive_backward() {
    let mut pi = WheelPi::new(GAINS, 0.005);
    let u = pi.update(-0.3, 0.0, 0.01);
    assert!(u < -pi.feed_forward(0.3) + 1e-6, "{u}");
}

#[test]
fn measured_speed_is_the_tick_rate_across_the_i32_wrap() {
    let mut lp = SpeedLoop::new(config()).unwrap();
    lp.set_targets(WheelSpeeds {
        left_mps: 0.3,
        right_mps: -0.3,
    });
    let start = EncoderCounts {
        left: i32::MAX - 10,
        right: i32::MIN + 10,
    };
    lp.update(start);
    // 30 ticks in 10 ms at 0.1 mm a tick: 0.3 m/s, across the wrap.
    lp.update(EncoderCounts {
        left: start.left.wrapping_add(30),
        right: start.right.wrapping_sub(30),
    });
    let m = lp.measured();
    assert!(
        (m.left_mps - 0.3).abs() < 1e-5 && (m.right_mps + 0.3).abs() < 1e-5,
        "{m:?}"
    );
}

#[test]
fn the_first_update_gives_the_feed_forward_only() {
    let mut lp = SpeedLoop::new(config()).unwrap();
    lp.set_targets(WheelSpeeds {
        left_mps: 0.2,
        right_mps: f32::NAN,
    });
    let d = lp.update(EncoderCounts::default());
    assert!((d.left - (0.08 + 0.3)).abs() < 1e-6);
    assert_eq!(d.right, 0.0);
}

#[test]
fn bad_configurations_are_refused() {
    let with = |f: fn(&mut SpeedLoopConfig)| {
        let mut c = config();
        f(&mut c);
        SpeedLoop::new(c).unwrap_err()
    };
    assert_eq!(with(|c| c.rate_hz = 0.0), SpeedConfigError::Rate);
    assert_eq!(
        with(|c| c.metres_per_tick = f32::NAN),
        SpeedConfigError::MetresPerTick
    );
    assert_eq!(with(|c| c.gains.ki = -1.0), SpeedConfigError::Gain);
    assert_eq!(with(|c| c.gains.max_duty = 1.5), SpeedConfigError::Limit);
    assert_eq!(with(|c| c.gains.ff_offset = 1.0), SpeedConfigError::Limit);
    assert_eq!(with(|c| c.stop_below_mps = -0.1), SpeedConfigError::Stop);
    assert_eq!(with(|c| c.speed_filter = 0.0), SpeedConfigError::Filter);
    assert_eq!(
        with(|c| c.reference_time_constant_s = -1.0),
        SpeedConfigError::Reference
    );
}

/// Encoders that fail on demand.
struct Enc {
    counts: EncoderCounts,
    fail: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Broken;
impl hal::Error for Broken {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Bus
    }
}
impl ErrorType for Enc {
    type Error = Broken;
}
impl WheelEncoders for Enc {
    fn read_counts(&mut self) -> Result<EncoderCounts, Broken> {
        if self.fail {
            Err(Broken)
        } else {
            Ok(self.counts)
        }
    }
}

#[derive(Default)]
struct Out(Vec<Duties>);
impl ErrorType for Out {
    type Error = Infallible;
}
impl DutyMotors for Out {
    fn set_duties(&mut self, d: Duties) -> Result<(), Infallible> {
        self.0.push(d);
        Ok(())
    }
}

#[test]
fn an_encoder_failure_stops_the_motors_and_resets_the_loop() {
    let mut lp = SpeedLoop::new(config()).unwrap();
    let mut enc = Enc {
        counts: EncoderCounts::default(),
        fail: false,
    };
    let mut out = Out::default();
    lp.set_targets(WheelSpeeds {
        left_mps: 0.3,
        right_mps: 0.3,
    });
    lp.run(&mut enc, &mut out).unwrap();
    lp.run(&mut enc, &mut out).unwrap();
    assert!(out.0.last().unwrap().left > 0.0);
    enc.fail = true;
    let e = lp.run(&mut enc, &mut out).unwrap_err();
    assert_eq!(e, SpeedLoopError::Encoders(Broken));
    assert_eq!(hal::Error::kind(&e), ErrorKind::Bus);
    assert_eq!(*out.0.last().unwrap(), Duties::STOP);
    assert_eq!(lp.targets(), WheelSpeeds::STOP);
}

#[test]
fn the_reference_model_lags_the_target_by_its_time_constant() {
    let mut lp = SpeedLoop::new(SpeedLoopConfig {
        reference_time_constant_s: 0.05,
        ..config()
    })
    .unwrap();
    lp.update(EncoderCounts::default());
    lp.set_targets(WheelSpeeds {
        left_mps: 0.4,
        right_mps: 0.0,
    });
    // Five periods of 10 ms: one time constant, 1 − 1/e of the way.
    for _ in 0..5 {
        lp.update(EncoderCounts::default());
    }
    let r = lp.reference();
    assert!(
        (r.left_mps - 0.4 * (1.0 - (-1.0f32).exp())).abs() < 1e-4,
        "{r:?}"
    );
    assert_eq!(r.right_mps, 0.0);
    // The PI pushes on the reference's error only, so a wheel that keeps
    // up with the reference gets exactly the feed-forward.
    let mut pi = WheelPi::new(GAINS, 0.005);
    let u = pi.update_with_reference(0.4, 0.2, 0.2, 0.01);
    assert!((u - pi.feed_forward(0.4)).abs() < 1e-6);
}
