//! The camera's detection frame: constants, [`encode_frame`] and
//! [`decode_frame`] (the byte layout is in `SENSOR_FORMAT.md`).
//!
//! ```text
//! A5 5A | len | seq | count | count × (bearing i16 LE, class u8, id u16 LE) | crc u16 LE
//! ```
//!
//! `len` counts the bytes from `seq` through the last detection
//! (`2 + 5 · count`); the CRC is CRC-16/IBM-3740 (poly 0x1021, init 0xFFFF,
//! no reflection, no final XOR; "CCITT-FALSE") over `len` through the last
//! detection, sent little-endian.
//!
//! # Examples
//!
//! ```
//! use firmware::hal::Detection;
//! use firmware::map::Class;
//! use robot_drivers::sensor::frame::{decode_frame, encode_frame, MAX_FRAME_LEN};
//!
//! let dets = [Detection::with_id(0.5, Class::Red, 7), Detection::by_class(-1.25, Class::Cyan)];
//! let mut buf = [0u8; MAX_FRAME_LEN];
//! let n = encode_frame(42, &dets, &mut buf).unwrap();
//! assert_eq!(n, 3 + 2 + 2 * 5 + 2);
//! let (frame, used) = decode_frame(&buf[..n]).unwrap();
//! assert_eq!((frame.seq, used), (42, n));
//! assert_eq!(frame.detections[0].landmark_id, Some(7));
//! assert_eq!(frame.detections[1].bearing_rad, -1.25);
//! ```

use crc::{Crc, CRC_16_IBM_3740};
use firmware::hal::Detection;
use firmware::map::Class;
use heapless::Vec;

/// The two bytes every frame starts with.
pub const SYNC: [u8; 2] = [0xA5, 0x5A];
/// Sync bytes and the length byte.
pub const HEADER_LEN: usize = 3;
/// `seq` and `count`, the fixed part of the body.
pub const BODY_FIXED_LEN: usize = 2;
/// Bytes of one detection record.
pub const DETECTION_LEN: usize = 5;
/// Bytes of the CRC.
pub const CRC_LEN: usize = 2;
/// The most detections one frame carries.
pub const MAX_FRAME_DETECTIONS: usize = 48;
/// The largest `len` byte.
pub const MAX_BODY_LEN: usize = BODY_FIXED_LEN + MAX_FRAME_DETECTIONS * DETECTION_LEN;
/// The largest frame, bytes.
pub const MAX_FRAME_LEN: usize = HEADER_LEN + MAX_BODY_LEN + CRC_LEN;
/// The smallest frame (no detections), bytes.
pub const MIN_FRAME_LEN: usize = HEADER_LEN + BODY_FIXED_LEN + CRC_LEN;
/// Bearings are sent in units of 1e-4 rad: the wire value over this.
pub const BEARING_UNITS_PER_RAD: f32 = 10_000.0;
/// The largest bearing magnitude on the wire (π rad, rounded up).
pub const MAX_BEARING_RAW: i16 = 31_416;
/// The landmark id that means "not recognised".
pub const NO_ID: u16 = 0xFFFF;

/// The frame's CRC: CRC-16/IBM-3740 ("CCITT-FALSE").
pub const CRC: Crc<u16> = Crc::<u16>::new(&CRC_16_IBM_3740);

/// The detections of one frame.
pub type FrameDetections = Vec<Detection, MAX_FRAME_DETECTIONS>;

/// One decoded frame.
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Frame {
    /// The camera's frame counter (wraps at 256).
    pub seq: u8,
    /// The detections of a known class, in frame order.
    pub detections: FrameDetections,
    /// Detections left out because their class code is not one of the
    /// core's [`Class`]es (a colour the map does not use).
    pub unknown_class: u8,
}

/// Why bytes are not a valid frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum FrameError {
    /// Fewer bytes than the frame needs (only from [`decode_frame`]; the
    /// streaming parser waits for more instead).
    Incomplete,
    /// The bytes do not start with [`SYNC`].
    Sync,
    /// The length byte is not `2 + 5·k` for `k <= MAX_FRAME_DETECTIONS`.
    Length(u8),
    /// The CRC does not match.
    Crc,
    /// The CRC does not match and the start of another frame lies inside
    /// this one: it was cut short (only from the streaming parser).
    Truncated,
    /// The CRC matches but `count` disagrees with `len`.
    Count,
    /// The CRC matches but a bearing is beyond ±π.
    Bearing,
}

impl core::fmt::Display for FrameError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FrameError::Incomplete => f.write_str("incomplete frame"),
            FrameError::Sync => f.write_str("no sync bytes"),
            FrameError::Length(l) => write!(f, "invalid length byte {l}"),
            FrameError::Crc => f.write_str("CRC mismatch"),
            FrameError::Truncated => f.write_str("frame cut short by the next one"),
            FrameError::Count => f.write_str("detection count disagrees with length"),
            FrameError::Bearing => f.write_str("bearing beyond ±π"),
        }
    }
}

/// Why detections could not be encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum EncodeError {
    /// More than [`MAX_FRAME_DETECTIONS`].
    TooMany,
    /// The output buffer is smaller than the frame.
    BufferTooSmall,
    /// A bearing is not finite or is beyond ±π.
    Bearing,
    /// A landmark id is [`NO_ID`], which means "none".
    ReservedId,
}

/// Whether `len` is a valid length byte.
pub const fn valid_body_len(len: u8) -> bool {
    let len = len as usize;
    len >= BODY_FIXED_LEN && len <= MAX_BODY_LEN && (len - BODY_FIXED_LEN) % DETECTION_LEN == 0
}

