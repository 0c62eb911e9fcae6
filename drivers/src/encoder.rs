//! Quadrature wheel encoders on 16-bit hardware up/down counters.
//!
//! A timer in encoder mode counts the edges of a wheel's A/B signals up or
//! down (by the direction of rotation) in a 16-bit register that wraps from
//! 65535 to 0 going forward and from 0 to 65535 going backward. The core
//! wants cumulative `i32` counts ([`EncoderCounts`]). [`WheelCounter`]
//! extends one counter: at each read it takes the change since the last read
//! as an `i16` (the wrapping difference of the two `u16` readings), so a
//! wrap in either direction is harmless, and adds it to an `i32` total.
//! [`QuadratureEncoders`] pairs two of them, with per-wheel direction
//! inversion, and implements [`WheelEncoders`].
//!
//! # The one rule: read often enough
//!
//! The difference is right as long as **fewer than 32768 ticks** pass
//! between two reads; at 32768 or more a forward run reads as a backward one.
//! The minimum read rate is the wheel's largest tick rate over 32768:
//!
//! ```text
//! f_min = v_max / (2 π r) · ticks_per_rev / 32768
//! ```
//!
//! For the core's default robot (`DiffDrive::default()`: r = 5 cm,
//! 1024 ticks per revolution) with a wheel rim speed of at most 2 m/s that is
//! 6,520 ticks/s, so one read every 5 s suffices; the 10 Hz control loop
//! leaves a margin of 50. A fast robot (r = 3 cm, a 2048-line encoder counted
//! on both edges of both channels: 8192 ticks per revolution, 3 m/s) makes
//! 130,000 ticks/s and needs at least 4 Hz. [`min_read_rate_hz`] computes it.
//!
//! # The input filter
//!
//! The timer's digital input filter keeps motor noise out of the count;
//! [`filter::IcFilter`] has the STM32 codes and chooses the strongest one
//! that still passes every real edge at the wheel's top speed.
//!
//! A counter wider than 16 bits (TIM2 and TIM5 of an STM32F4 are 32-bit) is
//! used through its low 16 bits: they wrap modulo 65536 like a 16-bit one.
//!
//! # Examples
//!
//! ```
//! use firmware::hal::WheelEncoders;
//! use robot_drivers::encoder::{EncoderConfig, QuadratureCounter, QuadratureEncoders};
//!
//! /// A counter that a test (or a timer register) sets.
//! struct Reg(u16);
//! impl QuadratureCounter for Reg {
//!     fn count(&mut self) -> u16 {
//!         self.0
//!     }
//! }
//!
//! let config = EncoderConfig { invert_left: false, invert_right: true };
//! let mut enc = QuadratureEncoders::new(Reg(65530), Reg(10), config);
//! enc.left_mut().0 = 4; // forward across 65535 -> 0: +10 ticks
//! enc.right_mut().0 = 65526; // backward across 0: -20 raw, inverted: +20
//! let c = enc.read_counts().unwrap();
//! assert_eq!((c.left, c.right), (10, 20));
//! ```

pub mod filter;

use core::convert::Infallible;
use firmware::hal::{EncoderCounts, ErrorType, WheelEncoders};

/// A 16-bit up/down hardware counter (a timer in quadrature encoder mode).
///
/// Reading it never fails and has no side effect on the count.
pub trait QuadratureCounter {
    /// The current count, wrapping modulo 65536 in both directions.
    fn count(&mut self) -> u16;
}

impl<T: QuadratureCounter + ?Sized> QuadratureCounter for &mut T {
    fn count(&mut self) -> u16 {
        T::count(self)
    }
}

/// The lowest rate at which a counter must be read so that fewer than 32768
/// ticks pass between reads, for a wheel of `wheel_radius_m` whose encoder
/// gives `ticks_per_rev` ticks per revolution, turning at up to
/// `max_rim_speed_mps`. Hz; 0 for a wheel that cannot move, infinite for a
/// radius of 0.
///
/// ```
/// let f = robot_drivers::encoder::min_read_rate_hz(2.0, 0.05, 1024);
/// assert!((f - 0.199).abs() < 0.001);
/// ```
pub fn min_read_rate_hz(max_rim_speed_mps: f32, wheel_radius_m: f32, ticks_per_rev: u32) -> f32 {
    let revs_per_s = max_rim_speed_mps / (2.0 * core::f32::consts::PI * wheel_radius_m);
    revs_per_s * ticks_per_rev as f32 / WheelCounter::<Infallible>::MAX_TICKS_BETWEEN_READS as f32
}

