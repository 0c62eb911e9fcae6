//! The HIL node itself: the host's messages applied to an [`App`], every
//! answer written back as a frame. Set-up messages build the app's
//! configuration, map and plan (each checked whole before anything
//! changes); `Reset` starts the app from them ([`App::restart`]); `Step`
//! goes through the one wire-to-app adapter ([`step_app`]), after the
//! node's own checks of sequence numbers and lost steps.

use super::adapter::step_app;
use super::wire::{app_config, arithmetic, landmark};
use crate::app::{App, ConfigError, StepError};
use crate::driver::{Plan, Segment};
use crate::filter::{Arith, Float};
use crate::hal::MAX_DETECTIONS;
use crate::map::Bounds;
use heapless::Vec;
use hil_protocol::{
    encode_device, DeviceMsg, ErrorCode, FeedResult, FrameAccumulator, HostMsg, LinkStats,
    StepInput, StepOutput, WireConfig, WireLandmark, WirePlanHeader, WireSegment,
    LANDMARKS_PER_MSG, MAX_FRAME_LEN, PARTICLES_PER_CHUNK, PROTOCOL_VERSION, SEGMENTS_PER_MSG,
    WAYPOINTS_PER_MSG,
};

/// `InvalidConfig`'s detail for a step whose odometry the filter cannot
/// take (SPEC.md §4): more motion in one step than a fixed-point filter's
/// range (`filter::fixed_point::MAX_STEP_M`).
pub const INVALID_MOTION: u32 = 1;

/// A plan being received in pieces.
#[derive(Clone, Debug)]
enum PendingPlan<const W: usize> {
    Idle,
    Random { margin_m: f32, seed: u64 },
    Waypoints(Vec<(f32, f32), W>),
    Commands(Vec<Segment, W>),
}

/// Where a batch of set-up entries (landmarks, waypoints, segments) goes
/// in a list already holding some.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Batch {
    /// It starts at the list's end: it is appended.
    Append,
    /// It lies wholly inside the list, from this index: a repeat if the
    /// entries match.
    InPlace(usize),
    /// It starts past the end, or straddles it.
    OutOfOrder,
}

impl Batch {
    /// Where a batch of `n` entries from index `first` goes in a list of
    /// `len`.
    fn at(first: u16, len: usize, n: usize) -> Batch {
        let first = usize::from(first);
        if first == len {
            Batch::Append
        } else if first + n <= len {
            Batch::InPlace(first)
        } else {
            Batch::OutOfOrder
        }
    }
}

/// The HIL node: an [`App`] of `N` particles, `L` landmarks and `W` plan
/// entries, its filter in the arithmetic `A` (which its `Hello` reports),
/// driven by host frames.
///
/// A clone is the node in the same state, a partial frame included (the
/// fuzz campaign sets one node up and clones it for every input).
#[derive(Clone)]
pub struct HilNode<const N: usize, const L: usize, const W: usize, A: Arith = Float> {
    rx: FrameAccumulator<MAX_FRAME_LEN>,
    /// The message being handled: each frame is decoded into it in place
    /// ([`FrameAccumulator::feed_host_into`]), so no copy of an 800-byte
    /// `HostMsg` is built on the stack.
    msg: HostMsg,
    node: Node<N, L, W, A>,
}

/// Everything of the node but its receiver: what handles a message.
#[derive(Clone)]
struct Node<const N: usize, const L: usize, const W: usize, A: Arith> {
    app: App<N, L, W, A>,
    tx: [u8; MAX_FRAME_LEN],
    plan: PendingPlan<W>,
    /// The last executed step's `seq` (0: none since reset).
    last_seq: u32,
    last_output: Option<StepOutput>,
    stats: LinkStats,
    dropped_frames: u32,
    /// This boot's number, for `Hello`.
    boot: u32,
    /// A `Reboot` was acknowledged: the board should reset now.
    reboot: bool,
    /// The target's step timer: a free-running counter read before and
    /// after each step (cycles, instructions), if the board has one.
    counter: Option<fn() -> u32>,
    /// The target's stack high-water mark in bytes, if the board
    /// measures it (reported in `Stats`).
    stack_peak: Option<fn() -> u32>,
    /// Whether a configuration may enable KLD sampling: a board whose
    /// stack cannot hold its bin set refuses it (see
    /// [`HilNode::refuse_kld`]).
    kld_allowed: bool,
}

