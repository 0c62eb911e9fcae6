//! What the host (the world) sends to the firmware.
//!
//! A run is set up message by message — [`HostMsg::Hello`],
//! [`HostMsg::Configure`], the map ([`HostMsg::ClearMap`] then
//! [`HostMsg::AddLandmarks`]), the plan ([`HostMsg::SetPlan`] then
//! [`HostMsg::AddWaypoints`] or [`HostMsg::AddSegments`]) and
//! [`HostMsg::Reset`] — and then driven one [`HostMsg::Step`] at a time.
//! Long lists travel in chunks of a fixed capacity so that every message,
//! and so every frame, has a constant bound.
//!
//! # Examples
//!
//! ```
//! use hil_protocol::{HostMsg, StepInput, WireDetection};
//! let mut step = StepInput {
//!     seq: 1,
//!     dt_s: 0.1,
//!     left_ticks: 120,
//!     right_ticks: 118,
//!     sensor_error: None,
//!     detections: Default::default(),
//! };
//! step.detections
//!     .push(WireDetection { bearing_rad: 0.25, class: 0, landmark_id: Some(3) })
//!     .unwrap();
//! let msg = HostMsg::Step(step);
//! assert_eq!(msg.tag(), 8);
//! ```

use crate::config::WireConfig;
use crate::size;
use heapless::Vec;
use serde::{Deserialize, Serialize};

/// Landmarks one [`HostMsg::AddLandmarks`] carries at most.
pub const LANDMARKS_PER_MSG: usize = 32;
/// Waypoints one [`HostMsg::AddWaypoints`] carries at most.
pub const WAYPOINTS_PER_MSG: usize = 32;
/// Segments one [`HostMsg::AddSegments`] carries at most.
pub const SEGMENTS_PER_MSG: usize = 32;
/// Detections one [`StepInput`] carries at most (the firmware's
/// `hal::MAX_DETECTIONS`).
pub const DETECTIONS_PER_STEP: usize = 64;

/// A message from the host to the firmware.
///
/// The variant order is the wire tag (see [`HostMsg::tag`]) and is part of
/// the protocol: reordering, inserting or removing a variant bumps
/// [`crate::PROTOCOL_VERSION`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[allow(
    clippy::large_enum_variant,
    reason = "no allocator to box into: the message is fixed-capacity by design"
)]
pub enum HostMsg {
    /// Tag 0. Opens a session; the firmware answers with
    /// [`DeviceMsg::Hello`](crate::DeviceMsg::Hello).
    Hello {
        /// The version the host speaks ([`crate::PROTOCOL_VERSION`]).
        protocol_version: u8,
    },
    /// Tag 1. Replaces the whole configuration; takes effect at the next
    /// [`HostMsg::Reset`].
    Configure(WireConfig),
    /// Tag 2. Empties the map and sets its bounds.
    ClearMap {
        /// `[min_x, max_x, min_y, max_y]`, metres.
        bounds: [f32; 4],
    },
    /// Tag 3. Puts landmarks into the map from index `first` on (all or
    /// none). A batch starting at the map's length appends; one that
    /// repeats the landmarks already at `first..` (a retransmission, a
    /// duplicated frame) is acknowledged again and changes nothing.
    AddLandmarks {
        /// Map index of the batch's first landmark.
        first: u16,
        /// The landmarks, in order.
        landmarks: Vec<WireLandmark, LANDMARKS_PER_MSG>,
    },
    /// Tag 4. Starts a new plan; waypoints or segments follow in
    /// [`HostMsg::AddWaypoints`] / [`HostMsg::AddSegments`].
    SetPlan(WirePlanHeader),
    /// Tag 5. Puts waypoints into a [`WirePlanHeader::Waypoints`] plan from
    /// index `first` on, as [`HostMsg::AddLandmarks`] does landmarks.
    AddWaypoints {
        /// Plan index of the batch's first waypoint.
        first: u16,
        /// `[x, y]` in metres, in order.
        points: Vec<[f32; 2], WAYPOINTS_PER_MSG>,
    },
    /// Tag 6. Puts segments into a [`WirePlanHeader::Commands`] plan from
    /// index `first` on, as [`HostMsg::AddLandmarks`] does landmarks.
    AddSegments {
        /// Plan index of the batch's first segment.
        first: u16,
        /// The segments, in order.
        segments: Vec<WireSegment, SEGMENTS_PER_MSG>,
    },
    /// Tag 7. Starts (or restarts) the run from the configuration, map and
    /// plan: reseeds, initialises the particles, restarts odometry and the
    /// plan. The next [`HostMsg::Step`] has `seq` 1.
    Reset,
    /// Tag 8. One control step: what the sensors read.
    Step(StepInput),
    /// Tag 9. Asks for the particles after step `seq`, answered by
    /// [`DeviceMsg::Particles`](crate::DeviceMsg::Particles) chunks.
    RequestParticles {
        /// The step the snapshot is for (the last executed step).
        seq: u32,
    },
    /// Tag 10. Asks for the link counters, answered by
    /// [`DeviceMsg::Stats`](crate::DeviceMsg::Stats).
    GetStats,
    /// Tag 11. Reboots the board: acknowledged, then a system reset (the
    /// firmware comes back unconfigured, its `Hello` with the next
    /// `boot`). What a board that browns out or is reset by hand does,
    /// on demand, so a run can be tested through it.
    Reboot,
}

