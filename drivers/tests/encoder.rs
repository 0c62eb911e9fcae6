//! Quadrature encoder extension: wrap-around in both directions, inversion,
//! long runs, the documented read-rate limit.

use firmware::hal::{EncoderCounts, WheelEncoders};
use firmware::model::{DiffDrive, Integration, Odometry, Pose};
use proptest::prelude::*;
use robot_drivers::encoder::{
    min_read_rate_hz, EncoderConfig, QuadratureCounter, QuadratureEncoders, WheelCounter,
};

/// A simulated timer: the true position, the register is its low 16 bits.
#[derive(Debug)]
struct SimCounter {
    pos: i64,
}

impl SimCounter {
    fn at(pos: i64) -> Self {
        SimCounter { pos }
    }
}

impl QuadratureCounter for SimCounter {
    fn count(&mut self) -> u16 {
        self.pos.rem_euclid(65_536) as u16
    }
}

fn encoders(
    left: i64,
    right: i64,
    config: EncoderConfig,
) -> QuadratureEncoders<SimCounter, SimCounter> {
    QuadratureEncoders::new(SimCounter::at(left), SimCounter::at(right), config)
}

fn read(enc: &mut QuadratureEncoders<SimCounter, SimCounter>) -> EncoderCounts {
    match enc.read_counts() {
        Ok(c) => c,
        Err(e) => match e {},
    }
}

#[test]
fn starts_at_zero_whatever_the_register_holds() {
    let mut enc = encoders(40_000, -3, EncoderConfig::default());
    assert_eq!(read(&mut enc), EncoderCounts { left: 0, right: 0 });
    assert_eq!(enc.last_counts(), EncoderCounts::default());
}

#[test]
fn forward_across_65535_to_0_many_times() {
    // Start just below the wrap; 200 wraps in steps of 1000 ticks.
    let mut enc = encoders(65_000, 65_535, EncoderConfig::default());
    let mut expected = 0i64;
    for _ in 0..(200 * 65_536 / 1000) {
        enc.left_mut().pos += 1000;
        enc.right_mut().pos += 1000;
        expected += 1000;
        let c = read(&mut enc);
        assert_eq!(i64::from(c.left), expected);
        assert_eq!(i64::from(c.right), expected);
    }
    assert!(expected >= 200 * 65_535);
}

#[test]
fn backward_across_0_to_65535_many_times() {
    let mut enc = encoders(5, 0, EncoderConfig::default());
    let mut expected = 0i64;
    for _ in 0..(150 * 65_536 / 777) {
        enc.left_mut().pos -= 777;
        enc.right_mut().pos -= 777;
        expected -= 777;
        let c = read(&mut enc);
        assert_eq!(i64::from(c.left), expected);
        assert_eq!(i64::from(c.right), expected);
    }
}

#[test]
fn back_and_forth_across_the_wrap() {
    // Oscillate around register value 0: every read crosses the wrap.
    let mut enc = encoders(0, 0, EncoderConfig::default());
    for i in 0..10_000 {
        let step = if i % 2 == 0 { 3 } else { -3 };
        enc.left_mut().pos += step;
        enc.right_mut().pos -= step;
        let c = read(&mut enc);
        let want = if i % 2 == 0 { 3 } else { 0 };
        assert_eq!((c.left, c.right), (want, -want), "read {i}");
    }
}

#[test]
fn largest_steps_between_reads() {
    // 32767 forward and 32768 backward are the extremes an i16 holds.
    let mut enc = encoders(123, 65_000, EncoderConfig::default());
    enc.left_mut().pos += 32_767;
    enc.right_mut().pos -= 32_768;
    assert_eq!(
        read(&mut enc),
        EncoderCounts {
            left: 32_767,
            right: -32_768
        }
    );
    // One more tick forward aliases to backward: the documented limit.
    enc.left_mut().pos += 32_768;
    assert_eq!(read(&mut enc).left, 32_767 - 32_768);
    assert_eq!(WheelCounter::<SimCounter>::MAX_TICKS_BETWEEN_READS, 32_767);
}

