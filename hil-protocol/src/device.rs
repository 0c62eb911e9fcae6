//! What the firmware sends to the host.
//!
//! Every host message is answered by exactly one device message, except
//! [`HostMsg::RequestParticles`](crate::HostMsg::RequestParticles), which is
//! answered by as many [`DeviceMsg::Particles`] chunks as it takes (or one
//! [`DeviceMsg::Error`]).
//!
//! # Examples
//!
//! ```
//! use hil_protocol::{DeviceMsg, ErrorCode, StepOutput};
//! let err = DeviceMsg::Error { code: ErrorCode::OutOfOrder, detail: 7 };
//! assert_eq!(err.tag(), 5);
//! assert_eq!(ErrorCode::from_u8(ErrorCode::OutOfOrder.as_u8()), Some(ErrorCode::OutOfOrder));
//! let flags = StepOutput::FLAG_RESAMPLED | StepOutput::FLAG_PLAN_DONE;
//! assert_eq!(flags, 0b1001);
//! ```

use crate::size;
use core::fmt;
use heapless::Vec;
use serde::{Deserialize, Serialize};

/// Particles one [`DeviceMsg::Particles`] chunk carries at most.
pub const PARTICLES_PER_CHUNK: usize = 32;

/// A message from the firmware to the host.
///
/// The variant order is the wire tag (see [`DeviceMsg::tag`]) and is part
/// of the protocol: reordering, inserting or removing a variant bumps
/// [`crate::PROTOCOL_VERSION`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[allow(
    clippy::large_enum_variant,
    reason = "no allocator to box into: the message is fixed-capacity by design"
)]
pub enum DeviceMsg {
    /// Tag 0. Answers [`HostMsg::Hello`](crate::HostMsg::Hello): the
    /// firmware's version and the capacities it was built with.
    Hello {
        /// The version the firmware speaks.
        protocol_version: u8,
        /// Most particles the filter holds (`N`).
        particle_capacity: u32,
        /// Most landmarks the map holds (`L`).
        landmark_capacity: u16,
        /// Most waypoints or segments a plan holds (`W`).
        plan_capacity: u16,
        /// Most detections a step can carry.
        max_detections: u16,
        /// Boots since power-on (or since the counter's RAM was lost),
        /// from 1: a host that sees it change knows the board reset and
        /// must set it up again.
        boot: u32,
        /// The arithmetic the firmware's filter computes in: a host runs
        /// with the same (its in-process reference, `--arith`) or refuses.
        arith: Arithmetic,
    },
    /// Tag 1. The setup message with this tag was applied.
    Ack {
        /// The [`HostMsg::tag`](crate::HostMsg::tag) of the acknowledged
        /// message.
        what: u8,
    },
    /// Tag 2. Answers [`HostMsg::Step`](crate::HostMsg::Step).
    StepOutput(StepOutput),
    /// Tag 3. One chunk of a particle snapshot.
    Particles {
        /// The step the snapshot is of.
        seq: u32,
        /// Index of this chunk's first particle.
        offset: u32,
        /// Particles in the whole snapshot.
        total: u32,
        /// `[x, y, θ, log w]` per particle (metres, metres, radians, log
        /// of the normalised weight).
        particles: Vec<[f32; 4], PARTICLES_PER_CHUNK>,
    },
    /// Tag 4. Answers [`HostMsg::GetStats`](crate::HostMsg::GetStats).
    Stats(LinkStats),
    /// Tag 5. The host message was refused (nothing changed) or a frame
    /// was dropped.
    Error {
        /// What went wrong.
        code: ErrorCode,
        /// Diagnostic detail, per [`ErrorCode`] (0 if none).
        detail: u32,
    },
}

impl DeviceMsg {
    /// The wire tag: the variant's index, the first byte of its postcard
    /// encoding.
    pub const fn tag(&self) -> u8 {
        match self {
            DeviceMsg::Hello { .. } => 0,
            DeviceMsg::Ack { .. } => 1,
            DeviceMsg::StepOutput(_) => 2,
            DeviceMsg::Particles { .. } => 3,
            DeviceMsg::Stats(_) => 4,
            DeviceMsg::Error { .. } => 5,
        }
    }

