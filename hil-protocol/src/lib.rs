//! # hil-protocol
//!
//! The wire protocol between `host-sim` (the world) and the localization
//! firmware, for hardware-in-the-loop runs: typed messages in both
//! directions, serialised with postcard, protected by a CRC, versioned and
//! framed with COBS, with constant maximum frame sizes and a decoder that
//! never panics and resynchronises at the next frame.
//!
//! The crate promises:
//!
//! - **No std, no allocation.** Every message has a fixed capacity
//!   ([`heapless::Vec`]); encoding writes into a caller's buffer and the
//!   [`FrameAccumulator`] owns a `[u8; N]`.
//! - **Bounded frames.** No encoded frame is longer than [`MAX_FRAME_LEN`]
//!   bytes (delimiter included), so `FrameAccumulator<MAX_FRAME_LEN>` and a
//!   `[u8; MAX_FRAME_LEN]` transmit buffer hold any message.
//! - **A stable, specified layout.** `SPEC.md` gives every byte; golden-byte
//!   tests pin it. Any change to it bumps [`PROTOCOL_VERSION`].
//! - **Robust reception.** Garbage, truncated, corrupted or overlong frames
//!   yield a typed [`Error`] and the accumulator carries on at the next
//!   `0x00`; a corrupted frame is rejected by its CRC, not misread.
//!
//! The wire types are plain data (metres, radians, seconds, small integer
//! codes), separate from the firmware's domain types, as smoltcp separates a
//! `Repr` from a `Packet`; the firmware crate converts between the two.
//!
//! ```
//! use hil_protocol::{
//!     encode_host, FeedResult, FrameAccumulator, HostMsg, MAX_FRAME_LEN, PROTOCOL_VERSION,
//! };
//!
//! // Host side: encode into a transmit buffer.
//! let mut tx = [0u8; MAX_FRAME_LEN];
//! let hello = HostMsg::Hello { protocol_version: PROTOCOL_VERSION };
//! let n = encode_host(&hello, &mut tx).unwrap();
//! assert_eq!(tx[n - 1], 0x00); // every frame ends with the delimiter
//!
//! // Firmware side: feed whatever the UART delivered, in any chunks.
//! let mut rx = FrameAccumulator::<MAX_FRAME_LEN>::new();
//! let mut stream = [0x13, 0x37, 0x00].to_vec(); // line noise first
//! stream.extend_from_slice(&tx[..n]);
//! let mut window = &stream[..];
//! let mut got = None;
//! while !window.is_empty() {
//!     window = match rx.feed::<HostMsg>(window) {
//!         FeedResult::Consumed => break,
//!         FeedResult::Error { error: _, remaining } => remaining, // count it, go on
//!         FeedResult::Success { msg, remaining } => {
//!             got = Some(msg);
//!             remaining
//!         }
//!     };
//! }
//! assert_eq!(got, Some(hello));
//! ```
//!
//! # Contents
//!
//! - [`host`]: [`HostMsg`], what the host sends, and its parts.
//! - [`device`]: [`DeviceMsg`], what the firmware sends, and [`ErrorCode`].
//! - [`config`]: [`WireConfig`], the flat configuration record.
//! - [`frame`]: the frame layout, [`encode_host`], [`encode_device`],
//!   [`decode_frame`] and the size bounds.
//! - [`accumulator`]: [`FrameAccumulator`], the streaming receiver.
//! - [`in_place`]: decoding a [`HostMsg`] into a slot, without a copy of
//!   it on the stack ([`decode_host_into`],
//!   [`FrameAccumulator::feed_host_into`]).
//! - [`error`]: [`Error`] and [`Result`].
//! - [`size`]: the worst-case encoded sizes the bounds are built from.
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod accumulator;
pub mod config;
pub mod device;
pub mod error;
pub mod frame;
pub mod host;
pub mod in_place;
pub mod size;

pub use accumulator::{FeedResult, FrameAccumulator};
pub use config::{WireConfig, WireInit};
pub use device::PARTICLES_PER_CHUNK;
pub use device::{Arithmetic, DeviceMsg, ErrorCode, LinkStats, StepOutput};
pub use error::{Error, Result};
pub use frame::{
    checksum, decode_device, decode_frame, decode_host, decode_host_into, encode_device,
    encode_frame, encode_host, CRC_LEN, HEADER_LEN, MAX_DEVICE_FRAME_LEN, MAX_FRAME_LEN,
    MAX_HOST_FRAME_LEN, PROTOCOL_VERSION,
};
pub use host::{
    HostMsg, StepInput, WireDetection, WireLandmark, WirePlanHeader, WireSegment,
    DETECTIONS_PER_STEP, LANDMARKS_PER_MSG, SEGMENTS_PER_MSG, WAYPOINTS_PER_MSG,
};