#[test]
fn direction_inversion_per_wheel() {
    let config = EncoderConfig {
        invert_left: false,
        invert_right: true,
    };
    let mut enc = encoders(65_530, 3, config);
    // Both wheels forward: the right counter counts down.
    enc.left_mut().pos += 100;
    enc.right_mut().pos -= 100;
    assert_eq!(
        read(&mut enc),
        EncoderCounts {
            left: 100,
            right: 100
        }
    );
    enc.left_mut().pos -= 250;
    enc.right_mut().pos += 250;
    assert_eq!(
        read(&mut enc),
        EncoderCounts {
            left: -150,
            right: -150
        }
    );

    let both = EncoderConfig {
        invert_left: true,
        invert_right: true,
    };
    let mut enc = encoders(0, 0, both);
    enc.left_mut().pos -= 32_768; // inverted: +32768 forward
    enc.right_mut().pos += 32_767;
    assert_eq!(
        read(&mut enc),
        EncoderCounts {
            left: 32_768,
            right: -32_767
        }
    );
}

#[test]
fn long_run_wraps_i32_and_odometry_still_sees_the_motion() {
    // 2^31 ticks forward and beyond in steps of 30,000: the i32 total wraps,
    // the core's wrapping differences do not care.
    let robot = DiffDrive::default();
    let mut enc = encoders(0, 0, EncoderConfig::default());
    let mut expected = 0i64;
    let mut last = read(&mut enc);
    let steps = (1i64 << 31) / 30_000 + 1000;
    for _ in 0..steps {
        enc.left_mut().pos += 30_000;
        enc.right_mut().pos += 30_000;
        expected += 30_000;
        let c = read(&mut enc);
        assert_eq!(c.left, expected as i32, "wrapping total");
        assert_eq!(c.left.wrapping_sub(last.left), 30_000);
        last = c;
    }
    assert!(expected > i64::from(i32::MAX));
    assert!(last.left < 0, "the total wrapped around i32");
    // Odometry across the i32 wrap: one more read of 1024 ticks is one turn.
    let mut odo = Odometry::new(Pose::ORIGIN);
    let _ = odo.update(&robot, last, Integration::Euler);
    enc.left_mut().pos += 1024;
    enc.right_mut().pos += 1024;
    let m = odo.update(&robot, read(&mut enc), Integration::Euler);
    let circumference = 2.0 * core::f32::consts::PI * robot.wheel_radius_m;
    assert!((m.distance_m - circumference).abs() < 1e-5, "{m:?}");
}

#[test]
fn release_gives_the_counters_back() {
    let mut enc = encoders(7, 9, EncoderConfig::default());
    enc.left_mut().pos += 1;
    let (l, r) = enc.release();
    assert_eq!((l.pos, r.pos), (8, 9));
}

#[test]
fn min_read_rate_for_documented_robots() {
    // The core's default robot at 2 m/s rim speed: ~0.2 Hz.
    let f = min_read_rate_hz(2.0, 0.05, 1024);
    assert!((f - 6519.2 / 32_767.0).abs() < 1e-3, "{f}");
    // A fast robot: 3 cm wheels, 8192 ticks/rev, 3 m/s: ~4 Hz.
    let f = min_read_rate_hz(3.0, 0.03, 8192);
    assert!((f - 3.98).abs() < 0.01, "{f}");
    assert_eq!(min_read_rate_hz(0.0, 0.05, 1024), 0.0);
}

proptest! {
    /// Any sequence of moves within the limit is counted exactly.
    #[test]
    fn random_moves_are_counted_exactly(
        start in any::<u16>(),
        moves in proptest::collection::vec(-32_767i64..=32_767, 1..400),
        invert in any::<bool>(),
    ) {
        let config = EncoderConfig { invert_left: invert, invert_right: !invert };
        let mut enc = encoders(i64::from(start), i64::from(start), config);
        let mut truth = 0i64;
        for m in moves {
            enc.left_mut().pos += m;
            enc.right_mut().pos -= m;
            truth += m;
            let c = read(&mut enc);
            let sign = if invert { -1 } else { 1 };
            prop_assert_eq!(c.left, (sign * truth) as i32);
            prop_assert_eq!(c.right, (sign * truth) as i32);
        }
    }
}
