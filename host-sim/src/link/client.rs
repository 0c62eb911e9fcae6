//! The host's side of the protocol: [`Client`] says hello, sends the
//! setup until it is acknowledged, steps, and fetches particle snapshots
//! and the firmware's counts, over any [`Transport`].
//!
//! It reads exactly as many answers as its frames drew
//! ([`Sent::answers_due`](super::Sent::answers_due)), plus the extra chunks of a particle snapshot.

use super::faults::{FaultInjector, FaultLog, LinkFaults};
use super::stats::HostLinkStats;
use super::transport::Transport;
use crate::record::ParticleSnapshot;
use firmware::app::AppConfig;
use firmware::driver::Plan;
use firmware::hil::{wire_config, wire_landmark, wire_segment};
use firmware::map::{Bounds, Landmark};
use hil_protocol::{
    encode_host, Arithmetic, DeviceMsg, ErrorCode, FeedResult, FrameAccumulator, HostMsg,
    LinkStats, StepInput, StepOutput, WirePlanHeader, MAX_FRAME_LEN, PARTICLES_PER_CHUNK,
    PROTOCOL_VERSION,
};
use std::fmt;
use std::io;

/// A part of the set-up, as errors name it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SetupItem {
    /// The `Hello`.
    Hello,
    /// `Configure`.
    Configuration,
    /// `ClearMap`.
    MapBounds,
    /// An `AddLandmarks` batch, counted from 1.
    Landmarks {
        /// Which batch.
        batch: usize,
        /// Of how many.
        of: usize,
    },
    /// `SetPlan`.
    Plan,
    /// An `AddWaypoints` batch, counted from 1.
    Waypoints {
        /// Which batch.
        batch: usize,
        /// Of how many.
        of: usize,
    },
    /// An `AddSegments` batch, counted from 1.
    Segments {
        /// Which batch.
        batch: usize,
        /// Of how many.
        of: usize,
    },
    /// `Reset`.
    Reset,
}

impl fmt::Display for SetupItem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SetupItem::Hello => write!(f, "the hello"),
            SetupItem::Configuration => write!(f, "the configuration"),
            SetupItem::MapBounds => write!(f, "the map bounds"),
            SetupItem::Landmarks { batch, of } => write!(f, "the landmark batch {batch}/{of}"),
            SetupItem::Plan => write!(f, "the plan"),
            SetupItem::Waypoints { batch, of } => write!(f, "the waypoint batch {batch}/{of}"),
            SetupItem::Segments { batch, of } => write!(f, "the segment batch {batch}/{of}"),
            SetupItem::Reset => write!(f, "the reset"),
        }
    }
}

/// A link failure the run cannot go on from.
#[derive(Debug)]
#[non_exhaustive]
pub enum LinkError {
    /// The transport failed.
    Io(io::Error),
    /// The firmware refused a setup message (its error code and detail).
    Refused {
        /// What was being sent.
        what: SetupItem,
        /// The firmware's code.
        code: ErrorCode,
        /// The firmware's detail.
        detail: u32,
    },
    /// A setup message got no acknowledgement after every try: the link
    /// lost it or its answer each time.
    NoAck {
        /// What was being sent.
        what: SetupItem,
        /// How many times it was sent.
        tries: u32,
        /// Frames that crossed the link meanwhile, both ways.
        frames: u32,
        /// Of those, the ones known damaged: answers that did not decode,
        /// and host frames the firmware reported damaged.
        damaged: u32,
    },
    /// A step got no intact answer after every try.
    NoStepAnswer {
        /// The step's `seq` (the firmware's numbering).
        seq: u32,
        /// How many times it was sent.
        tries: u32,
        /// Frames that crossed the link meanwhile, both ways.
        frames: u32,
        /// Of those, the ones known damaged.
        damaged: u32,
    },
    /// The firmware speaks another protocol version (its own).
    Version(u32),
    /// A message could not be encoded.
    Encode(hil_protocol::Error),
}

