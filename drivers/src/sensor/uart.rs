//! The camera on a UART: [`UartCamera`] over any [`embedded_io::Read`] +
//! [`embedded_io::ReadReady`] byte stream.
//!
//! Each [`BearingSensor::read_detections`] drains the bytes that are
//! already there (never waiting for more, at most
//! [`UartCamera::read_budget`] per call, so a babbling camera cannot stall
//! the control loop), runs them through a [`FrameParser`] and reports the
//! latest complete frame. A board whose UART delivers bytes some other way
//! (DMA, an interrupt queue) can also hand them over with
//! [`UartCamera::feed`].
//!
//! The stream must not lose bytes silently: at 115,200 baud a 10 Hz loop
//! sees ~1,150 bytes per step, far more than a one-byte UART data register
//! holds, so the reader should be backed by an interrupt- or DMA-filled
//! buffer (the NUCLEO board's is). A read error (overrun, framing) is
//! returned as [`SensorError::Bus`] and discards the partial frame, whose
//! bytes were interrupted.
//!
//! # Examples
//!
//! ```
//! use firmware::hal::{BearingSensor, Detection, Detections, Error as _, ErrorKind};
//! use firmware::map::Class;
//! use robot_drivers::sensor::frame::{encode_frame, MAX_FRAME_LEN};
//! use robot_drivers::sensor::uart::UartCamera;
//!
//! let mut bytes = [0u8; MAX_FRAME_LEN];
//! let n = encode_frame(9, &[Detection::with_id(0.25, Class::Red, 3)], &mut bytes).unwrap();
//! // `&[u8]` is an embedded-io reader (always ready).
//! let mut camera = UartCamera::new(&bytes[..n]);
//! let mut out = Detections::new();
//! camera.read_detections(&mut out).unwrap();
//! assert_eq!(out[0], Detection::with_id(0.25, Class::Red, 3));
//! // Nothing new since.
//! let e = camera.read_detections(&mut out).unwrap_err();
//! assert_eq!((e.kind(), out.len()), (ErrorKind::NotReady, 0));
//! ```
//!
//! [`BearingSensor::read_detections`]: firmware::hal::BearingSensor::read_detections

use super::frame::{Frame, FrameError, MAX_FRAME_LEN};
use super::parser::{FrameParser, ParserStats};
use super::{copy_detections, SensorError};
use embedded_io::{Read, ReadReady};
use firmware::hal::{BearingSensor, Detections, ErrorKind, ErrorType};

/// The default [`UartCamera::read_budget`]: four maximal frames, 988 bytes,
/// more than 8 frames of a few detections.
pub const DEFAULT_READ_BUDGET: usize = 4 * MAX_FRAME_LEN;

/// The portable kind of a UART error.
///
/// embedded-io has no overrun or framing kind: those arrive as `Other` or
/// `InvalidData` from most HALs and are bus errors here.
pub fn uart_error_kind(kind: embedded_io::ErrorKind) -> ErrorKind {
    match kind {
        embedded_io::ErrorKind::TimedOut => ErrorKind::Timeout,
        embedded_io::ErrorKind::OutOfMemory => ErrorKind::Overrun,
        _ => ErrorKind::Bus,
    }
}

/// The bearing camera on a byte stream.
#[derive(Debug)]
pub struct UartCamera<R> {
    reader: R,
    parser: FrameParser,
    /// The latest frame since the last reading.
    fresh: Option<Frame>,
    /// The last rejection since the last reading.
    rejected: Option<FrameError>,
    /// The parser's garbage count at the last reading.
    garbage_mark: u32,
    budget: usize,
}

impl<R> UartCamera<R> {
    /// A camera on `reader`.
    pub fn new(reader: R) -> Self {
        UartCamera {
            reader,
            parser: FrameParser::new(),
            fresh: None,
            rejected: None,
            garbage_mark: 0,
            budget: DEFAULT_READ_BUDGET,
        }
    }

    /// Sets the most bytes one reading drains (at least 1).
    pub fn with_read_budget(mut self, bytes: usize) -> Self {
        self.budget = bytes.max(1);
        self
    }

    /// The most bytes one reading drains.
    pub fn read_budget(&self) -> usize {
        self.budget
    }

    /// The parser's counters.
    pub fn stats(&self) -> ParserStats {
        self.parser.stats()
    }

    /// The reader.
    pub fn reader_mut(&mut self) -> &mut R {
        &mut self.reader
    }

    /// Gives the reader back.
    pub fn release(self) -> R {
        self.reader
    }

    /// Parses bytes that arrived by other means than the reader.
    pub fn feed(&mut self, bytes: &[u8]) {
        let (fresh, rejected) = (&mut self.fresh, &mut self.rejected);
        self.parser.feed(bytes, |r| match r {
            Ok(frame) => *fresh = Some(frame),
            Err(e) => *rejected = Some(e),
        });
    }

    /// Takes the reading: the latest frame into `out`, or why there is none.
    fn take<E>(&mut self, out: &mut Detections) -> Result<(), SensorError<E>> {
        out.clear();
        let garbage = self.parser.stats().garbage_bytes;
        let new_garbage = garbage != self.garbage_mark;
        self.garbage_mark = garbage;
        let rejected = self.rejected.take();
        match self.fresh.take() {
            Some(frame) => {
                copy_detections(&frame, out);
                Ok(())
            }
            None => match rejected {
                Some(e) => Err(SensorError::Corrupt(e)),
                None if new_garbage => Err(SensorError::Corrupt(FrameError::Sync)),
                None => Err(SensorError::NoNewFrame),
            },
        }
    }
}

impl<R: Read + ReadReady> UartCamera<R> {
    /// Drains what the reader has (up to the budget) into the parser;
    /// returns the number of bytes read. Never waits for bytes that are not
    /// there.
    pub fn poll(&mut self) -> Result<usize, R::Error> {
        let mut chunk = [0u8; 64];
        let mut total = 0;
        while total < self.budget {
            match self.reader.read_ready() {
                Ok(true) => {}
                Ok(false) => break,
                Err(e) => {
                    self.parser.clear();
                    return Err(e);
                }
            }
            let want = (self.budget - total).min(chunk.len());
            let n = match self.reader.read(&mut chunk[..want]) {
                Ok(n) => n,
                Err(e) => {
                    self.parser.clear();
                    return Err(e);
                }
            };
            if n == 0 {
                break; // end of stream
            }
            let n = n.min(want);
            self.feed(&chunk[..n]);
            total += n;
        }
        Ok(total)
    }
}

impl<R: embedded_io::ErrorType> ErrorType for UartCamera<R> {
    type Error = SensorError<R::Error>;
}

impl<R: Read + ReadReady> BearingSensor for UartCamera<R> {
    /// The latest complete frame's detections since the last call (see the
    /// [module docs](super)); `out` is empty on every error.
    fn read_detections(&mut self, out: &mut Detections) -> Result<(), Self::Error> {
        out.clear();
        if let Err(error) = self.poll() {
            let kind = uart_error_kind(embedded_io::Error::kind(&error));
            return Err(SensorError::Bus { error, kind });
        }
        self.take(out)
    }
}