impl<const N: usize, const L: usize, const W: usize, A: Arith> Default for HilNode<N, L, W, A> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const L: usize, const W: usize, A: Arith> HilNode<N, L, W, A> {
    /// A node waiting for its configuration.
    pub fn new() -> Self {
        HilNode {
            rx: FrameAccumulator::new(),
            msg: HostMsg::Reset,
            node: Node::new(),
        }
    }

    /// Sets the boot number the node's `Hello` reports (1 if never set):
    /// a board counts its boots in RAM that survives a reset.
    pub fn set_boot(&mut self, boot: u32) {
        self.node.boot = boot;
    }

    /// The boot number `Hello` reports.
    pub fn boot(&self) -> u32 {
        self.node.boot
    }

    /// Gives the node the target's free-running counter (a DWT cycle
    /// counter, an instruction count): each step's `step_cycles` is its
    /// difference across the step (wrapping). Without one it is 0.
    pub fn set_step_counter(&mut self, counter: fn() -> u32) {
        self.node.counter = Some(counter);
    }

    /// Gives the node the board's stack high-water mark (bytes since
    /// boot, e.g. from a stack painted at start-up): `Stats` reports it as
    /// `stack_peak_bytes`. Without one it is 0.
    pub fn set_stack_probe(&mut self, peak_bytes: fn() -> u32) {
        self.node.stack_peak = Some(peak_bytes);
    }

    /// Makes the node refuse, with [`ErrorCode::Capacity`] (detail 0), any
    /// configuration that enables KLD sampling: for a board whose stack
    /// cannot hold the sampler's bin set (about 20 KB at its deepest; the
    /// Cortex-M0 node), so a configuration from the wire can never run the
    /// stack into `.bss`.
    pub fn refuse_kld(&mut self) {
        self.node.kld_allowed = false;
    }

    /// Whether the host asked for a reboot (`HostMsg::Reboot`, already
    /// acknowledged): the board should reset itself now; the in-process
    /// node is replaced by a fresh one with the next boot number.
    pub fn reboot_requested(&self) -> bool {
        self.node.reboot
    }

    /// The app (to inspect it in tests and on the host).
    pub fn app(&self) -> &App<N, L, W, A> {
        &self.node.app
    }

    /// The app, to give it what the host measures with (its filter clock,
    /// `App::set_filter_clock`); changing its state breaks the run.
    pub fn app_mut(&mut self) -> &mut App<N, L, W, A> {
        &mut self.node.app
    }

    /// What the node has counted on its link.
    pub fn stats(&self) -> LinkStats {
        self.node.stats()
    }

    /// Takes bytes from the link, in any chunks, and writes the answer to
    /// every complete frame among them to `out`. Only `out`'s errors are
    /// returned; everything wrong with the input is answered on the link.
    pub fn receive<Wr: embedded_io::Write>(
        &mut self,
        bytes: &[u8],
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        let mut window = bytes;
        while !window.is_empty() {
            window = match self.rx.feed_host_into(window, &mut self.msg) {
                FeedResult::Consumed => break,
                FeedResult::Success { remaining, .. } => {
                    let stats = &mut self.node.stats;
                    stats.frames_ok = stats.frames_ok.wrapping_add(1);
                    self.node.handle(&self.msg, out)?;
                    remaining
                }
                FeedResult::Error { error, remaining } => {
                    self.node.refused(error, out)?;
                    remaining
                }
            };
        }
        Ok(())
    }
}

