//! The fuzz campaign's entry points: what `fuzz/fuzz_targets/*` hand their
//! input to, and what `tests/tests/fuzz_corpus.rs` feeds every committed
//! corpus file through on stable Rust, so the corpus is a regression suite.
//!
//! Each function takes arbitrary bytes and **panics when a property
//! fails** (that is how a fuzzer sees a failure); nothing else here may
//! panic. Behind the `fuzz` feature: no board links it.
//!
//! - [`hil_node`]: bytes, in chunks the first byte chooses, into a
//!   configured [`HilNode`]; every answer must be a well-formed frame
//!   (the fuzz target sets the node up once, [`configured_node`], and
//!   feeds a clone of it per input, [`hil_node_from`]).
//! - [`host_frames`]: bytes into the frame accumulator the node decodes
//!   with; every message decoded must encode again and decode to itself,
//!   and decoding into a slot (the node's decoder) must agree with
//!   decoding by value, message for message and error for error.
//! - [`config`]: bytes as the postcard body of a [`WireConfig`]; whatever
//!   decodes and passes [`AppConfig::validate`] must configure a node that
//!   then sets up and steps without panicking and answers in frames.
//!
//! # Examples
//!
//! ```
//! firmware::hil::fuzz::hil_node(b"\x07garbage\x00more");
//! firmware::hil::fuzz::host_frames(&[0, 1, 2, 0, 0xff]);
//! firmware::hil::fuzz::config(&[0; 40]);
//! ```

use super::{app_config, wire_config, HilNode};
use crate::app::AppConfig;
use hil_protocol::{
    decode_host, encode_host, DeviceMsg, FeedResult, FrameAccumulator, HostMsg, StepInput,
    WireConfig, WireDetection, WireLandmark, WirePlanHeader, MAX_FRAME_LEN,
};

/// The node the targets drive: small, so a run is fast.
pub type FuzzNode = HilNode<16, 8, 8>;

/// An answer sink that decodes everything the node writes and panics on
/// the first frame that is not a well-formed [`DeviceMsg`].
#[derive(Default)]
pub struct AnswerCheck {
    rx: FrameAccumulator<MAX_FRAME_LEN>,
    /// Answers decoded.
    pub answers: u32,
}

impl embedded_io::ErrorType for AnswerCheck {
    type Error = core::convert::Infallible;
}

