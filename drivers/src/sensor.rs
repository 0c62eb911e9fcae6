//! A bearing camera that reports detection frames over a UART or I2C.
//!
//! The camera module (an OpenMV, a Pixy-class board or any MCU behind a
//! sensor) finds coloured landmarks in its image and sends, for each image,
//! one binary frame: a sequence number and, per detection, the bearing
//! (1e-4 rad, counter-clockwise positive from the optical axis, which is
//! mounted along the robot's heading), the class (the core's colour code)
//! and the landmark id if it recognised one. `SENSOR_FORMAT.md` in this
//! crate is the byte-level specification; [`frame`] implements it.
//!
//! - [`frame`]: constants, [`frame::encode_frame`], [`frame::decode_frame`].
//! - [`parser`]: [`parser::FrameParser`], the streaming parser with resync
//!   and counters.
//! - [`uart`]: [`uart::UartCamera`], the core's [`BearingSensor`] over an
//!   [`embedded_io::Read`] + [`embedded_io::ReadReady`] byte stream.
//! - [`i2c`]: [`i2c::I2cCamera`], the same frame read from a register over
//!   [`embedded_hal::i2c::I2c`].
//!
//! Both drivers answer [`BearingSensor::read_detections`] the same way:
//! the latest complete frame's detections since the previous call, else
//! [`SensorError::Corrupt`] ([`ErrorKind::InvalidData`]) if only corrupt
//! frames or garbage arrived, else [`SensorError::NoNewFrame`]
//! ([`ErrorKind::NotReady`]). On an error `out` is left empty.
//!
//! [`BearingSensor`]: firmware::hal::BearingSensor
//! [`BearingSensor::read_detections`]: firmware::hal::BearingSensor::read_detections

use firmware::hal::{self, ErrorKind};

pub mod frame;
#[cfg(feature = "fuzz")]
pub mod fuzz;
pub mod i2c;
pub mod parser;
pub mod uart;

/// Why a bearing sensor reading failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SensorError<E> {
    /// The bus (UART or I2C) failed.
    Bus {
        /// The bus's own error.
        error: E,
        /// Its portable kind.
        kind: ErrorKind,
    },
    /// No new valid frame, and at least one corrupt one (or garbage:
    /// [`frame::FrameError::Sync`]) arrived; the last rejection.
    Corrupt(frame::FrameError),
    /// No new frame since the last reading.
    NoNewFrame,
}

impl<E: core::fmt::Debug> hal::Error for SensorError<E> {
    fn kind(&self) -> ErrorKind {
        match self {
            SensorError::Bus { kind, .. } => *kind,
            SensorError::Corrupt(_) => ErrorKind::InvalidData,
            SensorError::NoNewFrame => ErrorKind::NotReady,
        }
    }
}

#[cfg(feature = "defmt")]
impl<E> defmt::Format for SensorError<E> {
    fn format(&self, f: defmt::Formatter<'_>) {
        match self {
            SensorError::Bus { kind, .. } => defmt::write!(f, "bus error ({})", kind),
            SensorError::Corrupt(e) => defmt::write!(f, "corrupt frame ({})", e),
            SensorError::NoNewFrame => defmt::write!(f, "no new frame"),
        }
    }
}

impl<E> core::fmt::Display for SensorError<E> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SensorError::Bus { kind, .. } => write!(f, "bus error ({kind:?})"),
            SensorError::Corrupt(e) => write!(f, "corrupt frame: {e}"),
            SensorError::NoNewFrame => f.write_str("no new frame"),
        }
    }
}

/// Copies a frame's detections into the core's buffer (all fit: a frame
/// holds at most 48, the buffer 64).
fn copy_detections(frame: &frame::Frame, out: &mut hal::Detections) {
    out.clear();
    for d in &frame.detections {
        if out.push(*d).is_err() {
            break;
        }
    }
}