impl<const N: usize, const L: usize, const W: usize, A: Arith> Node<N, L, W, A> {
    fn new() -> Self {
        Node {
            app: App::unconfigured(Bounds::square(1.0)),
            tx: [0; MAX_FRAME_LEN],
            plan: PendingPlan::Idle,
            last_seq: 0,
            last_output: None,
            stats: LinkStats::default(),
            dropped_frames: 0,
            boot: 1,
            reboot: false,
            counter: None,
            stack_peak: None,
            kld_allowed: true,
        }
    }

    fn stats(&self) -> LinkStats {
        LinkStats {
            stack_peak_bytes: self.stack_peak.map_or(0, |peak| peak()),
            ..self.stats
        }
    }

    /// Counts a frame that did not decode and answers it.
    fn refused<Wr: embedded_io::Write>(
        &mut self,
        error: hil_protocol::Error,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        let code = error.code();
        match code {
            ErrorCode::Crc => self.stats.crc_errors += 1,
            ErrorCode::FrameTooLong => self.stats.overflows += 1,
            _ => self.stats.decode_errors += 1,
        }
        self.dropped_frames = self.dropped_frames.wrapping_add(1);
        self.send(
            &DeviceMsg::Error {
                code,
                detail: error.detail(),
            },
            out,
        )
    }

    fn send<Wr: embedded_io::Write>(
        &mut self,
        msg: &DeviceMsg,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        match encode_device(msg, &mut self.tx) {
            Ok(n) => out.write_all(&self.tx[..n]),
            // Cannot happen (every message fits MAX_FRAME_LEN); answer with
            // what does fit rather than stay silent.
            Err(_) => match encode_device(
                &DeviceMsg::Error {
                    code: ErrorCode::Internal,
                    detail: 0,
                },
                &mut self.tx,
            ) {
                Ok(n) => out.write_all(&self.tx[..n]),
                Err(_) => Ok(()),
            },
        }
    }

    fn error<Wr: embedded_io::Write>(
        &mut self,
        code: ErrorCode,
        detail: u32,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        self.send(&DeviceMsg::Error { code, detail }, out)
    }

    fn ack<Wr: embedded_io::Write>(
        &mut self,
        msg: &HostMsg,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        self.last_seq = 0;
        self.last_output = None;
        self.send(&DeviceMsg::Ack { what: msg.tag() }, out)
    }

    /// Answers a batch that lies wholly inside what is already in place:
    /// a repeat of it (`same`) is acknowledged again and changes nothing at
    /// all; anything else is out of order (`detail`: the next index).
    fn repeat<Wr: embedded_io::Write>(
        &mut self,
        msg: &HostMsg,
        same: bool,
        next: usize,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        if same {
            self.send(&DeviceMsg::Ack { what: msg.tag() }, out)
        } else {
            self.error(ErrorCode::OutOfOrder, next as u32, out)
        }
    }