impl fmt::Display for LinkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinkError::Io(e) => write!(f, "link: {e}"),
            LinkError::Refused { what, code, detail } => {
                write!(f, "the firmware refused {what}: {code} (detail {detail})")
            }
            LinkError::NoAck {
                what,
                tries,
                frames,
                damaged,
            } => {
                let percent = 100 * u64::from(*damaged) / u64::from((*frames).max(1));
                let s = if *tries == 1 { "y" } else { "ies" };
                write!(
                    f,
                    "no acknowledgement of {what} after {tries} tr{s}; the link damaged at \
                     least {percent} % of the {frames} frames it carried"
                )
            }
            LinkError::NoStepAnswer {
                seq,
                tries,
                frames,
                damaged,
            } => {
                let percent = 100 * u64::from(*damaged) / u64::from((*frames).max(1));
                write!(
                    f,
                    "no answer to step {seq} after {tries} tries; the link damaged at least \
                     {percent} % of the {frames} frames it carried"
                )
            }
            LinkError::Version(v) => write!(
                f,
                "the firmware speaks protocol version {v}, the host {PROTOCOL_VERSION}"
            ),
            LinkError::Encode(e) => write!(f, "cannot encode a message: {e}"),
        }
    }
}

impl std::error::Error for LinkError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            LinkError::Io(e) => Some(e),
            LinkError::Encode(e) => Some(e),
            _ => None,
        }
    }
}

impl From<io::Error> for LinkError {
    fn from(e: io::Error) -> Self {
        LinkError::Io(e)
    }
}

/// The firmware's capacities, from its `Hello`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeviceHello {
    /// Most particles.
    pub particle_capacity: u32,
    /// Most landmarks.
    pub landmark_capacity: u16,
    /// Most waypoints or segments.
    pub plan_capacity: u16,
    /// Most detections per step.
    pub max_detections: u16,
    /// The board's boot number: a change means it reset.
    pub boot: u32,
    /// The arithmetic its filter computes in.
    pub arith: Arithmetic,
}

/// What one step's exchange gave.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResult {
    /// The firmware's output, if it reached the host intact.
    pub output: Option<StepOutput>,
    /// Whether the input reached the firmware intact (so it stepped).
    pub delivered: bool,
    /// The firmware answered "not ready": it lost its set-up (it reset).
    pub not_ready: bool,
    /// How many times the step was sent (1: no retransmission).
    pub tries: u32,
}

/// Most attempts at one setup message before giving up: enough for a
/// 400-byte landmark batch at a bit flip in every hundredth byte (about
/// 2 % of its tries get through both ways).
const SETUP_TRIES: u32 = 2000;

/// Most attempts at one step before the run gives up
/// ([`LinkError::NoStepAnswer`]): enough for a bit flip in every hundredth
/// byte, where a 320-byte step frame (40 detections) and its 100-byte
/// answer both get through in 1.4 % of the tries (2000 tries all fail with
/// a chance of 1e-12), and for a 5 s silence at 10 Hz (50 frames).
pub const STEP_TRIES: u32 = 2000;

/// The host's client of a firmware node.
pub struct Client {
    transport: Box<dyn Transport>,
    /// What a fault injector the client was built with did, for
    /// [`Client::stats`].
    faults: Option<FaultLog>,
    rx: FrameAccumulator<MAX_FRAME_LEN>,
    stats: HostLinkStats,
}

impl Client {
    /// A client over `transport`, through a [`FaultInjector`] with `faults`
    /// seeded from `seed` (none if `faults` is `None`).
    pub fn new(transport: Box<dyn Transport>, faults: Option<(LinkFaults, u64)>) -> Self {
        match faults {
            Some((faults, seed)) => {
                let injector = FaultInjector::new(transport, faults, seed);
                let log = injector.log();
                Client {
                    faults: Some(log),
                    ..Client::over(Box::new(injector))
                }
            }
            None => Client::over(transport),
        }
    }

    /// A client over `transport`, whatever it does to the frames.
    pub fn over(transport: Box<dyn Transport>) -> Self {
        Client {
            transport,
            faults: None,
            rx: FrameAccumulator::new(),
            stats: HostLinkStats::default(),
        }
    }

    /// What the host has counted (with the injector's counts, if the client
    /// built one).
    pub fn stats(&self) -> HostLinkStats {
        let mut s = self.stats;
        if let Some(log) = &self.faults {
            let c = log.get();
            s.frames_corrupted_out = c.frames_corrupted_out;
            s.frames_duplicated = c.frames_duplicated;
            s.answers_corrupted_in = c.answers_corrupted_in;
            s.frames_truncated = c.frames_truncated;
            s.frames_reordered = c.frames_reordered;
            s.resets_injected = c.resets;
            s.frames_silenced = c.frames_silenced;
        }
        s
    }

