//! Why a frame could not be encoded or decoded.
//!
//! One small enum for the whole protocol layer. A postcard failure is
//! wrapped, not stringified. [`Error::code`] maps an error to the
//! [`ErrorCode`] a device reports back to the host in
//! [`DeviceMsg::Error`](crate::DeviceMsg::Error).
//!
//! # Examples
//!
//! ```
//! use hil_protocol::{decode_host, Error, ErrorCode};
//! // Two bytes between delimiters cannot hold a version byte and a CRC.
//! let mut frame = [0x02, 0x01, 0x00];
//! let err = decode_host(&mut frame).unwrap_err();
//! assert_eq!(err, Error::Malformed);
//! assert_eq!(err.code(), ErrorCode::Decode);
//! ```

use crate::device::ErrorCode;
use core::fmt;

/// A protocol-layer error.
#[derive(Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Error {
    /// The output buffer is too small for the encoded frame.
    BufferFull,
    /// postcard could not serialise the message.
    Encode(postcard::Error),
    /// The bytes between two delimiters are not valid COBS, or decode to
    /// fewer bytes than a version byte and a CRC.
    Malformed,
    /// The CRC does not match the frame: it was corrupted on the way.
    Crc,
    /// The frame is intact but was written by another protocol version.
    Version {
        /// The version byte the frame carries.
        got: u8,
    },
    /// The frame is intact but its body is not a message of this version.
    Decode(postcard::Error),
    /// The body holds a valid message followed by extra bytes.
    TrailingBytes,
    /// The frame is longer than the receiver's buffer; it was dropped.
    FrameTooLong,
}

/// A protocol-layer result.
pub type Result<T> = core::result::Result<T, Error>;

impl Error {
    /// The code a device reports for this error.
    pub const fn code(&self) -> ErrorCode {
        match self {
            Error::BufferFull | Error::Encode(_) => ErrorCode::Internal,
            Error::Malformed | Error::Decode(_) | Error::TrailingBytes => ErrorCode::Decode,
            Error::Crc => ErrorCode::Crc,
            Error::Version { .. } => ErrorCode::Version,
            Error::FrameTooLong => ErrorCode::FrameTooLong,
        }
    }

    /// The `detail` a device reports with [`Self::code`]: the version byte
    /// received for [`Error::Version`], 0 otherwise.
    pub const fn detail(&self) -> u32 {
        match self {
            Error::Version { got } => *got as u32,
            _ => 0,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::BufferFull => f.write_str("output buffer too small for the frame"),
            Error::Encode(e) => write!(f, "cannot serialise the message: {e}"),
            Error::Malformed => f.write_str("malformed frame (bad COBS or too short)"),
            Error::Crc => f.write_str("frame CRC mismatch"),
            Error::Version { got } => write!(
                f,
                "frame has protocol version {got}, expected {}",
                crate::PROTOCOL_VERSION
            ),
            Error::Decode(e) => write!(f, "cannot decode the message: {e}"),
            Error::TrailingBytes => f.write_str("extra bytes after the message"),
            Error::FrameTooLong => f.write_str("frame longer than the receive buffer"),
        }
    }
}

impl core::error::Error for Error {}
