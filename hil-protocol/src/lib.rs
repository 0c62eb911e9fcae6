//! # hil-protocol
//!
//! The wire protocol between `host-sim` (the world) and the localization
//! firmware, for hardware-in-the-loop runs. See `SPEC.md`.
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]

/// The protocol version this crate speaks.
pub const VERSION: u8 = 1;