/// One wheel: a [`QuadratureCounter`] extended to a cumulative `i32`.
#[derive(Debug)]
pub struct WheelCounter<C> {
    counter: C,
    last: u16,
    total: i32,
    inverted: bool,
}

impl<C> WheelCounter<C> {
    /// Ticks that may pass between two reads without being misread (one
    /// fewer than half the counter's range).
    pub const MAX_TICKS_BETWEEN_READS: u32 = 32_767;

    /// The cumulative count at the last [`Self::update`] (0 at creation).
    pub fn total(&self) -> i32 {
        self.total
    }

    /// Whether forward rotation counts down.
    pub fn is_inverted(&self) -> bool {
        self.inverted
    }

    /// The counter (to change its registers, e.g. in a test).
    pub fn counter_mut(&mut self) -> &mut C {
        &mut self.counter
    }

    /// Gives the counter back.
    pub fn release(self) -> C {
        self.counter
    }
}

impl<C: QuadratureCounter> WheelCounter<C> {
    /// Starts counting from the counter's present value (the cumulative
    /// count starts at 0). With `inverted`, a counter that counts down when
    /// the wheel turns forward (a mirrored motor, swapped A/B wires) reads
    /// positive forward.
    pub fn new(mut counter: C, inverted: bool) -> Self {
        let last = counter.count();
        WheelCounter {
            counter,
            last,
            total: 0,
            inverted,
        }
    }

    /// Reads the counter and returns the new cumulative count.
    ///
    /// The change since the last read is taken as the `i16` wrapping
    /// difference, so it is exact while fewer than 32768 ticks pass between
    /// reads (see the module docs). The total wraps around `i32`, as the
    /// core expects.
    pub fn update(&mut self) -> i32 {
        let now = self.counter.count();
        let delta = i32::from(now.wrapping_sub(self.last) as i16);
        self.last = now;
        let delta = if self.inverted { -delta } else { delta };
        self.total = self.total.wrapping_add(delta);
        self.total
    }
}

/// Which wheels count down when they turn forward.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct EncoderConfig {
    /// The left wheel's counter counts down forward.
    pub invert_left: bool,
    /// The right wheel's counter counts down forward (the usual case for
    /// the mirrored motor of a differential drive wired like the left one).
    pub invert_right: bool,
}

/// Both wheels' encoders: the core's [`WheelEncoders`] over two
/// [`QuadratureCounter`]s.
#[derive(Debug)]
pub struct QuadratureEncoders<L, R> {
    left: WheelCounter<L>,
    right: WheelCounter<R>,
}

impl<L: QuadratureCounter, R: QuadratureCounter> QuadratureEncoders<L, R> {
    /// Starts both counts at 0 from the counters' present values.
    pub fn new(left: L, right: R, config: EncoderConfig) -> Self {
        QuadratureEncoders {
            left: WheelCounter::new(left, config.invert_left),
            right: WheelCounter::new(right, config.invert_right),
        }
    }
}

impl<L, R> QuadratureEncoders<L, R> {
    /// The left counter.
    pub fn left_mut(&mut self) -> &mut L {
        self.left.counter_mut()
    }

    /// The right counter.
    pub fn right_mut(&mut self) -> &mut R {
        self.right.counter_mut()
    }

    /// The counts of the last read, without reading.
    pub fn last_counts(&self) -> EncoderCounts {
        EncoderCounts {
            left: self.left.total(),
            right: self.right.total(),
        }
    }

    /// Gives the counters back.
    pub fn release(self) -> (L, R) {
        (self.left.release(), self.right.release())
    }
}

impl<L, R> ErrorType for QuadratureEncoders<L, R> {
    type Error = Infallible;
}

impl<L: QuadratureCounter, R: QuadratureCounter> WheelEncoders for QuadratureEncoders<L, R> {
    fn read_counts(&mut self) -> Result<EncoderCounts, Infallible> {
        Ok(EncoderCounts {
            left: self.left.update(),
            right: self.right.update(),
        })
    }
}