    fn handle<Wr: embedded_io::Write>(
        &mut self,
        msg: &HostMsg,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        match msg {
            HostMsg::Hello { protocol_version } => {
                if *protocol_version != PROTOCOL_VERSION {
                    return self.error(ErrorCode::Version, u32::from(*protocol_version), out);
                }
                self.send(
                    &DeviceMsg::Hello {
                        protocol_version: PROTOCOL_VERSION,
                        particle_capacity: N as u32,
                        landmark_capacity: L.min(usize::from(u16::MAX)) as u16,
                        plan_capacity: W.min(usize::from(u16::MAX)) as u16,
                        max_detections: MAX_DETECTIONS as u16,
                        boot: self.boot,
                        arith: arithmetic::<A>(),
                    },
                    out,
                )
            }
            HostMsg::Configure(w) => self.configure(msg, w, out),
            HostMsg::ClearMap { bounds } => {
                let b = Bounds {
                    min_x: bounds[0],
                    max_x: bounds[1],
                    min_y: bounds[2],
                    max_y: bounds[3],
                };
                match self.app.map_mut().reset(b) {
                    Ok(()) => self.ack(msg, out),
                    Err(_) => self.error(ErrorCode::InvalidMap, 0, out),
                }
            }
            HostMsg::AddLandmarks { first, landmarks } => {
                self.add_landmarks(msg, first, landmarks, out)
            }
            HostMsg::SetPlan(header) => self.set_plan(msg, header, out),
            HostMsg::AddWaypoints { first, points } => self.add_waypoints(msg, first, points, out),
            HostMsg::AddSegments { first, segments } => {
                self.add_segments(msg, first, segments, out)
            }
            HostMsg::Reset => self.reset(msg, out),
            HostMsg::Step(input) => self.step(input, out),
            HostMsg::RequestParticles { seq } => self.particles(*seq, out),
            HostMsg::GetStats => {
                let stats = self.stats();
                self.send(&DeviceMsg::Stats(stats), out)
            }
            HostMsg::Reboot => {
                self.reboot = true;
                self.send(&DeviceMsg::Ack { what: msg.tag() }, out)
            }
        }
    }

    // The set-up messages' handlers are not inlined into `handle` (nor the
    // step into it): each one's temporaries (a plan, a trial map: tens of
    // kilobytes at a board's capacities) are then on the stack only while
    // that message is handled, and receiving a frame costs what decoding
    // and dispatching it does (`stack_peak_bytes` after `Hello`).
    #[inline(never)]
    fn configure<Wr: embedded_io::Write>(
        &mut self,
        msg: &HostMsg,
        w: &WireConfig,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        let Some(cfg) = app_config(w) else {
            return self.error(ErrorCode::InvalidConfig, 0, out);
        };
        if (cfg.particles as usize) > N {
            return self.error(ErrorCode::Capacity, N as u32, out);
        }
        // KLD sampling clamps its particle count to
        // [min_particles, min(max_particles, N)]: a floor above the
        // capacity would make that range empty (found by the
        // `config` fuzz target, fuzz/corpus/config/kld-min-above-capacity).
        let f = &cfg.filter;
        if f.kld.enabled && (f.kld.min_particles as usize) > N {
            return self.error(ErrorCode::Capacity, N as u32, out);
        }
        if f.kld.enabled && !self.kld_allowed {
            return self.error(ErrorCode::Capacity, 0, out);
        }
        match self.app.configure(cfg) {
            Ok(()) => self.ack(msg, out),
            Err(_) => self.error(ErrorCode::InvalidConfig, 0, out),
        }
    }

    #[inline(never)]
    fn add_landmarks<Wr: embedded_io::Write>(
        &mut self,
        msg: &HostMsg,
        first: &u16,
        landmarks: &Vec<WireLandmark, LANDMARKS_PER_MSG>,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        let map = self.app.map();
        match Batch::at(*first, map.len(), landmarks.len()) {
            Batch::Append => {}
            Batch::InPlace(at) => {
                let placed = &map.landmarks()[at..at + landmarks.len()];
                let same = landmarks
                    .iter()
                    .zip(placed)
                    .all(|(w, l)| landmark(w) == Some(*l));
                return self.repeat(msg, same, map.len(), out);
            }
            Batch::OutOfOrder => return self.error(ErrorCode::OutOfOrder, map.len() as u32, out),
        }
        // Whole or not at all: check everything first.
        if map.len() + landmarks.len() > L {
            return self.error(ErrorCode::Capacity, L as u32, out);
        }
        let mut trial = map.clone();
        for (i, w) in landmarks.iter().enumerate() {
            let ok = landmark(w).is_some_and(|l| trial.push(l).is_ok());
            if !ok {
                return self.error(ErrorCode::InvalidMap, i as u32, out);
            }
        }
        *self.app.map_mut() = trial;
        self.ack(msg, out)
    }