impl embedded_io::Write for AnswerCheck {
    fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
        let mut window = buf;
        loop {
            window = match self.rx.feed::<DeviceMsg>(window) {
                FeedResult::Consumed => break,
                FeedResult::Success { remaining, .. } => {
                    self.answers += 1;
                    remaining
                }
                FeedResult::Error { error, .. } => panic!("malformed answer frame: {error:?}"),
            };
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

fn send(node: &mut FuzzNode, msg: &HostMsg, out: &mut AnswerCheck) {
    let mut buf = [0u8; MAX_FRAME_LEN];
    if let Ok(n) = encode_host(msg, &mut buf) {
        let before = out.answers;
        let Ok(()) = node.receive(&buf[..n], out);
        assert_eq!(out.answers, before + 1, "a frame drew no answer");
    }
}

/// Sets `node` up with `cfg`, a four-landmark map and an idle plan.
fn set_up(node: &mut FuzzNode, cfg: WireConfig, out: &mut AnswerCheck) {
    send(node, &HostMsg::Configure(cfg), out);
    send(
        node,
        &HostMsg::ClearMap {
            bounds: [-10.0, 10.0, -10.0, 10.0],
        },
        out,
    );
    let mut landmarks = heapless::Vec::new();
    for i in 0..4u16 {
        let _ = landmarks.push(WireLandmark {
            id: i,
            x: f32::from(i) * 2.0 - 3.0,
            y: 3.0 - f32::from(i),
            class: (i % 3) as u8,
        });
    }
    send(
        node,
        &HostMsg::AddLandmarks {
            first: 0,
            landmarks,
        },
        out,
    );
    send(node, &HostMsg::SetPlan(WirePlanHeader::Idle), out);
    send(node, &HostMsg::Reset, out);
}

fn default_config() -> WireConfig {
    wire_config(&AppConfig {
        particles: 16,
        ..AppConfig::default()
    })
}

/// The node [`hil_node`] feeds: configured (16 particles), a four-landmark
/// map, an idle plan, reset, ready to step.
pub fn configured_node() -> FuzzNode {
    let mut node = FuzzNode::new();
    set_up(&mut node, default_config(), &mut AnswerCheck::default());
    node
}

/// Arbitrary bytes, in chunks of the first byte's size, into a configured
/// node: it must not panic, and every answer must decode.
///
/// The same as [`hil_node_from`] a fresh [`configured_node`].
pub fn hil_node(data: &[u8]) {
    hil_node_from(&configured_node(), data);
}

/// [`hil_node`] on a clone of `base` (a [`configured_node`]): what the
/// fuzz target calls, setting the node up once rather than per input.
pub fn hil_node_from(base: &FuzzNode, data: &[u8]) {
    let Some((&chunk, bytes)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(chunk).max(1);
    let mut node = base.clone();
    let mut out = AnswerCheck::default();
    for piece in bytes.chunks(chunk) {
        let Ok(()) = node.receive(piece, &mut out);
    }
}

/// Arbitrary bytes into the node's frame accumulator: every message that
/// decodes must encode again and decode from that to itself, and the
/// decoder the node uses (into a slot, [`FrameAccumulator::feed_host_into`])
/// must give what decoding by value gives, message or error.
pub fn host_frames(data: &[u8]) {
    let mut rx = FrameAccumulator::<MAX_FRAME_LEN>::new();
    let mut rx_into = FrameAccumulator::<MAX_FRAME_LEN>::new();
    let mut slot = HostMsg::Reset;
    let mut window = data;
    loop {
        let by_value = rx.feed::<HostMsg>(window);
        let in_place = rx_into.feed_host_into(window, &mut slot);
        window = match (by_value, in_place) {
            (FeedResult::Consumed, FeedResult::Consumed) => break,
            (
                FeedResult::Success { msg, remaining },
                FeedResult::Success {
                    remaining: after, ..
                },
            ) => {
                assert_eq!(
                    remaining.len(),
                    after.len(),
                    "the decoders split differently"
                );
                assert_eq!(
                    encoded(&msg),
                    encoded(&slot),
                    "decoding into a slot gave another message"
                );
                round_trip(&msg);
                remaining
            }
            (
                FeedResult::Error { error, remaining },
                FeedResult::Error {
                    error: other,
                    remaining: after,
                },
            ) => {
                assert_eq!(
                    remaining.len(),
                    after.len(),
                    "the decoders split differently"
                );
                assert_eq!(error, other, "the decoders refuse differently");
                remaining
            }
            (a, b) => panic!("by value {a:?}, into a slot {b:?}"),
        };
    }
}

/// A message's frame (NaN floats compare unequal: compare encodings).
fn encoded(msg: &HostMsg) -> ([u8; MAX_FRAME_LEN], usize) {
    let mut buf = [0u8; MAX_FRAME_LEN];
    match encode_host(msg, &mut buf) {
        Ok(n) => (buf, n),
        Err(e) => panic!("a decoded message does not encode: {e:?}"),
    }
}

/// A decoded message encodes again and decodes from that to itself.
fn round_trip(msg: &HostMsg) {
    let (mut buf, n) = encoded(msg);
    match decode_host(&mut buf[..n]) {
        Ok(again) => {
            let (a, m) = encoded(&again);
            let (b, k) = encoded(msg);
            assert_eq!(a[..m], b[..k], "the round trip changed the message");
        }
        Err(e) => panic!("a re-encoded message does not decode: {e:?}"),
    }
}

/// Arbitrary bytes as a [`WireConfig`]'s postcard body: a configuration
/// the firmware accepts must run set-up and three steps without a panic.
pub fn config(data: &[u8]) {
    let Ok((wire, _)) = postcard::take_from_bytes::<WireConfig>(data) else {
        return;
    };
    if let Some(c) = app_config(&wire) {
        // The conversion is lossless both ways for what it accepts.
        assert!(
            app_config(&wire_config(&c)).is_some(),
            "a configuration does not convert back"
        );
    }
    let mut node = FuzzNode::new();
    let mut out = AnswerCheck::default();
    set_up(&mut node, wire, &mut out);
    for seq in 1..=3u32 {
        let mut detections = heapless::Vec::new();
        for (i, b) in [0.3f32, -1.2, 2.5].iter().enumerate() {
            let _ = detections.push(WireDetection {
                bearing_rad: *b,
                class: (i % 3) as u8,
                landmark_id: Some(i as u16),
            });
        }
        let step = StepInput {
            seq,
            dt_s: 0.1,
            left_ticks: 40 * seq as i32,
            right_ticks: 38 * seq as i32,
            sensor_error: None,
            detections,
        };
        send(&mut node, &HostMsg::Step(step), &mut out);
    }
}
