//! The hardware the core needs, as small fallible traits in the embedded-hal
//! style.
//!
//! Three traits, one per device: [`WheelEncoders`] (cumulative tick counts),
//! [`BearingSensor`] (a batch of [`Detection`]s) and [`Motors`] (wheel speed
//! set-points). Each has an associated error type implementing [`Error`],
//! whose [`Error::kind`] maps it to the portable [`ErrorKind`]. Blanket
//! implementations for `&mut T` let a driver borrow a device. The traits hold
//! no registers and do no initialisation; a board constructs its devices and
//! hands them to [`crate::app::App::step`].
//!
//! # Examples
//!
//! A fake encoder for a test:
//!
//! ```
//! use core::convert::Infallible;
//! use firmware::hal::{EncoderCounts, ErrorType, WheelEncoders};
//!
//! struct Fixed(EncoderCounts);
//! impl ErrorType for Fixed {
//!     type Error = Infallible;
//! }
//! impl WheelEncoders for Fixed {
//!     fn read_counts(&mut self) -> Result<EncoderCounts, Infallible> {
//!         Ok(self.0)
//!     }
//! }
//! let mut enc = Fixed(EncoderCounts { left: 10, right: -3 });
//! assert_eq!(enc.read_counts().unwrap().left, 10);
//! ```

use crate::map::Class;

/// The most detections one sensor reading can hold, and so one filter
/// update takes: 64 (the wire's `DETECTIONS_PER_STEP`), or what a
/// `max-detections-*` feature chose at build time.
///
/// The update's per-detection buffers (the association list, the weighing
/// pass, the refinement's targets and nearest landmarks) are sized by it,
/// a few kilobytes of stack at 64: a board with little RAM builds with a
/// smaller capacity (the micro:bit, `max-detections-16`), the way
/// smoltcp's `iface-max-addr-count-*` features size its buffers. Nothing
/// the filter computes depends on it: a step within the capacity gives
/// the same bits at every capacity. A sensor reading holds at most this
/// many (a HIL node answers a step with more with a `Capacity` error, and
/// its `Hello` advertises the capacity).
pub const MAX_DETECTIONS: usize = if cfg!(feature = "max-detections-16") {
    16
} else if cfg!(feature = "max-detections-32") {
    32
} else {
    64
};

#[cfg(all(feature = "max-detections-16", feature = "max-detections-32"))]
compile_error!(
    "features `max-detections-16` and `max-detections-32` are mutually exclusive: \
     enable at most one detection capacity"
);

/// A batch of detections from one sensor reading.
pub type Detections = heapless::Vec<Detection, MAX_DETECTIONS>;

/// A device error, mapped to a portable [`ErrorKind`].
pub trait Error: core::fmt::Debug {
    /// The kind of error.
    fn kind(&self) -> ErrorKind;
}

impl Error for core::convert::Infallible {
    fn kind(&self) -> ErrorKind {
        match *self {}
    }
}

/// Portable device error kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum ErrorKind {
    /// The device did not answer in time.
    Timeout,
    /// A bus or link error (framing, parity, NACK, CRC).
    Bus,
    /// Data was lost because it arrived faster than it was read.
    Overrun,
    /// The device answered with data that makes no sense.
    InvalidData,
    /// The device has no new data yet.
    NotReady,
    /// Any other error.
    Other,
}

impl ErrorKind {
    /// Every kind, in code order.
    pub const ALL: [ErrorKind; 6] = [
        ErrorKind::Timeout,
        ErrorKind::Bus,
        ErrorKind::Overrun,
        ErrorKind::InvalidData,
        ErrorKind::NotReady,
        ErrorKind::Other,
    ];

    /// A stable one-byte code (the index in [`ErrorKind::ALL`]), as the
    /// wire protocol carries it.
    pub const fn code(self) -> u8 {
        match self {
            ErrorKind::Timeout => 0,
            ErrorKind::Bus => 1,
            ErrorKind::Overrun => 2,
            ErrorKind::InvalidData => 3,
            ErrorKind::NotReady => 4,
            ErrorKind::Other => 5,
        }
    }