    #[inline(never)]
    fn set_plan<Wr: embedded_io::Write>(
        &mut self,
        msg: &HostMsg,
        header: &WirePlanHeader,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        self.plan = match *header {
            WirePlanHeader::Idle => PendingPlan::Idle,
            WirePlanHeader::Random { margin_m, seed } => PendingPlan::Random { margin_m, seed },
            WirePlanHeader::Waypoints => PendingPlan::Waypoints(Vec::new()),
            WirePlanHeader::Commands => PendingPlan::Commands(Vec::new()),
        };
        self.app.set_plan(Plan::Idle);
        self.ack(msg, out)
    }

    #[inline(never)]
    fn add_waypoints<Wr: embedded_io::Write>(
        &mut self,
        msg: &HostMsg,
        first: &u16,
        points: &Vec<[f32; 2], WAYPOINTS_PER_MSG>,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        let PendingPlan::Waypoints(list) = &mut self.plan else {
            return self.error(ErrorCode::InvalidPlan, 0, out);
        };
        let len = list.len();
        match Batch::at(*first, len, points.len()) {
            Batch::Append => {}
            Batch::InPlace(at) => {
                let same = points
                    .iter()
                    .zip(&list[at..])
                    .all(|(p, q)| (p[0], p[1]) == *q);
                return self.repeat(msg, same, len, out);
            }
            Batch::OutOfOrder => return self.error(ErrorCode::OutOfOrder, len as u32, out),
        }
        if len + points.len() > W {
            return self.error(ErrorCode::Capacity, W as u32, out);
        }
        if let Some(i) = points
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return self.error(ErrorCode::InvalidPlan, i as u32, out);
        }
        for p in points {
            // Cannot fail: the capacity was checked above.
            let _ = list.push((p[0], p[1]));
        }
        self.app.set_plan(Plan::Idle);
        self.ack(msg, out)
    }

    #[inline(never)]
    fn add_segments<Wr: embedded_io::Write>(
        &mut self,
        msg: &HostMsg,
        first: &u16,
        segments: &Vec<WireSegment, SEGMENTS_PER_MSG>,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        let PendingPlan::Commands(list) = &mut self.plan else {
            return self.error(ErrorCode::InvalidPlan, 0, out);
        };
        let seg = |s: &WireSegment| Segment {
            speed_mps: s.speed_mps,
            turn_rate_rps: s.turn_rate_rps,
            duration_s: s.duration_s,
        };
        let len = list.len();
        match Batch::at(*first, len, segments.len()) {
            Batch::Append => {}
            Batch::InPlace(at) => {
                let same = segments.iter().zip(&list[at..]).all(|(s, q)| seg(s) == *q);
                return self.repeat(msg, same, len, out);
            }
            Batch::OutOfOrder => return self.error(ErrorCode::OutOfOrder, len as u32, out),
        }
        if len + segments.len() > W {
            return self.error(ErrorCode::Capacity, W as u32, out);
        }
        if let Some(i) = segments
            .iter()
            .position(|s| Plan::<1>::commands(&[seg(s)]).is_err())
        {
            return self.error(ErrorCode::InvalidPlan, i as u32, out);
        }
        for s in segments {
            let _ = list.push(seg(s));
        }
        self.app.set_plan(Plan::Idle);
        self.ack(msg, out)
    }
    #[inline(never)]
    fn reset<Wr: embedded_io::Write>(
        &mut self,
        msg: &HostMsg,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        let plan = match &self.plan {
            PendingPlan::Idle => Ok(Plan::Idle),
            PendingPlan::Random { margin_m, seed } => {
                Plan::random(*self.app.map().bounds(), *margin_m, *seed)
            }
            PendingPlan::Waypoints(points) => Plan::waypoints(points),
            PendingPlan::Commands(segments) => Plan::commands(segments),
        };
        let Ok(plan) = plan else {
            return self.error(ErrorCode::InvalidPlan, 0, out);
        };
        match self.app.restart(plan) {
            Ok(()) => self.ack(msg, out),
            Err(ConfigError::EmptyMap) => self.error(ErrorCode::InvalidMap, 0, out),
            Err(_) => self.error(ErrorCode::InvalidConfig, 0, out),
        }
    }

    #[inline(never)]
    fn step<Wr: embedded_io::Write>(
        &mut self,
        input: &StepInput,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        if !self.app.is_ready() {
            return self.error(ErrorCode::NotReady, 0, out);
        }
        let expected = self.last_seq.wrapping_add(1);
        if input.seq == self.last_seq {
            if let Some(o) = self.last_output {
                // A retransmission or duplicate: answer again, do not step.
                return self.send(&DeviceMsg::StepOutput(o), out);
            }
        }
        // Ahead of the expected seq (within half the range) is a gap of lost
        // steps; behind it is stale.
        let gap = input.seq.wrapping_sub(self.last_seq);
        if gap == 0 || gap > u32::MAX / 2 {
            self.stats.out_of_order = self.stats.out_of_order.wrapping_add(1);
            return self.error(ErrorCode::OutOfOrder, expected, out);
        }
        if input.detections.len() > MAX_DETECTIONS {
            return self.error(ErrorCode::Capacity, MAX_DETECTIONS as u32, out);
        }
        if !(input.dt_s.is_finite() && input.dt_s > 0.0) {
            return self.error(ErrorCode::InvalidConfig, 0, out);
        }
        let lost = gap - 1;
        self.stats.out_of_order = self.stats.out_of_order.wrapping_add(lost);
        let dt = input.dt_s * gap as f32;
        let t0 = self.counter.map(|c| c());
        let stepped = step_app(&mut self.app, input, dt, self.dropped_frames);
        let cycles = match (self.counter, t0) {
            (Some(c), Some(t0)) => c().wrapping_sub(t0),
            _ => 0,
        };
        match stepped {
            Ok(mut wire) => {
                wire.step_cycles = cycles;
                self.last_seq = input.seq;
                self.last_output = Some(wire);
                self.send(&DeviceMsg::StepOutput(wire), out)
            }
            // The filter cannot take the step's motion (a fixed-point
            // filter's range): the step's inputs were refused, and nothing
            // changed.
            Err(StepError::Motion(_)) => self.error(ErrorCode::InvalidConfig, INVALID_MOTION, out),
            Err(_) => self.error(ErrorCode::Internal, input.seq, out),
        }
    }

    #[inline(never)]
    fn particles<Wr: embedded_io::Write>(
        &mut self,
        seq: u32,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        // Right after `Reset` no step has run and `last_seq` is 0: seq 0
        // is the initial cloud (SPEC.md §8), which the host's Fig. 4 and
        // Fig. 7b draw.
        if !self.app.is_ready() {
            return self.error(ErrorCode::NotReady, 0, out);
        }
        if seq != self.last_seq {
            return self.error(ErrorCode::OutOfOrder, self.last_seq, out);
        }
        let total = self.app.filter().len();
        let mut offset = 0usize;
        loop {
            let end = (offset + PARTICLES_PER_CHUNK).min(total);
            let mut chunk = Vec::new();
            {
                let f = self.app.filter();
                let (xs, ys, ts, ws) = (f.xs(), f.ys(), f.thetas(), f.log_weights());
                for i in offset..end {
                    let _ = chunk.push([
                        A::pos_f32(xs[i]),
                        A::pos_f32(ys[i]),
                        A::angle_f32(ts[i]),
                        A::logw_f32(ws[i]),
                    ]);
                }
            }
            self.send(
                &DeviceMsg::Particles {
                    seq,
                    offset: offset as u32,
                    total: total as u32,
                    particles: chunk,
                },
                out,
            )?;
            offset = end;
            if offset >= total {
                return Ok(());
            }
        }
    }
}