    /// The longest postcard encoding of any device message, bytes.
    pub const MAX_WIRE_LEN: usize = size::TAG
        + size::max(
            size::max(
                size::U8 + 2 * size::U32 + 3 * size::U16 + size::TAG,
                size::max(size::U8, StepOutput::MAX_WIRE_LEN),
            ),
            size::max(
                3 * size::U32 + size::seq(PARTICLES_PER_CHUNK, 4 * size::F32),
                size::max(LinkStats::MAX_WIRE_LEN, size::TAG + size::U32),
            ),
        );
}

/// The arithmetic a firmware's filter computes in ([`DeviceMsg::Hello`]'s
/// `arith`): one byte on the wire, the variant's index.
///
/// Both compute the same algorithm; they differ in their bits, so a trace
/// is only comparable between peers of the same arithmetic.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Arithmetic {
    /// 0: IEEE `f32` (the firmware's `Float`).
    #[default]
    Float,
    /// 1: fixed point and integer kernels (the firmware's `Fixed`, for
    /// cores without an FPU).
    Fixed,
}

impl Arithmetic {
    /// The name on host-sim's command line (`--arith`).
    pub const fn name(self) -> &'static str {
        match self {
            Arithmetic::Float => "float",
            Arithmetic::Fixed => "fixed",
        }
    }
}

/// What one step did and decided.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct StepOutput {
    /// The [`StepInput::seq`](crate::StepInput::seq) this answers.
    pub seq: u32,
    /// The filter's estimate `[x, y, θ]` (metres, metres, radians).
    pub estimate: [f32; 3],
    /// Its covariance, upper triangle row by row: `[xx, xy, xθ, yy, yθ, θθ]`.
    pub cov: [f32; 6],
    /// Effective sample size after the update.
    pub n_eff: f32,
    /// The dead-reckoned pose `[x, y, θ]`.
    pub odometry: [f32; 3],
    /// Wheel speed set-points `[left, right]`, m/s.
    pub wheels: [f32; 2],
    /// The body command `[speed m/s, turn rate rad/s]` (after limits).
    pub command: [f32; 2],
    /// Detections the update used.
    pub used: u16,
    /// Detections the update rejected.
    pub rejected: u16,
    /// Tempering stages the update took.
    pub stages: u8,
    /// `FLAG_*` bits.
    pub flags: u8,
    /// Current waypoint or segment index (goals reached for a random plan).
    pub plan_index: u32,
    /// Host frames the firmware rejected since it started (CRC, decode,
    /// version, overlong).
    pub dropped_frames: u32,
    /// What the driving part of the step did (`app::DriveMode` code): 0
    /// tracking the plan, 1 scanning (turning in place to localise), 2
    /// guarding (turning back toward the map), 3 holding (plan done).
    pub drive_mode: u8,
    /// How long the step took on the target, as the target measures it
    /// (cycles on a board's DWT counter, instructions in QEMU, 0 where
    /// nothing measures): fixed 4 bytes little-endian, so the frame's
    /// length does not depend on it.
    #[serde(with = "postcard::fixint::le")]
    pub step_cycles: u32,
}

impl StepOutput {
    /// Bit 0: the filter resampled this step.
    pub const FLAG_RESAMPLED: u8 = 1 << 0;
    /// Bit 1: the filter reinitialised (lost track) this step.
    pub const FLAG_REINITIALISED: u8 = 1 << 1;
    /// Bit 2: the driver steered on the estimate (else on odometry).
    pub const FLAG_STEERED_ON_ESTIMATE: u8 = 1 << 2;
    /// Bit 3: the plan is finished (or idle).
    pub const FLAG_PLAN_DONE: u8 = 1 << 3;
    /// Bit 4: the host reported a sensor error this step.
    pub const FLAG_SENSOR_ERROR: u8 = 1 << 4;
    /// Bit 5: the filter considers itself localised (spread small and,
    /// for a camera, the lost test passing).
    pub const FLAG_LOCALISED: u8 = 1 << 5;

