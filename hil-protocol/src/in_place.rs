//! Decoding a [`HostMsg`] into a slot the receiver owns, without a copy
//! of the message on the stack.
//!
//! `postcard::take_from_bytes::<HostMsg>` builds the message in serde's
//! generated visitors and returns it by value, layer by layer: on a
//! Cortex-M4F that decoder's frame is about 2.8 KB for an 800-byte
//! message. [`decode_host_body_into`] reads the same bytes with the same
//! postcard [`Deserializer`](postcard::Deserializer), but writes the large
//! variants' fields one by one into the slot (`StepInput`'s detections,
//! the landmark, waypoint and segment batches: element by element into
//! the slot's `heapless::Vec`), so what is on the stack is one element at
//! a time. The small variants (`Configure` is the largest, about 150 B)
//! are decoded by value as before and moved into the slot.
//!
//! It accepts exactly the bytes `decode_host` accepts, with the same
//! message and the same error: the sequence lengths go through postcard's
//! own `deserialize_seq`, a batch over capacity is refused with the error
//! `heapless`'s `Deserialize` gives, and an unknown tag with the one
//! serde's derive gives. `tests/fuzz.rs` and the `host_frames` fuzz target
//! hold the two decoders equal.
//!
//! On an error the slot holds some message, partly overwritten: use it
//! only after `Ok`.

use crate::error::{Error, Result};
use crate::host::{HostMsg, StepInput};
use core::fmt;
use core::marker::PhantomData;
use heapless::Vec;
use postcard::de_flavors::Slice;
use serde::de::{self, Deserialize, SeqAccess, Unexpected, Visitor};

type De<'de> = postcard::Deserializer<'de, Slice<'de>>;

/// Decodes the postcard body of a [`HostMsg`] (the frame's bytes between
/// its version byte and its CRC) into `slot`, large payloads in place.
/// Refuses bytes after the message ([`Error::TrailingBytes`]).
#[inline(never)]
pub fn decode_host_body_into(body: &[u8], slot: &mut HostMsg) -> Result<()> {
    let mut de = postcard::Deserializer::from_bytes(body);
    read_host(&mut de, slot).map_err(Error::Decode)?;
    let rest = de.finalize().map_err(Error::Decode)?;
    if rest.is_empty() {
        Ok(())
    } else {
        Err(Error::TrailingBytes)
    }
}

fn take<'de, T: Deserialize<'de>>(de: &mut De<'de>) -> postcard::Result<T> {
    T::deserialize(de)
}

/// The message's fields in postcard's order: the tag (a varint, as
/// postcard writes a variant index), then each field of the variant.
fn read_host<'de>(de: &mut De<'de>, slot: &mut HostMsg) -> postcard::Result<()> {
    let tag: u32 = take(de)?;
    match tag {
        0 => {
            *slot = HostMsg::Hello {
                protocol_version: take(de)?,
            }
        }
        1 => read_configure(de, slot)?,
        2 => *slot = HostMsg::ClearMap { bounds: take(de)? },
        3 => {
            let at: u16 = take(de)?;
            if !matches!(slot, HostMsg::AddLandmarks { .. }) {
                *slot = HostMsg::AddLandmarks {
                    first: 0,
                    landmarks: Vec::new(),
                };
            }
            if let HostMsg::AddLandmarks { first, landmarks } = slot {
                *first = at;
                read_seq(de, landmarks)?;
            }
        }
        4 => *slot = HostMsg::SetPlan(take(de)?),
        5 => {
            let at: u16 = take(de)?;
            if !matches!(slot, HostMsg::AddWaypoints { .. }) {
                *slot = HostMsg::AddWaypoints {
                    first: 0,
                    points: Vec::new(),
                };
            }
            if let HostMsg::AddWaypoints { first, points } = slot {
                *first = at;
                read_seq(de, points)?;
            }
        }
        6 => {
            let at: u16 = take(de)?;
            if !matches!(slot, HostMsg::AddSegments { .. }) {
                *slot = HostMsg::AddSegments {
                    first: 0,
                    segments: Vec::new(),
                };
            }
            if let HostMsg::AddSegments { first, segments } = slot {
                *first = at;
                read_seq(de, segments)?;
            }
        }
        7 => *slot = HostMsg::Reset,
        8 => {
            if !matches!(slot, HostMsg::Step(_)) {
                *slot = HostMsg::Step(StepInput {
                    seq: 0,
                    dt_s: 0.0,
                    left_ticks: 0,
                    right_ticks: 0,
                    sensor_error: None,
                    detections: Vec::new(),
                });
            }
            if let HostMsg::Step(s) = slot {
                s.seq = take(de)?;
                s.dt_s = take(de)?;
                s.left_ticks = take(de)?;
                s.right_ticks = take(de)?;
                s.sensor_error = take(de)?;
                read_seq(de, &mut s.detections)?;
            }
        }
        9 => *slot = HostMsg::RequestParticles { seq: take(de)? },
        10 => *slot = HostMsg::GetStats,
        11 => *slot = HostMsg::Reboot,
        _ => {
            // What serde's derived variant visitor answers.
            return Err(de::Error::invalid_value(
                Unexpected::Unsigned(u64::from(tag)),
                &"variant index 0 <= i < 12",
            ));
        }
    }
    Ok(())
}

/// A `Configure`'s [`WireConfig`](crate::WireConfig) (about 200 B), by
/// value as serde builds it, in a frame of its own: only a `Configure`
/// pays for its copies, not every frame's decoding.
#[inline(never)]
fn read_configure<'de>(de: &mut De<'de>, slot: &mut HostMsg) -> postcard::Result<()> {
    *slot = HostMsg::Configure(take(de)?);
    Ok(())
}

/// Reads a sequence into `vec` (emptied first), element by element, as
/// `heapless::Vec`'s own `Deserialize` does.
fn read_seq<'de, T: Deserialize<'de>, const N: usize>(
    de: &mut De<'de>,
    vec: &mut Vec<T, N>,
) -> postcard::Result<()> {
    vec.clear();
    de::Deserializer::deserialize_seq(de, SeqInto(vec, PhantomData))
}

/// A sequence visitor that pushes into a borrowed `Vec`.
struct SeqInto<'v, 'de, T, const N: usize>(&'v mut Vec<T, N>, PhantomData<&'de ()>);

impl<'de, T: Deserialize<'de>, const N: usize> Visitor<'de> for SeqInto<'_, 'de, T, N> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // heapless's words, so the errors match.
        f.write_str("a sequence")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> core::result::Result<(), A::Error> {
        while let Some(value) = seq.next_element()? {
            if self.0.push(value).is_err() {
                return Err(de::Error::invalid_length(self.0.capacity() + 1, &self));
            }
        }
        Ok(())
    }
}
