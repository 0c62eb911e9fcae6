//! The hardware-in-the-loop node: the [`App`] behind `hil-protocol` frames.
//!
//! A [`HilNode`] takes the bytes a link delivered, decodes host messages
//! from them, applies each (configuration, map, plan, reset, step, snapshot,
//! statistics) and writes every answer frame to an [`embedded_io::Write`].
//! It is the whole firmware of a HIL board apart from the UART, and the
//! host's in-process (`sil`) target runs the very same code, so the only
//! difference between the two is the processor.
//!
//! By concern:
//!
//! - [`node`](HilNode): the message loop, its checks and its answers;
//! - [`step_app`]: the one path from a step's wire input to [`App::step`]
//!   and back to its wire output, which `host-sim --target direct` calls
//!   too;
//! - [`ReplayEncoders`], [`ReplaySensor`], [`ReplayMotors`]: the hardware
//!   traits played back from a step's recorded inputs;
//! - conversions between the wire types and the core's own:
//!   [`wire_config`] / [`app_config`], [`wire_landmark`] and the rest.
//!
//! Nothing that arrives over the wire can make the node panic: a frame that
//! fails its CRC or does not decode is answered with an error and changes
//! nothing, and every value is checked before it is used.
//!
//! # Examples
//!
//! ```
//! use firmware::hil::HilNode;
//! use hil_protocol::{decode_device, encode_host, DeviceMsg, HostMsg, MAX_FRAME_LEN, PROTOCOL_VERSION};
//!
//! let mut node: HilNode<64, 8, 8> = HilNode::new();
//! let mut frame = [0u8; MAX_FRAME_LEN];
//! let n = encode_host(&HostMsg::Hello { protocol_version: PROTOCOL_VERSION }, &mut frame).unwrap();
//! let mut answer = std::vec::Vec::new();
//! node.receive(&frame[..n], &mut answer).unwrap();
//! match decode_device(&mut answer).unwrap() {
//!     DeviceMsg::Hello { particle_capacity, .. } => assert_eq!(particle_capacity, 64),
//!     other => panic!("{other:?}"),
//! }
//! ```

mod adapter;
#[cfg(feature = "fuzz")]
pub mod fuzz;
mod node;
mod replay;
mod wire;

pub use adapter::step_app;
pub use node::{HilNode, INVALID_MOTION};
pub use replay::{ReplayEncoders, ReplayMotors, ReplaySensor};
pub use wire::{
    app_config, arithmetic, detection, landmark, plan_index, wire_config, wire_detection,
    wire_landmark, wire_output, wire_segment,
};

#[cfg(doc)]
use crate::app::App;

#[cfg(test)]
mod tests;