    /// Longest encoding, bytes.
    pub const MAX_WIRE_LEN: usize =
        size::U32 + 17 * size::F32 + 2 * size::U16 + 2 * size::U8 + 2 * size::U32 + size::U8 + 4;

    /// Whether every bit of `flag` is set in [`Self::flags`].
    pub const fn has(&self, flag: u8) -> bool {
        self.flags & flag == flag
    }
}

/// Link counters since the firmware started, and the deepest its stack
/// has been.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LinkStats {
    /// Frames decoded into a message.
    pub frames_ok: u32,
    /// Frames dropped for a bad CRC.
    pub crc_errors: u32,
    /// Frames dropped as malformed, undecodable or of another version.
    pub decode_errors: u32,
    /// Frames dropped for overflowing the receive buffer.
    pub overflows: u32,
    /// Steps refused for a sequence number out of order.
    pub out_of_order: u32,
    /// The stack's high-water mark since boot, bytes: how deep the
    /// firmware's stack has ever been (a board paints its stack at boot
    /// and finds where the paint ends); 0 where nothing measures it (the
    /// in-process node).
    pub stack_peak_bytes: u32,
}

impl LinkStats {
    /// Longest encoding, bytes.
    pub const MAX_WIRE_LEN: usize = 6 * size::U32;
}

/// Why the firmware refused a message, on the wire.
///
/// The code is one byte: the variant's index, which is also its
/// discriminant. New codes are appended (and bump the version). The
/// suggested `detail` of [`DeviceMsg::Error`] is noted per code; it is
/// diagnostic only.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
#[repr(u8)]
pub enum ErrorCode {
    /// A frame failed its CRC (detail 0).
    Crc = 0,
    /// A frame was malformed or its body not a message (detail 0).
    Decode = 1,
    /// A frame or Hello of another protocol version (detail: the version received).
    Version = 2,
    /// More landmarks, waypoints, segments or particles than fit (detail: the capacity).
    Capacity = 3,
    /// The configuration or a step's inputs were refused by validation (detail 0).
    InvalidConfig = 4,
    /// The map bounds or a landmark were refused (detail: index in the message).
    InvalidMap = 5,
    /// The plan or a waypoint or segment was refused (detail: index in the message).
    InvalidPlan = 6,
    /// A step or snapshot before a successful Reset (detail 0).
    NotReady = 7,
    /// A step or snapshot with an unexpected sequence number (detail: the expected seq).
    OutOfOrder = 8,
    /// A frame longer than the receive buffer was dropped (detail: the buffer size).
    FrameTooLong = 9,
    /// The firmware failed in a way the host cannot fix (detail: implementation-defined).
    Internal = 10,
}

impl ErrorCode {
    /// Every code, in wire order.
    pub const ALL: [ErrorCode; 11] = [
        ErrorCode::Crc,
        ErrorCode::Decode,
        ErrorCode::Version,
        ErrorCode::Capacity,
        ErrorCode::InvalidConfig,
        ErrorCode::InvalidMap,
        ErrorCode::InvalidPlan,
        ErrorCode::NotReady,
        ErrorCode::OutOfOrder,
        ErrorCode::FrameTooLong,
        ErrorCode::Internal,
    ];

    /// The code's byte.
    pub const fn as_u8(self) -> u8 {
        self as u8
    }

    /// The code with this byte, or `None` for an unknown one.
    pub const fn from_u8(code: u8) -> Option<ErrorCode> {
        if (code as usize) < Self::ALL.len() {
            Some(Self::ALL[code as usize])
        } else {
            None
        }
    }
}

impl fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ErrorCode::Crc => "CRC mismatch",
            ErrorCode::Decode => "undecodable frame",
            ErrorCode::Version => "protocol version mismatch",
            ErrorCode::Capacity => "capacity exceeded",
            ErrorCode::InvalidConfig => "invalid configuration",
            ErrorCode::InvalidMap => "invalid map",
            ErrorCode::InvalidPlan => "invalid plan",
            ErrorCode::NotReady => "not ready (no successful reset)",
            ErrorCode::OutOfOrder => "sequence number out of order",
            ErrorCode::FrameTooLong => "frame too long",
            ErrorCode::Internal => "internal error",
        })
    }
}
