//! The frame: a versioned, CRC-protected, COBS-framed postcard message.
//!
//! ```text
//! raw   = [PROTOCOL_VERSION] ++ postcard(msg) ++ crc32c(version ++ postcard(msg)) as u32 LE
//! frame = COBS(raw) ++ [0x00]
//! ```
//!
//! The CRC is CRC-32/ISCSI (Castagnoli: polynomial `0x1EDC6F41`, reflected,
//! init and xorout `0xFFFFFFFF`, check value `0xE3069283`), chosen for its
//! better Hamming distance than CRC-32/ISO-HDLC at these frame lengths.
//! COBS (Consistent Overhead Byte Stuffing) removes every `0x00` from the
//! raw bytes at a cost of at most one byte in 254, so `0x00` only ever
//! delimits frames and a receiver resynchronises at the next one.
//!
//! The version byte and the CRC are outside postcard and never change
//! place, so a receiver can always tell a frame of another version
//! ([`Error::Version`]) from a corrupted one ([`Error::Crc`]).
//!
//! # Examples
//!
//! ```
//! use hil_protocol::{decode_device, encode_device, DeviceMsg, MAX_DEVICE_FRAME_LEN};
//! let mut buf = [0u8; MAX_DEVICE_FRAME_LEN];
//! let ack = DeviceMsg::Ack { what: 7 };
//! let n = encode_device(&ack, &mut buf).unwrap();
//! assert_eq!(decode_device(&mut buf[..n]).unwrap(), ack);
//! ```

use crate::device::DeviceMsg;
use crate::error::{Error, Result};
use crate::host::HostMsg;
use postcard::ser_flavors::Flavor;
use serde::de::DeserializeOwned;
use serde::Serialize;

/// The protocol version this crate speaks: the first raw byte of every
/// frame. Any change to the byte layout of `SPEC.md` bumps it.
pub const PROTOCOL_VERSION: u8 = 6;

/// Raw bytes before the postcard body: the version byte.
pub const HEADER_LEN: usize = 1;

/// Raw bytes after the postcard body: the CRC-32, little-endian.
pub const CRC_LEN: usize = 4;

/// The longest frame, delimiter included, whose postcard body is at most
/// `body_len` bytes.
pub const fn max_frame_len(body_len: usize) -> usize {
    cobs::max_encoding_length(HEADER_LEN + body_len + CRC_LEN) + 1
}

/// The longest encoded [`HostMsg`] frame, delimiter included.
pub const MAX_HOST_FRAME_LEN: usize = max_frame_len(HostMsg::MAX_WIRE_LEN);

/// The longest encoded [`DeviceMsg`] frame, delimiter included.
pub const MAX_DEVICE_FRAME_LEN: usize = max_frame_len(DeviceMsg::MAX_WIRE_LEN);

/// The longest encoded frame in either direction, delimiter included: a
/// transmit buffer or a [`crate::FrameAccumulator`] of this size holds any
/// message.
pub const MAX_FRAME_LEN: usize = crate::size::max(MAX_HOST_FRAME_LEN, MAX_DEVICE_FRAME_LEN);

static CRC32C: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);

/// The frame CRC (CRC-32/ISCSI) of `bytes`.
pub fn checksum(bytes: &[u8]) -> u32 {
    CRC32C.checksum(bytes)
}

/// A postcard flavor that CRCs and COBS-encodes as it goes, so no
/// intermediate buffer is needed.
struct FrameWriter<'a> {
    cobs: cobs::CobsEncoder<'a>,
    crc: crc::Digest<'static, u32>,
}

impl Flavor for FrameWriter<'_> {
    type Output = usize;

    fn try_push(&mut self, byte: u8) -> postcard::Result<()> {
        self.try_extend(&[byte])
    }

    fn try_extend(&mut self, bytes: &[u8]) -> postcard::Result<()> {
        self.crc.update(bytes);
        self.cobs
            .push(bytes)
            .map_err(|_| postcard::Error::SerializeBufferFull)
    }

    fn finalize(mut self) -> postcard::Result<usize> {
        let crc = self.crc.finalize().to_le_bytes();
        self.cobs
            .push(&crc)
            .map_err(|_| postcard::Error::SerializeBufferFull)?;
        Ok(self.cobs.finalize())
    }
}