impl HostMsg {
    /// The wire tag: the variant's index, the first byte of its postcard
    /// encoding. [`DeviceMsg::Ack`](crate::DeviceMsg::Ack) names the
    /// acknowledged message by it.
    pub const fn tag(&self) -> u8 {
        match self {
            HostMsg::Hello { .. } => 0,
            HostMsg::Configure(_) => 1,
            HostMsg::ClearMap { .. } => 2,
            HostMsg::AddLandmarks { .. } => 3,
            HostMsg::SetPlan(_) => 4,
            HostMsg::AddWaypoints { .. } => 5,
            HostMsg::AddSegments { .. } => 6,
            HostMsg::Reset => 7,
            HostMsg::Step(_) => 8,
            HostMsg::RequestParticles { .. } => 9,
            HostMsg::GetStats => 10,
            HostMsg::Reboot => 11,
        }
    }

    /// The longest postcard encoding of any host message, bytes.
    pub const MAX_WIRE_LEN: usize = size::TAG
        + size::max(
            size::max(
                size::max(size::U8, WireConfig::MAX_WIRE_LEN),
                size::max(
                    4 * size::F32,
                    size::U16 + size::seq(LANDMARKS_PER_MSG, WireLandmark::MAX_WIRE_LEN),
                ),
            ),
            size::max(
                size::max(
                    WirePlanHeader::MAX_WIRE_LEN,
                    size::U16 + size::seq(WAYPOINTS_PER_MSG, 2 * size::F32),
                ),
                size::max(
                    size::U16 + size::seq(SEGMENTS_PER_MSG, WireSegment::MAX_WIRE_LEN),
                    size::max(StepInput::MAX_WIRE_LEN, size::U32),
                ),
            ),
        );
}

/// A landmark: a point with an id and a class.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct WireLandmark {
    /// Identifier, unique within the map.
    pub id: u16,
    /// x position, metres.
    pub x: f32,
    /// y position, metres.
    pub y: f32,
    /// Class code: 0 red, 1 blue, 2 cyan (`firmware::map::Class::code`).
    pub class: u8,
}

impl WireLandmark {
    /// Longest encoding, bytes.
    pub const MAX_WIRE_LEN: usize = size::U16 + 2 * size::F32 + size::U8;
}

/// What kind of plan the driver follows.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum WirePlanHeader {
    /// Tag 0. Stand still.
    Idle,
    /// Tag 1. Random waypoints inside the map bounds shrunk by `margin_m`.
    Random {
        /// Distance kept from the map bounds, metres.
        margin_m: f32,
        /// Seed of the driver's own generator.
        seed: u64,
    },
    /// Tag 2. Waypoints, sent next in [`HostMsg::AddWaypoints`].
    Waypoints,
    /// Tag 3. Open-loop segments, sent next in [`HostMsg::AddSegments`].
    Commands,
}

impl WirePlanHeader {
    /// Longest encoding, bytes.
    pub const MAX_WIRE_LEN: usize = size::TAG + size::F32 + size::U64;
}

/// An open-loop command segment.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct WireSegment {
    /// Forward speed, m/s.
    pub speed_mps: f32,
    /// Turn rate, rad/s.
    pub turn_rate_rps: f32,
    /// How long to hold it, seconds.
    pub duration_s: f32,
}

impl WireSegment {
    /// Longest encoding, bytes.
    pub const MAX_WIRE_LEN: usize = 3 * size::F32;
}

/// What the sensors read in one step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct StepInput {
    /// Step number since [`HostMsg::Reset`], starting at 1 and increasing
    /// by one (wrapping); echoed in the answer.
    pub seq: u32,
    /// Length of the step, seconds.
    pub dt_s: f32,
    /// Cumulative left encoder count, ticks (wraps around `i32`).
    pub left_ticks: i32,
    /// Cumulative right encoder count, ticks (wraps around `i32`).
    pub right_ticks: i32,
    /// The bearing sensor's error this step, if it failed (then
    /// `detections` is empty). Codes follow `firmware::hal::ErrorKind`:
    /// 0 timeout, 1 bus, 2 overrun, 3 invalid data, 4 not ready, 5 other;
    /// unknown codes count as "other".
    pub sensor_error: Option<u8>,
    /// What the bearing sensor saw.
    pub detections: Vec<WireDetection, DETECTIONS_PER_STEP>,
}

impl StepInput {
    /// Longest encoding, bytes.
    pub const MAX_WIRE_LEN: usize = size::U32
        + size::F32
        + 2 * size::I32
        + size::option(size::U8)
        + size::seq(DETECTIONS_PER_STEP, WireDetection::MAX_WIRE_LEN);
}

/// One landmark seen by the bearing sensor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct WireDetection {
    /// Bearing relative to the robot's heading, radians,
    /// counter-clockwise positive.
    pub bearing_rad: f32,
    /// Class code the sensor saw: 0 red, 1 blue, 2 cyan.
    pub class: u8,
    /// The landmark's id, where the sensor recognises landmarks.
    pub landmark_id: Option<u16>,
}

impl WireDetection {
    /// Longest encoding, bytes.
    pub const MAX_WIRE_LEN: usize = size::F32 + size::U8 + size::option(size::U16);
}