    /// The kind with this code; unknown codes are [`ErrorKind::Other`].
    pub const fn from_code(code: u8) -> ErrorKind {
        match code {
            0 => ErrorKind::Timeout,
            1 => ErrorKind::Bus,
            2 => ErrorKind::Overrun,
            3 => ErrorKind::InvalidData,
            4 => ErrorKind::NotReady,
            _ => ErrorKind::Other,
        }
    }
}

impl core::fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ErrorKind::Timeout => "timeout",
            ErrorKind::Bus => "bus or link error",
            ErrorKind::Overrun => "overrun",
            ErrorKind::InvalidData => "invalid data",
            ErrorKind::NotReady => "no new data yet",
            ErrorKind::Other => "other error",
        })
    }
}

impl core::error::Error for ErrorKind {}

impl Error for ErrorKind {
    fn kind(&self) -> ErrorKind {
        *self
    }
}

/// The error type of a device.
pub trait ErrorType {
    /// The error this device's methods return.
    type Error: Error;
}

impl<T: ErrorType + ?Sized> ErrorType for &mut T {
    type Error = T::Error;
}

/// Cumulative wheel encoder tick counts since power-up.
///
/// Counts wrap around `i32`; the core takes differences with wrapping
/// arithmetic, so a wrap between two reads is harmless.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct EncoderCounts {
    /// Left wheel, ticks (positive forward).
    pub left: i32,
    /// Right wheel, ticks (positive forward).
    pub right: i32,
}

/// Wheel encoders.
pub trait WheelEncoders: ErrorType {
    /// Reads the cumulative tick counts of both wheels.
    fn read_counts(&mut self) -> Result<EncoderCounts, Self::Error>;
}

impl<T: WheelEncoders + ?Sized> WheelEncoders for &mut T {
    fn read_counts(&mut self) -> Result<EncoderCounts, Self::Error> {
        T::read_counts(self)
    }
}

/// One landmark seen by the bearing sensor.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Detection {
    /// Bearing to the landmark relative to the robot's heading, radians,
    /// counter-clockwise positive, inside the sensor's field of view.
    pub bearing_rad: f32,
    /// The colour the sensor saw (it may be wrong).
    pub class: Class,
    /// The landmark's id, where the sensor recognises individual landmarks.
    pub landmark_id: Option<u16>,
}

impl Detection {
    /// A detection of a landmark the sensor recognised.
    pub const fn with_id(bearing_rad: f32, class: Class, id: u16) -> Self {
        Detection {
            bearing_rad,
            class,
            landmark_id: Some(id),
        }
    }

    /// A detection known only by its colour.
    pub const fn by_class(bearing_rad: f32, class: Class) -> Self {
        Detection {
            bearing_rad,
            class,
            landmark_id: None,
        }
    }
}

/// A bearing sensor that reports batches of detections.
pub trait BearingSensor: ErrorType {
    /// Clears `out` and fills it with the detections of the latest reading.
    ///
    /// A sensor that sees more than `out` holds keeps what fits and reports
    /// nothing else; it must not leave stale detections in `out` on error.
    fn read_detections(&mut self, out: &mut Detections) -> Result<(), Self::Error>;
}

impl<T: BearingSensor + ?Sized> BearingSensor for &mut T {
    fn read_detections(&mut self, out: &mut Detections) -> Result<(), Self::Error> {
        T::read_detections(self, out)
    }
}

/// Wheel speed set-points, metres per second of wheel rim speed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct WheelSpeeds {
    /// Left wheel, m/s (positive forward).
    pub left_mps: f32,
    /// Right wheel, m/s (positive forward).
    pub right_mps: f32,
}

impl WheelSpeeds {
    /// Both wheels stopped.
    pub const STOP: WheelSpeeds = WheelSpeeds {
        left_mps: 0.0,
        right_mps: 0.0,
    };
}

/// The drive motors.
pub trait Motors: ErrorType {
    /// Sets both wheels' speed set-points.
    fn set_wheel_speeds(&mut self, speeds: WheelSpeeds) -> Result<(), Self::Error>;
}

impl<T: Motors + ?Sized> Motors for &mut T {
    fn set_wheel_speeds(&mut self, speeds: WheelSpeeds) -> Result<(), Self::Error> {
        T::set_wheel_speeds(self, speeds)
    }
}
