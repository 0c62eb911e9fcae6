//! The streaming receiver: bytes in, whole messages out.
//!
//! [`FrameAccumulator::feed`] takes whatever a UART or socket delivered,
//! collects bytes up to the next `0x00` delimiter, decodes the frame and
//! hands back every byte it did not use, as postcard's `CobsAccumulator`
//! does. Unlike it, a frame that overflows the buffer is discarded *up to
//! its delimiter* (reported once, as [`Error::FrameTooLong`]), so the tail
//! of an overlong frame is never mistaken for the start of the next one.
//! Empty frames (`0x00 0x00`) are skipped silently: a sender may emit a
//! lone `0x00` to flush the receiver after line noise.
//!
//! # Examples
//!
//! ```
//! use hil_protocol::{encode_device, DeviceMsg, Error, FeedResult, FrameAccumulator, MAX_FRAME_LEN};
//! let mut buf = [0u8; MAX_FRAME_LEN];
//! let n = encode_device(&DeviceMsg::Ack { what: 1 }, &mut buf).unwrap();
//!
//! let mut acc = FrameAccumulator::<MAX_FRAME_LEN>::new();
//! // Half a frame: nothing yet.
//! assert!(matches!(acc.feed::<DeviceMsg>(&buf[..3]), FeedResult::Consumed));
//! // The rest, then the start of something else.
//! let mut more = buf[3..n].to_vec();
//! more.extend_from_slice(&[0x05, 0x06]);
//! match acc.feed::<DeviceMsg>(&more) {
//!     FeedResult::Success { msg, remaining } => {
//!         assert_eq!(msg, DeviceMsg::Ack { what: 1 });
//!         assert_eq!(remaining, &[0x05, 0x06]);
//!     }
//!     other => panic!("{other:?}"),
//! }
//! // Garbage up to a delimiter is reported, and reception carries on.
//! match acc.feed::<DeviceMsg>(&[0x05, 0x06, 0x00]) {
//!     FeedResult::Error { error, remaining } => {
//!         assert_eq!(error, Error::Malformed);
//!         assert!(remaining.is_empty());
//!     }
//!     other => panic!("{other:?}"),
//! }
//! ```

use crate::error::Error;
use crate::frame::{decode_frame, decode_host_into};
use crate::host::HostMsg;
use serde::de::DeserializeOwned;

/// The result of [`FrameAccumulator::feed`].
#[derive(Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FeedResult<'a, T> {
    /// Every byte was taken; the frame is not complete yet.
    Consumed,
    /// A frame was completed and decoded.
    Success {
        /// The message.
        msg: T,
        /// The input after the frame's delimiter, not yet looked at.
        remaining: &'a [u8],
    },
    /// A frame was completed and refused, or an overlong frame ended.
    Error {
        /// Why.
        error: Error,
        /// The input after the frame's delimiter, not yet looked at.
        remaining: &'a [u8],
    },
}

/// What [`FrameAccumulator::next_frame`] found.
enum Next<'a> {
    /// No frame ended in the input.
    Incomplete,
    /// An overlong frame ended; the input after it.
    Overflowed(&'a [u8]),
    /// A frame of this many bytes is in the buffer; the input after it.
    Frame(usize, &'a [u8]),
}

/// Collects COBS frames of at most `N` bytes (delimiter excluded) and
/// decodes them. `N = `[`MAX_FRAME_LEN`](crate::MAX_FRAME_LEN) holds every
/// message of this protocol.
#[derive(Clone, Debug)]
pub struct FrameAccumulator<const N: usize> {
    buf: [u8; N],
    len: usize,
    /// The current frame overflowed: drop bytes up to the next delimiter.
    overflowed: bool,
}

impl<const N: usize> Default for FrameAccumulator<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> FrameAccumulator<N> {
    /// An empty accumulator.
    pub const fn new() -> Self {
        FrameAccumulator {
            buf: [0; N],
            len: 0,
            overflowed: false,
        }
    }

    /// Forgets any partial frame. The next byte starts a new frame; a
    /// receiver that cannot trust that should rather wait for a `0x00`.
    pub fn reset(&mut self) {
        self.len = 0;
        self.overflowed = false;
    }

    /// Bytes of the current, unfinished frame held so far.
    pub const fn pending(&self) -> usize {
        self.len
    }

    /// Takes bytes from `input` up to and including the end of the next
    /// non-empty frame, and returns that frame's message or error with the
    /// bytes after it; or, if no frame ends in `input`, keeps what it needs
    /// and returns [`FeedResult::Consumed`]. Call again with `remaining`
    /// until `Consumed`. Never panics.
    pub fn feed<'a, T: DeserializeOwned>(&mut self, input: &'a [u8]) -> FeedResult<'a, T> {
        match self.next_frame(input) {
            Next::Incomplete => FeedResult::Consumed,
            Next::Overflowed(remaining) => FeedResult::Error {
                error: Error::FrameTooLong,
                remaining,
            },
            Next::Frame(len, remaining) => match decode_frame::<T>(&mut self.buf[..len]) {
                Ok(msg) => FeedResult::Success { msg, remaining },
                Err(error) => FeedResult::Error { error, remaining },
            },
        }
    }

    /// [`Self::feed`] for a [`HostMsg`], decoded into `slot` with
    /// [`decode_host_into`] (the large payloads written in place, no copy
    /// of the message on the stack): `Success` means `slot` holds the
    /// frame's message; after `Error` it holds some message, partly
    /// overwritten. The firmware's receiver.
    pub fn feed_host_into<'a>(
        &mut self,
        input: &'a [u8],
        slot: &mut HostMsg,
    ) -> FeedResult<'a, ()> {
        match self.next_frame(input) {
            Next::Incomplete => FeedResult::Consumed,
            Next::Overflowed(remaining) => FeedResult::Error {
                error: Error::FrameTooLong,
                remaining,
            },
            Next::Frame(len, remaining) => match decode_host_into(&mut self.buf[..len], slot) {
                Ok(()) => FeedResult::Success { msg: (), remaining },
                Err(error) => FeedResult::Error { error, remaining },
            },
        }
    }

    /// Takes bytes up to the end of the next non-empty frame: its length in
    /// `buf` and the input after it.
    fn next_frame<'a>(&mut self, input: &'a [u8]) -> Next<'a> {
        let mut input = input;
        loop {
            let Some(end) = input.iter().position(|&b| b == 0x00) else {
                self.take(input);
                return Next::Incomplete;
            };
            let (part, rest) = (&input[..end], &input[end + 1..]);
            self.take(part);
            if self.overflowed {
                self.reset();
                return Next::Overflowed(rest);
            }
            if self.len == 0 {
                // An empty frame: a flush, not a message.
                input = rest;
                continue;
            }
            let len = self.len;
            self.len = 0;
            return Next::Frame(len, rest);
        }
    }

    /// Appends `bytes` (which hold no delimiter) to the current frame, or
    /// marks it overflowed if they do not fit.
    fn take(&mut self, bytes: &[u8]) {
        if self.overflowed {
            return;
        }
        match self.buf.get_mut(self.len..self.len + bytes.len()) {
            Some(dst) => {
                dst.copy_from_slice(bytes);
                self.len += bytes.len();
            }
            None => {
                self.overflowed = true;
                self.len = 0;
            }
        }
    }
}