/// Encodes any serialisable `msg` as a frame into `out` and returns the
/// frame's length, delimiter included. On error `out` holds garbage.
///
/// [`encode_host`] and [`encode_device`] are this for the two message
/// types.
pub fn encode_frame<M: Serialize + ?Sized>(msg: &M, out: &mut [u8]) -> Result<usize> {
    let len = {
        let mut w = FrameWriter {
            cobs: cobs::CobsEncoder::new(&mut *out),
            crc: CRC32C.digest(),
        };
        w.try_push(PROTOCOL_VERSION)
            .map_err(|_| Error::BufferFull)?;
        postcard::serialize_with_flavor(msg, w).map_err(|e| match e {
            postcard::Error::SerializeBufferFull => Error::BufferFull,
            e => Error::Encode(e),
        })?
    };
    *out.get_mut(len).ok_or(Error::BufferFull)? = 0x00;
    Ok(len + 1)
}

/// Encodes a host message as a frame into `out` (at least
/// [`MAX_HOST_FRAME_LEN`] bytes always suffice) and returns its length,
/// delimiter included.
pub fn encode_host(msg: &HostMsg, out: &mut [u8]) -> Result<usize> {
    encode_frame(msg, out)
}

/// Encodes a device message as a frame into `out` (at least
/// [`MAX_DEVICE_FRAME_LEN`] bytes always suffice) and returns its length,
/// delimiter included.
pub fn encode_device(msg: &DeviceMsg, out: &mut [u8]) -> Result<usize> {
    encode_frame(msg, out)
}

/// Decodes one complete frame, with or without its trailing `0x00`,
/// in place (`frame` is overwritten).
///
/// Checks, in order: COBS and length ([`Error::Malformed`]), the CRC
/// ([`Error::Crc`]), the version byte ([`Error::Version`]), the body
/// ([`Error::Decode`]) and that nothing follows it
/// ([`Error::TrailingBytes`]). Never panics.
pub fn decode_frame<T: DeserializeOwned>(frame: &mut [u8]) -> Result<T> {
    let body = frame_body(frame)?;
    let (msg, rest) = postcard::take_from_bytes::<T>(body).map_err(Error::Decode)?;
    if rest.is_empty() {
        Ok(msg)
    } else {
        Err(Error::TrailingBytes)
    }
}

/// The checked postcard body of one complete frame (COBS decoded in
/// place, CRC and version checked).
fn frame_body(frame: &mut [u8]) -> Result<&[u8]> {
    let end = match frame.last() {
        Some(0x00) => frame.len() - 1,
        _ => frame.len(),
    };
    let frame = &mut frame[..end];
    if frame.is_empty() || frame.contains(&0x00) {
        return Err(Error::Malformed);
    }
    let raw_len = cobs::decode_in_place_report(frame)
        .map_err(|_| Error::Malformed)?
        .frame_size();
    let raw = frame.get(..raw_len).ok_or(Error::Malformed)?;
    let (covered, crc) = raw.split_last_chunk::<CRC_LEN>().ok_or(Error::Malformed)?;
    let (&version, body) = covered.split_first().ok_or(Error::Malformed)?;
    if checksum(covered) != u32::from_le_bytes(*crc) {
        return Err(Error::Crc);
    }
    if version != PROTOCOL_VERSION {
        return Err(Error::Version { got: version });
    }
    Ok(body)
}

/// Decodes one complete frame holding a [`HostMsg`] (see [`decode_frame`]).
pub fn decode_host(frame: &mut [u8]) -> Result<HostMsg> {
    decode_frame(frame)
}

/// Decodes one complete frame holding a [`HostMsg`] into `slot`, as
/// [`decode_host`] does but writing the large payloads (a step's
/// detections, a batch of landmarks, waypoints or segments) in place
/// rather than building the message on the stack and returning it by
/// value ([`crate::in_place`]). The same checks, the same message, the
/// same errors; on an error `slot` holds some message, partly
/// overwritten.
///
/// ```
/// use hil_protocol::{decode_host_into, encode_host, HostMsg, MAX_FRAME_LEN};
/// let mut buf = [0u8; MAX_FRAME_LEN];
/// let n = encode_host(&HostMsg::RequestParticles { seq: 9 }, &mut buf).unwrap();
/// let mut slot = HostMsg::Reset;
/// decode_host_into(&mut buf[..n], &mut slot).unwrap();
/// assert_eq!(slot, HostMsg::RequestParticles { seq: 9 });
/// ```
pub fn decode_host_into(frame: &mut [u8], slot: &mut HostMsg) -> Result<()> {
    let body = frame_body(frame)?;
    crate::in_place::decode_host_body_into(body, slot)
}

/// Decodes one complete frame holding a [`DeviceMsg`] (see
/// [`decode_frame`]).
pub fn decode_device(frame: &mut [u8]) -> Result<DeviceMsg> {
    decode_frame(frame)
}
