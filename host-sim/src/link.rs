//! The host end of the HIL link: `hil-protocol` frames to a firmware node,
//! in-process (`sil`) or in QEMU (`qemu`), through an optional seeded fault
//! injector.
//!
//! The exchange is lock-step and every non-empty frame the firmware receives
//! gets exactly one answer (SPEC.md §8), so the host always knows how many
//! answer frames to read: it needs no timeout to stay in step, and a run
//! with faults is as reproducible as one without. The fault injector keeps
//! that property by never touching a frame's `0x00` delimiter.
//!
//! # Examples
//!
//! ```
//! use host_sim::link::{Client, InProcess};
//! let mut client = Client::new(Box::new(InProcess::<64>::new()), None);
//! let hello = client.hello().unwrap();
//! assert_eq!(hello.particle_capacity, 64);
//! ```

use crate::record::ParticleSnapshot;
use crate::world::stream_seed;
use firmware::app::AppConfig;
use firmware::driver::Plan;
use firmware::hil::{wire_config, wire_landmark, wire_segment, HilNode};
use firmware::map::{Bounds, Landmark};
use firmware::sampling;
use hil_protocol::{
    encode_host, DeviceMsg, ErrorCode, FeedResult, FrameAccumulator, HostMsg, LinkStats, StepInput,
    StepOutput, WirePlanHeader, MAX_FRAME_LEN, PARTICLES_PER_CHUNK, PROTOCOL_VERSION,
};
use rand_core::SeedableRng;
use rand_xorshift::XorShiftRng;
use serde::Serialize;
use std::collections::VecDeque;
use std::fmt;
use std::io;

/// Landmark capacity of the in-process node.
pub const SIL_LANDMARKS: usize = crate::config::MAX_LANDMARKS as usize;
/// Plan capacity of the in-process node.
pub const SIL_PLAN: usize = crate::config::MAX_PLAN;

/// A byte pipe to a firmware node.
pub trait Transport {
    /// Sends bytes to the firmware.
    fn send(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Receives at least one byte (blocking), at most `buf.len()`.
    fn recv(&mut self, buf: &mut [u8]) -> io::Result<usize>;
}

/// The firmware's HIL node linked into this process: the `sil` target.
/// Bytes sent are fed to the node at once; its answers wait in a queue.
pub struct InProcess<const N: usize> {
    node: Box<HilNode<N, SIL_LANDMARKS, SIL_PLAN>>,
    outbox: VecDeque<u8>,
    scratch: Vec<u8>,
}

impl<const N: usize> InProcess<N> {
    /// A fresh node.
    pub fn new() -> Self {
        InProcess {
            node: Box::new(HilNode::new()),
            outbox: VecDeque::new(),
            scratch: Vec::new(),
        }
    }
}

impl<const N: usize> Default for InProcess<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Transport for InProcess<N> {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.scratch.clear();
        // Writing into a Vec cannot fail.
        let _ = self.node.receive(bytes, &mut self.scratch);
        self.outbox.extend(&self.scratch);
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.outbox.is_empty() {
            return Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "the in-process firmware has no answer pending",
            ));
        }
        let n = buf.len().min(self.outbox.len());
        for (slot, b) in buf.iter_mut().zip(self.outbox.drain(..n)) {
            *slot = b;
        }
        Ok(n)
    }
}

/// The firmware in QEMU: the `qemu` target.
pub struct QemuTransport(pub crate::qemu::QemuBoard);

impl Transport for QemuTransport {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        io::Write::write_all(&mut self.0, bytes)?;
        io::Write::flush(&mut self.0)
    }

    fn recv(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match io::Read::read(&mut self.0, buf) {
            Ok(0) => Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "QEMU closed the UART",
            )),
            Ok(n) => Ok(n),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) =>
            {
                Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    "the firmware in QEMU did not answer in time",
                ))
            }
            Err(e) => Err(e),
        }
    }
}