/// The whole frame's length for a valid length byte.
pub const fn frame_len(len: u8) -> usize {
    HEADER_LEN + len as usize + CRC_LEN
}

/// The wire value of a bearing, or `None` if it is not finite or beyond ±π.
pub fn bearing_to_raw(bearing_rad: f32) -> Option<i16> {
    if !bearing_rad.is_finite() {
        return None;
    }
    let raw = libm::roundf(bearing_rad * BEARING_UNITS_PER_RAD);
    if raw > f32::from(MAX_BEARING_RAW) || raw < -f32::from(MAX_BEARING_RAW) {
        return None;
    }
    Some(raw as i16)
}

/// The bearing of a wire value, radians (the correctly rounded `raw / 10⁴`).
pub fn raw_to_bearing(raw: i16) -> f32 {
    f32::from(raw) / BEARING_UNITS_PER_RAD
}

/// Encodes one frame into `out`; returns its length.
pub fn encode_frame(
    seq: u8,
    detections: &[Detection],
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    if detections.len() > MAX_FRAME_DETECTIONS {
        return Err(EncodeError::TooMany);
    }
    let body = BODY_FIXED_LEN + detections.len() * DETECTION_LEN;
    let total = HEADER_LEN + body + CRC_LEN;
    let Some(out) = out.get_mut(..total) else {
        return Err(EncodeError::BufferTooSmall);
    };
    out[..2].copy_from_slice(&SYNC);
    out[2] = body as u8;
    out[3] = seq;
    out[4] = detections.len() as u8;
    for (d, rec) in detections
        .iter()
        .zip(out[HEADER_LEN + BODY_FIXED_LEN..].chunks_exact_mut(DETECTION_LEN))
    {
        let raw = bearing_to_raw(d.bearing_rad).ok_or(EncodeError::Bearing)?;
        let id = match d.landmark_id {
            Some(NO_ID) => return Err(EncodeError::ReservedId),
            Some(id) => id,
            None => NO_ID,
        };
        rec[..2].copy_from_slice(&raw.to_le_bytes());
        rec[2] = d.class.code();
        rec[3..].copy_from_slice(&id.to_le_bytes());
    }
    let crc = CRC.checksum(&out[2..HEADER_LEN + body]);
    out[HEADER_LEN + body..].copy_from_slice(&crc.to_le_bytes());
    Ok(total)
}

/// Checks the CRC of a complete candidate frame (`bytes` is exactly
/// `frame_len(bytes[2])` long, sync and length already checked).
pub(crate) fn crc_ok(bytes: &[u8]) -> bool {
    let split = bytes.len().saturating_sub(CRC_LEN);
    let (data, crc) = bytes.split_at(split);
    match (data.get(2..), crc) {
        (Some(data), [lo, hi]) => CRC.checksum(data) == u16::from_le_bytes([*lo, *hi]),
        _ => false,
    }
}

/// Decodes the body of a frame whose sync, length and CRC are good.
pub(crate) fn decode_body(bytes: &[u8]) -> Result<Frame, FrameError> {
    let (Some(&len), Some(&seq), Some(&count)) = (bytes.get(2), bytes.get(3), bytes.get(4)) else {
        return Err(FrameError::Incomplete);
    };
    let n = usize::from(count);
    if BODY_FIXED_LEN + n * DETECTION_LEN != usize::from(len) {
        return Err(FrameError::Count);
    }
    let records = bytes
        .get(HEADER_LEN + BODY_FIXED_LEN..HEADER_LEN + usize::from(len))
        .ok_or(FrameError::Incomplete)?;
    let mut frame = Frame {
        seq,
        ..Frame::default()
    };
    for rec in records.chunks_exact(DETECTION_LEN) {
        let raw = i16::from_le_bytes([rec[0], rec[1]]);
        if !(-MAX_BEARING_RAW..=MAX_BEARING_RAW).contains(&raw) {
            return Err(FrameError::Bearing);
        }
        let id = u16::from_le_bytes([rec[3], rec[4]]);
        let Some(class) = Class::from_u8(rec[2]) else {
            frame.unknown_class = frame.unknown_class.saturating_add(1);
            continue;
        };
        let d = Detection {
            bearing_rad: raw_to_bearing(raw),
            class,
            landmark_id: (id != NO_ID).then_some(id),
        };
        // Cannot fail: at most MAX_FRAME_DETECTIONS records fit in `len`.
        let _ = frame.detections.push(d);
    }
    Ok(frame)
}

/// Decodes the frame at the start of `bytes`; returns it and its length.
///
/// Bytes after the frame are ignored. For a stream, with garbage and frames
/// split across reads, use [`super::parser::FrameParser`].
pub fn decode_frame(bytes: &[u8]) -> Result<(Frame, usize), FrameError> {
    match bytes {
        [] | [_] => return Err(FrameError::Incomplete),
        [a, b, ..] if [*a, *b] != SYNC => return Err(FrameError::Sync),
        _ => {}
    }
    let Some(&len) = bytes.get(2) else {
        return Err(FrameError::Incomplete);
    };
    if !valid_body_len(len) {
        return Err(FrameError::Length(len));
    }
    let total = frame_len(len);
    let frame = bytes.get(..total).ok_or(FrameError::Incomplete)?;
    if !crc_ok(frame) {
        return Err(FrameError::Crc);
    }
    decode_body(frame).map(|f| (f, total))
}
