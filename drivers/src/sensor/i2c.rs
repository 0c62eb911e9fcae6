//! The camera on I2C: [`I2cCamera`] reads the latest frame from the
//! camera's frame register over [`embedded_hal::i2c::I2c`].
//!
//! The camera is an I2C target at a 7-bit address ([`DEFAULT_ADDRESS`]
//! unless configured). A read that starts at register [`REG_FRAME`] returns
//! the camera's latest frame byte for byte as on the UART (sync to CRC,
//! latched when the read starts), then `0x00`; before its first frame the
//! camera answers `0x00` bytes. The driver reads
//! [`I2cCamera::first_read_len`] bytes in one `write_read` (enough for a
//! frame of [`DEFAULT_FIRST_READ_DETECTIONS`] detections), and only if the
//! frame is longer reads it again whole. A frame whose `seq` equals the last
//! one read is not new.
//!
//! # Examples
//!
//! ```
//! use embedded_hal_mock::eh1::i2c::{Mock, Transaction};
//! use firmware::hal::{BearingSensor, Detection, Detections};
//! use firmware::map::Class;
//! use robot_drivers::sensor::frame::{encode_frame, MAX_FRAME_LEN};
//! use robot_drivers::sensor::i2c::{I2cCamera, DEFAULT_ADDRESS, REG_FRAME};
//!
//! let mut frame = [0u8; MAX_FRAME_LEN];
//! let n = encode_frame(5, &[Detection::by_class(0.5, Class::Blue)], &mut frame).unwrap();
//! let mut answer = vec![0u8; 3 + 2 + 8 * 5 + 2]; // first read: 8 detections' worth
//! answer[..n].copy_from_slice(&frame[..n]);
//! let mut i2c = Mock::new(&[Transaction::write_read(DEFAULT_ADDRESS, vec![REG_FRAME], answer)]);
//!
//! let mut camera = I2cCamera::new(&mut i2c, DEFAULT_ADDRESS);
//! let mut out = Detections::new();
//! camera.read_detections(&mut out).unwrap();
//! assert_eq!(out[0], Detection::by_class(0.5, Class::Blue));
//! i2c.done();
//! ```

use super::frame::{
    decode_frame, frame_len, Frame, FrameError, BODY_FIXED_LEN, CRC_LEN, DETECTION_LEN, HEADER_LEN,
    MAX_FRAME_LEN,
};
use super::{copy_detections, SensorError};
use embedded_hal::i2c::{self, I2c};
use firmware::hal::{BearingSensor, Detections, ErrorKind, ErrorType};

/// The camera's default 7-bit address.
pub const DEFAULT_ADDRESS: u8 = 0x3A;
/// The register a frame read starts at.
pub const REG_FRAME: u8 = 0x10;
/// Detections the first read has room for by default.
pub const DEFAULT_FIRST_READ_DETECTIONS: usize = 8;

/// The portable kind of an I2C error.
pub fn i2c_error_kind(kind: i2c::ErrorKind) -> ErrorKind {
    match kind {
        i2c::ErrorKind::Overrun => ErrorKind::Overrun,
        i2c::ErrorKind::Bus
        | i2c::ErrorKind::ArbitrationLoss
        | i2c::ErrorKind::NoAcknowledge(_) => ErrorKind::Bus,
        _ => ErrorKind::Other,
    }
}

/// What the I2C camera has counted (all wrap around).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct I2cStats {
    /// New frames read.
    pub frames: u32,
    /// Reads that returned the frame already seen.
    pub unchanged: u32,
    /// Reads that returned no valid frame.
    pub rejected: u32,
    /// Bus errors.
    pub bus_errors: u32,
}

/// The bearing camera on I2C.
#[derive(Debug)]
pub struct I2cCamera<I> {
    i2c: I,
    address: u8,
    first_read: usize,
    last_seq: Option<u8>,
    stats: I2cStats,
}

impl<I> I2cCamera<I> {
    /// A camera at the 7-bit `address` on `i2c`.
    pub fn new(i2c: I, address: u8) -> Self {
        I2cCamera {
            i2c,
            address,
            first_read: HEADER_LEN
                + BODY_FIXED_LEN
                + DEFAULT_FIRST_READ_DETECTIONS * DETECTION_LEN
                + CRC_LEN,
            last_seq: None,
            stats: I2cStats::default(),
        }
    }

    /// Sizes the first read for frames of up to `detections` detections
    /// (bigger frames take a second read).
    pub fn with_first_read_detections(mut self, detections: usize) -> Self {
        let d = detections.min(super::frame::MAX_FRAME_DETECTIONS);
        self.first_read = HEADER_LEN + BODY_FIXED_LEN + d * DETECTION_LEN + CRC_LEN;
        self
    }

    /// Bytes of the first read.
    pub fn first_read_len(&self) -> usize {
        self.first_read
    }

    /// The counters.
    pub fn stats(&self) -> I2cStats {
        self.stats
    }

    /// Gives the bus back.
    pub fn release(self) -> I {
        self.i2c
    }
}

impl<I: I2c> I2cCamera<I> {
    fn bus_error(&mut self, error: I::Error) -> SensorError<I::Error> {
        self.stats.bus_errors = self.stats.bus_errors.wrapping_add(1);
        let kind = i2c_error_kind(i2c::Error::kind(&error));
        SensorError::Bus { error, kind }
    }

    /// Reads the latest frame (new or not).
    fn read_frame(&mut self) -> Result<Frame, SensorError<I::Error>> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let first = self.first_read.min(MAX_FRAME_LEN);
        if let Err(e) = self
            .i2c
            .write_read(self.address, &[REG_FRAME], &mut buf[..first])
        {
            return Err(self.bus_error(e));
        }
        if buf[..2] == [0, 0] {
            // No frame yet.
            return Err(SensorError::NoNewFrame);
        }
        let result = match decode_frame(&buf[..first]) {
            Err(FrameError::Incomplete) => {
                // Longer than the first read: read it whole (the camera may
                // have latched a newer frame; its own CRC vouches for it).
                let total = frame_len(buf[2]).min(MAX_FRAME_LEN);
                if let Err(e) = self
                    .i2c
                    .write_read(self.address, &[REG_FRAME], &mut buf[..total])
                {
                    return Err(self.bus_error(e));
                }
                decode_frame(&buf[..total])
            }
            other => other,
        };
        match result {
            Ok((frame, _)) => Ok(frame),
            Err(e) => {
                self.stats.rejected = self.stats.rejected.wrapping_add(1);
                Err(SensorError::Corrupt(e))
            }
        }
    }
}

impl<I: i2c::ErrorType> ErrorType for I2cCamera<I> {
    type Error = SensorError<I::Error>;
}

impl<I: I2c> BearingSensor for I2cCamera<I> {
    /// The latest frame's detections if it is new (its `seq` differs from
    /// the last one read); `out` is empty on every error.
    fn read_detections(&mut self, out: &mut Detections) -> Result<(), Self::Error> {
        out.clear();
        let frame = self.read_frame()?;
        if self.last_seq == Some(frame.seq) {
            self.stats.unchanged = self.stats.unchanged.wrapping_add(1);
            return Err(SensorError::NoNewFrame);
        }
        self.last_seq = Some(frame.seq);
        self.stats.frames = self.stats.frames.wrapping_add(1);
        copy_detections(&frame, out);
        Ok(())
    }
}