/// Faults injected on the link, each with its probability.
///
/// - `drop`: per frame, one random byte of it (never the delimiter) is lost;
/// - `flip`: per byte (never the delimiter), one random bit of it flips;
/// - `dup`: per host frame, it is sent twice.
///
/// Drops and flips hit both directions; duplication only the host's frames
/// (a duplicated `Step` is answered again from the firmware's cache). They
/// hit steps, setup messages and statistics requests; the `Hello` (whose
/// answer differs between targets) and particle snapshots (diagnostics for
/// the figures) go through clean.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LinkFaults {
    /// Probability a frame loses a byte.
    pub drop: f64,
    /// Probability a byte has a bit flipped.
    pub flip: f64,
    /// Probability a host frame is sent twice.
    pub dup: f64,
}

impl LinkFaults {
    /// Parses `drop=P,flip=P,dup=P` (any subset, any order).
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut f = LinkFaults::default();
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (key, value) = item
                .split_once('=')
                .ok_or_else(|| format!("--link-faults: `{item}` should be key=probability"))?;
            let p: f64 = value
                .trim()
                .parse()
                .map_err(|_| format!("--link-faults: `{value}` is not a number"))?;
            if !(0.0..=1.0).contains(&p) {
                return Err(format!(
                    "--link-faults: {key}={value} is not a probability in [0, 1]"
                ));
            }
            match key.trim() {
                "drop" => f.drop = p,
                "flip" => f.flip = p,
                "dup" => f.dup = p,
                other => {
                    return Err(format!(
                        "--link-faults: unknown fault `{other}` (expected drop, flip, dup)"
                    ))
                }
            }
        }
        Ok(f)
    }

    /// Whether any fault has a non-zero probability.
    pub fn any(&self) -> bool {
        self.drop > 0.0 || self.flip > 0.0 || self.dup > 0.0
    }
}

/// What the host counted on its end of the link.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct HostLinkStats {
    /// Frames the host sent (duplicates included).
    pub frames_sent: u32,
    /// Host frames the injector corrupted (a byte dropped or a bit flipped).
    pub frames_corrupted_out: u32,
    /// Host frames the injector duplicated.
    pub frames_duplicated: u32,
    /// Answer frames the firmware sent.
    pub answers: u32,
    /// Answer frames the injector corrupted on the way back.
    pub answers_corrupted_in: u32,
    /// Answers the host could not decode (CRC, COBS or postcard errors).
    pub answers_rejected: u32,
    /// Steps whose input never reached the firmware intact.
    pub steps_lost: u32,
    /// Steps whose output never reached the host intact.
    pub outputs_lost: u32,
    /// Setup messages sent again after a lost or refused answer.
    pub setup_retries: u32,
}

/// Both ends' counts, for `summary.json`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LinkReport {
    /// The injected faults.
    pub faults: LinkFaults,
    /// The host's counts.
    pub host: HostLinkStats,
    /// The firmware's counts (`None` if they could not be fetched).
    pub firmware: Option<FirmwareLinkStats>,
}

/// The firmware's [`LinkStats`], serialisable.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct FirmwareLinkStats {
    /// Frames decoded intact.
    pub frames_ok: u32,
    /// Frames that failed their CRC.
    pub crc_errors: u32,
    /// Frames that did not decode.
    pub decode_errors: u32,
    /// Frames longer than the receive buffer.
    pub overflows: u32,
    /// Steps missing from the `seq` sequence (lost), plus stale ones.
    pub out_of_order: u32,
}

impl From<LinkStats> for FirmwareLinkStats {
    fn from(s: LinkStats) -> Self {
        FirmwareLinkStats {
            frames_ok: s.frames_ok,
            crc_errors: s.crc_errors,
            decode_errors: s.decode_errors,
            overflows: s.overflows,
            out_of_order: s.out_of_order,
        }
    }
}