    /// Nanoseconds the firmware's filter spent, where this process can
    /// time it (the in-process node: [`Transport::filter_ns`]).
    pub fn filter_ns(&self) -> Option<u64> {
        self.transport.filter_ns()
    }

    /// Counts a reboot of the firmware the caller noticed and recovered
    /// from (it said hello and set the firmware up again).
    pub fn note_reboot(&mut self) {
        self.stats.reboots_detected += 1;
    }

    /// Sends `msg` and returns every answer it drew, decoded or not, and
    /// whether it reached the firmware intact.
    fn exchange(
        &mut self,
        msg: &HostMsg,
    ) -> Result<(Vec<Result<DeviceMsg, hil_protocol::Error>>, bool), LinkError> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode_host(msg, &mut buf).map_err(LinkError::Encode)?;
        let sent = self.transport.send(&buf[..n])?;
        self.stats.frames_sent += sent.frames;
        // A snapshot request draws one answer per chunk: read the first to
        // learn how many.
        let mut answers = Vec::new();
        let mut remaining = sent.answers_due;
        while remaining > 0 {
            let frame = self.transport.recv_frame()?;
            self.stats.answers += 1;
            remaining -= 1;
            let decoded = self.decode(&frame);
            if let (
                HostMsg::RequestParticles { .. },
                Some(Ok(DeviceMsg::Particles {
                    offset: 0, total, ..
                })),
            ) = (msg, decoded.first())
            {
                remaining += (*total as usize)
                    .div_ceil(PARTICLES_PER_CHUNK)
                    .saturating_sub(1);
            }
            answers.extend(decoded);
        }
        Ok((answers, sent.intact))
    }

    fn decode(&mut self, frame: &[u8]) -> Vec<Result<DeviceMsg, hil_protocol::Error>> {
        let mut out = Vec::new();
        let mut window = frame;
        while !window.is_empty() {
            window = match self.rx.feed::<DeviceMsg>(window) {
                FeedResult::Consumed => break,
                FeedResult::Success { msg, remaining } => {
                    out.push(Ok(msg));
                    remaining
                }
                FeedResult::Error { error, remaining } => {
                    self.stats.answers_rejected += 1;
                    out.push(Err(error));
                    remaining
                }
            };
        }
        out
    }

    /// `Hello`: checks the version and returns the firmware's capacities.
    /// Fault-free: its answer (the capacities) differs between targets.
    pub fn hello(&mut self) -> Result<DeviceHello, LinkError> {
        let before = self.stats;
        let msg = HostMsg::Hello {
            protocol_version: PROTOCOL_VERSION,
        };
        {
            let (answers, _) = self.exchange(&msg)?;
            for a in answers {
                match a {
                    Ok(DeviceMsg::Hello {
                        protocol_version,
                        particle_capacity,
                        landmark_capacity,
                        plan_capacity,
                        max_detections,
                        boot,
                        arith,
                    }) if protocol_version == PROTOCOL_VERSION => {
                        return Ok(DeviceHello {
                            particle_capacity,
                            landmark_capacity,
                            plan_capacity,
                            max_detections,
                            boot,
                            arith,
                        })
                    }
                    Ok(DeviceMsg::Error {
                        code: ErrorCode::Version,
                        detail,
                    }) => return Err(LinkError::Version(detail)),
                    _ => {}
                }
            }
        }
        let s = self.stats;
        Err(LinkError::NoAck {
            what: SetupItem::Hello,
            tries: 1,
            frames: (s.frames_sent - before.frames_sent) + (s.answers - before.answers),
            damaged: s.answers_rejected - before.answers_rejected,
        })
    }

    /// Sends a setup message until it is acknowledged (every set-up
    /// message is idempotent, SPEC.md §8, so a repeat is safe).
    fn setup(&mut self, msg: &HostMsg, what: SetupItem) -> Result<(), LinkError> {
        let before = self.stats;
        let mut damaged_out = 0;
        for _ in 0..SETUP_TRIES {
            let (answers, _) = self.exchange(msg)?;
            for a in answers {
                match a {
                    Ok(DeviceMsg::Ack { what: tag }) if tag == msg.tag() => return Ok(()),
                    Ok(DeviceMsg::Error {
                        code: ErrorCode::Crc | ErrorCode::Decode | ErrorCode::FrameTooLong,
                        ..
                    }) => damaged_out += 1,
                    Ok(DeviceMsg::Error { code, detail }) => {
                        return Err(LinkError::Refused { what, code, detail })
                    }
                    _ => {}
                }
            }
            self.stats.setup_retries += 1;
        }
        let s = self.stats;
        Err(LinkError::NoAck {
            what,
            tries: SETUP_TRIES,
            frames: (s.frames_sent - before.frames_sent) + (s.answers - before.answers),
            damaged: (s.answers_rejected - before.answers_rejected) + damaged_out,
        })
    }

    /// Sends `items` in batches of `per` from `make(first index, batch)`,
    /// each until it is acknowledged.
    fn batches<T>(
        &mut self,
        items: &[T],
        per: usize,
        item: fn(usize, usize) -> SetupItem,
        make: impl Fn(u16, &[T]) -> HostMsg,
    ) -> Result<(), LinkError> {
        let of = items.len().div_ceil(per);
        for (i, chunk) in items.chunks(per).enumerate() {
            // More than u16::MAX entries cannot fit the firmware: it will
            // refuse the batch.
            let first = u16::try_from(i * per).unwrap_or(u16::MAX);
            self.setup(&make(first, chunk), item(i + 1, of))?;
        }
        Ok(())
    }

    /// Configures the firmware: configuration, map, plan, then `Reset`.
    /// Either all of it is acknowledged or the run must not start.
    pub fn start<const W: usize>(
        &mut self,
        config: &AppConfig,
        bounds: &Bounds,
        landmarks: &[Landmark],
        plan: &Plan<W>,
    ) -> Result<(), LinkError> {
        self.setup(
            &HostMsg::Configure(wire_config(config)),
            SetupItem::Configuration,
        )?;
        self.setup(
            &HostMsg::ClearMap {
                bounds: [bounds.min_x, bounds.max_x, bounds.min_y, bounds.max_y],
            },
            SetupItem::MapBounds,
        )?;
        self.batches(
            landmarks,
            hil_protocol::LANDMARKS_PER_MSG,
            |batch, of| SetupItem::Landmarks { batch, of },
            |first, chunk| HostMsg::AddLandmarks {
                first,
                landmarks: chunk.iter().map(wire_landmark).collect(),
            },
        )?;
        match plan {
            Plan::Idle => self.setup(&HostMsg::SetPlan(WirePlanHeader::Idle), SetupItem::Plan)?,
            Plan::Random { margin_m, seed, .. } => self.setup(
                &HostMsg::SetPlan(WirePlanHeader::Random {
                    margin_m: *margin_m,
                    seed: *seed,
                }),
                SetupItem::Plan,
            )?,
            Plan::Waypoints(points) => {
                self.setup(
                    &HostMsg::SetPlan(WirePlanHeader::Waypoints),
                    SetupItem::Plan,
                )?;
                self.batches(
                    points,
                    hil_protocol::WAYPOINTS_PER_MSG,
                    |batch, of| SetupItem::Waypoints { batch, of },
                    |first, chunk| HostMsg::AddWaypoints {
                        first,
                        points: chunk.iter().map(|p| [p.0, p.1]).collect(),
                    },
                )?;
            }
            Plan::Commands(segments) => {
                self.setup(&HostMsg::SetPlan(WirePlanHeader::Commands), SetupItem::Plan)?;
                self.batches(
                    segments,
                    hil_protocol::SEGMENTS_PER_MSG,
                    |batch, of| SetupItem::Segments { batch, of },
                    |first, chunk| HostMsg::AddSegments {
                        first,
                        segments: chunk.iter().map(wire_segment).collect(),
                    },
                )?;
            }
        }
        self.setup(&HostMsg::Reset, SetupItem::Reset)
    }

    /// One step: the input goes out (through the faults) until its output
    /// comes back intact, at most [`STEP_TRIES`] times. A repeat is safe:
    /// the firmware recognises a step it already executed by its `seq` and
    /// answers with that step's output again instead of stepping twice
    /// (SPEC.md §8), so the filter's bits are those of a fault-free run.
    /// Not retried: a firmware that answers "not ready" (it reset; the
    /// caller sets it up again and the step is lost), or any other error
    /// about the step. Every try failed: [`LinkError::NoStepAnswer`].
    pub fn step(&mut self, input: StepInput) -> Result<StepResult, LinkError> {
        let seq = input.seq;
        let msg = HostMsg::Step(input);
        let before = self.stats;
        let mut delivered = false;
        let mut damaged_out = 0;
        for tries in 1..=STEP_TRIES {
            let (answers, intact) = self.exchange(&msg)?;
            delivered |= intact;
            let mut refused = false;
            let mut not_ready = false;
            let mut output = None;
            for a in answers {
                match a {
                    Ok(DeviceMsg::StepOutput(o)) if o.seq == seq => output = Some(o),
                    Ok(DeviceMsg::Error {
                        code: ErrorCode::NotReady,
                        ..
                    }) => not_ready = true,
                    Ok(DeviceMsg::Error {
                        code: ErrorCode::Crc | ErrorCode::Decode | ErrorCode::FrameTooLong,
                        ..
                    }) => damaged_out += 1,
                    // The step itself was refused (stale, invalid): a
                    // repeat draws the same answer.
                    Ok(DeviceMsg::Error { .. }) if intact => refused = true,
                    _ => {}
                }
            }
            if output.is_some() || not_ready || refused || tries == STEP_TRIES {
                if output.is_none() && !not_ready && !refused {
                    let s = self.stats;
                    return Err(LinkError::NoStepAnswer {
                        seq,
                        tries,
                        frames: (s.frames_sent - before.frames_sent) + (s.answers - before.answers),
                        damaged: (s.answers_rejected - before.answers_rejected) + damaged_out,
                    });
                }
                if !delivered {
                    self.stats.steps_lost += 1;
                }
                if output.is_none() {
                    self.stats.outputs_lost += 1;
                }
                return Ok(StepResult {
                    output,
                    delivered,
                    not_ready,
                    tries,
                });
            }
            self.stats.step_retries += 1;
        }
        unreachable!("the last try returns")
    }

    /// The particles after step `seq` (0: after reset), fault-free.
    /// `None` if the firmware refused (e.g. `seq` was not executed).
    pub fn particles(&mut self, seq: u32) -> Result<Option<ParticleSnapshot>, LinkError> {
        let (answers, _) = self.exchange(&HostMsg::RequestParticles { seq })?;
        let mut snap = ParticleSnapshot {
            step: seq,
            x: Vec::new(),
            y: Vec::new(),
            theta: Vec::new(),
            log_w: Vec::new(),
        };
        let mut expected = None;
        for a in answers {
            match a {
                Ok(DeviceMsg::Particles {
                    offset,
                    total,
                    particles,
                    ..
                }) if offset as usize == snap.x.len() => {
                    expected = Some(total as usize);
                    for p in particles {
                        snap.x.push(p[0]);
                        snap.y.push(p[1]);
                        snap.theta.push(p[2]);
                        snap.log_w.push(p[3]);
                    }
                }
                _ => return Ok(None),
            }
        }
        Ok((expected == Some(snap.x.len())).then_some(snap))
    }

    /// The firmware's link counts (asked a few times through the faults).
    pub fn firmware_stats(&mut self) -> Result<Option<LinkStats>, LinkError> {
        for _ in 0..8 {
            let (answers, _) = self.exchange(&HostMsg::GetStats)?;
            for a in answers {
                if let Ok(DeviceMsg::Stats(s)) = a {
                    return Ok(Some(s));
                }
            }
        }
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::InProcess;

    #[test]
    fn hello_and_stats_over_a_faulty_link() {
        let faults = LinkFaults {
            drop: 0.2,
            flip: 0.01,
            dup: 0.2,
            ..LinkFaults::NONE
        };
        let mut c = Client::new(Box::new(InProcess::<128>::new()), Some((faults, 9)));
        assert_eq!(c.hello().unwrap().particle_capacity, 128);
        let got = (0..20)
            .filter(|_| c.firmware_stats().unwrap().is_some())
            .count();
        assert!(
            got >= 15,
            "only {got} of 20 statistics requests came through"
        );
        let s = c.stats();
        assert!(
            s.frames_corrupted_out > 0 && s.frames_duplicated > 0,
            "{s:?}"
        );
        assert!(s.answers_corrupted_in > 0, "{s:?}");
        assert!(s.frames_sent > 21, "{s:?}");
    }
}