/// A link failure the run cannot go on from.
#[derive(Debug)]
pub enum LinkError {
    /// The transport failed.
    Io(io::Error),
    /// The firmware refused a setup message (its error code and detail).
    Refused {
        /// What was being sent.
        what: &'static str,
        /// The firmware's code.
        code: ErrorCode,
        /// The firmware's detail.
        detail: u32,
    },
    /// A setup message got no acknowledgement after many tries.
    NoAck(&'static str),
    /// The firmware speaks another protocol version or capacity.
    Incompatible(String),
}

impl fmt::Display for LinkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinkError::Io(e) => write!(f, "link: {e}"),
            LinkError::Refused { what, code, detail } => {
                write!(f, "the firmware refused {what}: {code} (detail {detail})")
            }
            LinkError::NoAck(what) => write!(f, "the firmware never acknowledged {what}"),
            LinkError::Incompatible(s) => f.write_str(s),
        }
    }
}

impl std::error::Error for LinkError {}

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
}

/// What one step's exchange gave.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResult {
    /// The firmware's output, if it reached the host intact.
    pub output: Option<StepOutput>,
    /// Whether the input reached the firmware intact (so it stepped).
    pub delivered: bool,
}

/// Most attempts at one setup message before giving up.
const SETUP_TRIES: u32 = 64;

/// The host's client of a firmware node.
pub struct Client {
    transport: Box<dyn Transport>,
    faults: LinkFaults,
    seed: u64,
    /// The fault generator of the exchange under way.
    rng: XorShiftRng,
    /// Setup and statistics exchanges so far (keys their faults).
    setups: u64,
    rx: FrameAccumulator<MAX_FRAME_LEN>,
    /// Raw bytes received past the last complete frame.
    pending: Vec<u8>,
    stats: HostLinkStats,
}

/// How many answers a transmitted frame draws: one per non-empty frame in
/// it (a flip may have split it).
fn frames_in(bytes: &[u8]) -> usize {
    bytes.split(|b| *b == 0).filter(|f| !f.is_empty()).count()
}

impl Client {
    /// A client over `transport`, with faults seeded from `seed` (none if
    /// `faults` is `None`).
    pub fn new(transport: Box<dyn Transport>, faults: Option<(LinkFaults, u64)>) -> Self {
        let (faults, seed) = faults.unwrap_or_default();
        Client {
            transport,
            faults,
            seed: stream_seed(seed, 0x6c69_6e6b),
            rng: XorShiftRng::seed_from_u64(0),
            setups: 0,
            rx: FrameAccumulator::new(),
            pending: Vec::new(),
            stats: HostLinkStats::default(),
        }
    }

    /// What the host has counted.
    pub fn stats(&self) -> HostLinkStats {
        self.stats
    }

    fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && f64::from(sampling::uniform(&mut self.rng)) < p
    }

    /// Applies drop and flip faults to one frame (delimiter last, kept).
    /// Returns whether it changed.
    fn corrupt(&mut self, frame: &mut Vec<u8>) -> bool {
        let body = frame.len().saturating_sub(1);
        let mut changed = false;
        if body > 0 && self.faults.flip > 0.0 {
            let p = self.faults.flip;
            for byte in &mut frame[..body] {
                if p > 0.0 && f64::from(sampling::uniform(&mut self.rng)) < p {
                    *byte ^= 1 << sampling::index(&mut self.rng, 8);
                    changed = true;
                }
            }
        }
        if body > 0 && self.chance(self.faults.drop) {
            let i = sampling::index(&mut self.rng, body);
            frame.remove(i);
            changed = true;
        }
        changed
    }

    /// Sends `msg` and returns every answer it drew, decoded or not. With
    /// a `fault_key` the exchange goes through the faults, drawn from a
    /// generator seeded by the key alone (the step's `seq`, the setup
    /// counter): which frames are hit never depends on the lengths of
    /// earlier frames, so two targets whose firmware computes the same
    /// bits see the same faults.
    fn exchange(
        &mut self,
        msg: &HostMsg,
        fault_key: Option<u64>,
    ) -> Result<(Vec<Result<DeviceMsg, hil_protocol::Error>>, bool), LinkError> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode_host(msg, &mut buf)
            .map_err(|e| LinkError::Incompatible(format!("cannot encode {msg:?}: {e}")))?;
        let faulty = fault_key.is_some() && self.faults.any();
        if let Some(key) = fault_key {
            self.rng = XorShiftRng::seed_from_u64(stream_seed(self.seed, key));
        }
        let copies = if faulty && self.chance(self.faults.dup) {
            self.stats.frames_duplicated += 1;
            2
        } else {
            1
        };
        let mut expect = 0usize;
        let mut delivered = false;
        let mut wire = Vec::with_capacity(copies * n);
        for _ in 0..copies {
            let mut frame = buf[..n].to_vec();
            let changed = faulty && self.corrupt(&mut frame);
            if changed {
                self.stats.frames_corrupted_out += 1;
            } else {
                delivered = true;
            }
            expect += frames_in(&frame);
            wire.extend_from_slice(&frame);
            self.stats.frames_sent += 1;
        }
        self.transport.send(&wire)?;
        // A snapshot request draws one answer per chunk: read the first to
        // learn how many (snapshots are never sent through the faults).
        let mut answers = Vec::new();
        let mut remaining = expect;
        while remaining > 0 {
            let mut frame = self.read_raw_frame()?;
            self.stats.answers += 1;
            if faulty && self.corrupt(&mut frame) {
                self.stats.answers_corrupted_in += 1;
            }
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
        Ok((answers, delivered))
    }

    /// Reads raw bytes up to and including the next delimiter.
    fn read_raw_frame(&mut self) -> Result<Vec<u8>, LinkError> {
        loop {
            if let Some(i) = self.pending.iter().position(|b| *b == 0) {
                let rest = self.pending.split_off(i + 1);
                return Ok(std::mem::replace(&mut self.pending, rest));
            }
            let mut buf = [0u8; 1024];
            let n = self.transport.recv(&mut buf)?;
            self.pending.extend_from_slice(&buf[..n]);
        }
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
        let msg = HostMsg::Hello {
            protocol_version: PROTOCOL_VERSION,
        };
        {
            let (answers, _) = self.exchange(&msg, None)?;
            for a in answers {
                match a {
                    Ok(DeviceMsg::Hello {
                        protocol_version,
                        particle_capacity,
                        landmark_capacity,
                        plan_capacity,
                        max_detections,
                    }) if protocol_version == PROTOCOL_VERSION => {
                        return Ok(DeviceHello {
                            particle_capacity,
                            landmark_capacity,
                            plan_capacity,
                            max_detections,
                        })
                    }
                    Ok(DeviceMsg::Error {
                        code: ErrorCode::Version,
                        detail,
                    }) => {
                        return Err(LinkError::Incompatible(format!(
                            "the firmware speaks protocol version {detail}, the host {PROTOCOL_VERSION}"
                        )))
                    }
                    _ => {}
                }
            }
        }
        Err(LinkError::NoAck("Hello"))
    }

    /// Sends a setup message until it is acknowledged.
    fn setup(&mut self, msg: &HostMsg, what: &'static str) -> Result<(), LinkError> {
        for _ in 0..SETUP_TRIES {
            self.setups += 1;
            let key = (2 << 40) | self.setups;
            let (answers, _) = self.exchange(msg, Some(key))?;
            for a in answers {
                match a {
                    Ok(DeviceMsg::Ack { what: tag }) if tag == msg.tag() => return Ok(()),
                    Ok(DeviceMsg::Error { code, detail })
                        if !matches!(
                            code,
                            ErrorCode::Crc | ErrorCode::Decode | ErrorCode::FrameTooLong
                        ) =>
                    {
                        return Err(LinkError::Refused { what, code, detail })
                    }
                    _ => {}
                }
            }
            self.stats.setup_retries += 1;
        }
        Err(LinkError::NoAck(what))
    }

    /// Configures the firmware: configuration, map, plan, then `Reset`.
    pub fn start<const W: usize>(
        &mut self,
        config: &AppConfig,
        bounds: &Bounds,
        landmarks: &[Landmark],
        plan: &Plan<W>,
    ) -> Result<(), LinkError> {
        self.setup(
            &HostMsg::Configure(wire_config(config)),
            "the configuration",
        )?;
        self.setup(
            &HostMsg::ClearMap {
                bounds: [bounds.min_x, bounds.max_x, bounds.min_y, bounds.max_y],
            },
            "the map bounds",
        )?;
        for chunk in landmarks.chunks(hil_protocol::LANDMARKS_PER_MSG) {
            let landmarks = chunk.iter().map(wire_landmark).collect();
            self.setup(&HostMsg::AddLandmarks { landmarks }, "a landmark batch")?;
        }
        match plan {
            Plan::Idle => self.setup(&HostMsg::SetPlan(WirePlanHeader::Idle), "the plan")?,
            Plan::Random { margin_m, seed, .. } => self.setup(
                &HostMsg::SetPlan(WirePlanHeader::Random {
                    margin_m: *margin_m,
                    seed: *seed,
                }),
                "the plan",
            )?,
            Plan::Waypoints(points) => {
                self.setup(&HostMsg::SetPlan(WirePlanHeader::Waypoints), "the plan")?;
                for chunk in points.chunks(hil_protocol::WAYPOINTS_PER_MSG) {
                    let points = chunk.iter().map(|p| [p.0, p.1]).collect();
                    self.setup(&HostMsg::AddWaypoints { points }, "a waypoint batch")?;
                }
            }
            Plan::Commands(segments) => {
                self.setup(&HostMsg::SetPlan(WirePlanHeader::Commands), "the plan")?;
                for chunk in segments.chunks(hil_protocol::SEGMENTS_PER_MSG) {
                    let segments = chunk.iter().map(wire_segment).collect();
                    self.setup(&HostMsg::AddSegments { segments }, "a segment batch")?;
                }
            }
        }
        self.setup(&HostMsg::Reset, "the reset")
    }

    /// One step: the input goes out (through the faults); the output, if it
    /// comes back intact, is returned. A lost step is not sent again.
    pub fn step(&mut self, input: StepInput) -> Result<StepResult, LinkError> {
        let seq = input.seq;
        let (answers, delivered) =
            self.exchange(&HostMsg::Step(input), Some((1 << 40) | u64::from(seq)))?;
        let output = answers.into_iter().find_map(|a| match a {
            Ok(DeviceMsg::StepOutput(o)) if o.seq == seq => Some(o),
            _ => None,
        });
        if !delivered {
            self.stats.steps_lost += 1;
        }
        if output.is_none() {
            self.stats.outputs_lost += 1;
        }
        Ok(StepResult { output, delivered })
    }

    /// The particles after step `seq` (0: after reset), fault-free.
    /// `None` if the firmware refused (e.g. `seq` was not executed).
    pub fn particles(&mut self, seq: u32) -> Result<Option<ParticleSnapshot>, LinkError> {
        let (answers, _) = self.exchange(&HostMsg::RequestParticles { seq }, None)?;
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
            self.setups += 1;
            let key = (3 << 40) | self.setups;
            let (answers, _) = self.exchange(&HostMsg::GetStats, Some(key))?;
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

    #[test]
    fn faults_parse_and_bad_ones_are_named() {
        let f = LinkFaults::parse("drop=0.02,flip=0.001,dup=0.01").unwrap();
        assert_eq!((f.drop, f.flip, f.dup), (0.02, 0.001, 0.01));
        assert!(LinkFaults::parse("").unwrap() == LinkFaults::default());
        for bad in ["drop", "drop=x", "drop=2", "lose=0.1", "flip=-0.5"] {
            assert!(LinkFaults::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_injector_never_touches_the_delimiter() {
        let mut c = Client::new(
            Box::new(InProcess::<8>::new()),
            Some((
                LinkFaults {
                    drop: 1.0,
                    flip: 0.5,
                    dup: 0.0,
                },
                3,
            )),
        );
        for _ in 0..200 {
            let mut f = vec![1u8, 2, 3, 4, 5, 6, 0];
            c.corrupt(&mut f);
            assert_eq!(f.last(), Some(&0));
            assert_eq!(f.len(), 6);
        }
    }

    #[test]
    fn hello_and_stats_over_a_faulty_link() {
        let faults = LinkFaults {
            drop: 0.2,
            flip: 0.01,
            dup: 0.2,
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
    }
}
