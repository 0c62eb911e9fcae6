//! The hardware-in-the-loop node: the [`App`] behind `hil-protocol` frames.
//!
//! A [`HilNode`] takes the bytes a link delivered, decodes host messages
//! from them, applies each (configuration, map, plan, reset, step, snapshot,
//! statistics) and writes every answer frame to an [`embedded_io::Write`].
//! It is the whole firmware of a HIL board apart from the UART, and the
//! host's in-process (`sil`) target runs the very same code, so the only
//! difference between the two is the processor.
//!
//! Conversions between the wire types and the core's own live here too:
//! [`wire_config`] / [`app_config`], [`wire_landmark`] and the rest.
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

use crate::app::{App, AppConfig, InitMode, SteerSource, StepOutput as AppOutput};
use crate::driver::{DriverConfig, Plan, Progress, Segment};
use crate::filter::{FilterConfig, Kld, Recovery, Resampler};
use crate::hal::{
    BearingSensor, Detection, Detections, EncoderCounts, ErrorKind, ErrorType, Motors,
    WheelEncoders, WheelSpeeds, MAX_DETECTIONS,
};
use crate::map::{Bounds, Class, Landmark};
use crate::model::{DiffDrive, Integration, MotionNoise, Pose};
use heapless::Vec;
use hil_protocol::{
    encode_device, DeviceMsg, ErrorCode, FeedResult, FrameAccumulator, HostMsg, LinkStats,
    StepInput, StepOutput, WireConfig, WireDetection, WireInit, WireLandmark, WirePlanHeader,
    WireSegment, MAX_FRAME_LEN, PARTICLES_PER_CHUNK, PROTOCOL_VERSION,
};

/// The wire form of a configuration.
pub fn wire_config(c: &AppConfig) -> WireConfig {
    let f = &c.filter;
    WireConfig {
        wheel_radius_m: c.robot.wheel_radius_m,
        wheel_base_m: c.robot.wheel_base_m,
        ticks_per_rev: c.robot.ticks_per_rev,
        max_speed_mps: c.robot.max_speed_mps,
        max_turn_rate_rps: c.robot.max_turn_rate_rps,
        bearing_sigma_rad: f.bearing_sigma_rad,
        outlier_prob: f.outlier_prob,
        fov_half_rad: f.fov_half_rad,
        motion_d_per_m: f.motion.d_per_m,
        motion_d_per_rad: f.motion.d_per_rad,
        motion_rad_per_rad: f.motion.rad_per_rad,
        motion_rad_per_m: f.motion.rad_per_m,
        motion_floor_m: f.motion.floor_m,
        motion_floor_rad: f.motion.floor_rad,
        integration: match f.integration {
            Integration::Euler => 0,
            Integration::Midpoint => 1,
        },
        resampler: match f.resampler {
            Resampler::Systematic => 0,
            Resampler::Stratified => 1,
            Resampler::Multinomial => 2,
            Resampler::Residual => 3,
        },
        resample_ess: f.resample_ess,
        temper_ess: f.temper_ess,
        stage_ess: f.stage_ess,
        max_stages: f.max_stages,
        roughening: f.roughening,
        robust_stages_below_m: f.robust_stages_below_m,
        class_confusion: f.class_confusion,
        recovery_alpha_slow: f.recovery.alpha_slow,
        recovery_alpha_fast: f.recovery.alpha_fast,
        recovery_ratio: f.recovery.ratio,
        recovery_max_fraction: f.recovery.max_fraction,
        kld_enabled: u8::from(f.kld.enabled),
        kld_epsilon: f.kld.epsilon,
        kld_z: f.kld.z,
        kld_bin_xy_m: f.kld.bin_xy_m,
        kld_bin_theta_rad: f.kld.bin_theta_rad,
        kld_min_particles: f.kld.min_particles,
        kld_max_particles: f.kld.max_particles,
        driver_speed_mps: c.driver.speed_mps,
        driver_proximity_m: c.driver.proximity_m,
        driver_stop_radius_m: c.driver.stop_radius_m,
        driver_heading_gain: c.driver.heading_gain,
        driver_max_turn_rate_rps: c.driver.max_turn_rate_rps,
        driver_approach_gain: c.driver.approach_gain,
        particles: c.particles,
        init: match c.init {
            InitMode::Global => WireInit::Global,
            InitMode::Around { pose, sigma } => WireInit::Around {
                pose: [pose.x, pose.y, pose.theta],
                sigma,
            },
        },
        start_pose: [c.start_pose.x, c.start_pose.y, c.start_pose.theta],
        steer: match c.steer {
            SteerSource::Auto => 0,
            SteerSource::Estimate => 1,
            SteerSource::Odometry => 2,
        },
        confident_position_m: c.confident_position_m,
        confident_heading_rad: c.confident_heading_rad,
        seed: c.seed,
    }
}

/// The configuration a wire record describes, or `None` for an unknown
/// code (ranges are checked later, by [`AppConfig::validate`]).
pub fn app_config(w: &WireConfig) -> Option<AppConfig> {
    let pose = |p: [f32; 3]| Pose {
        x: p[0],
        y: p[1],
        theta: p[2],
    };
    Some(AppConfig {
        robot: DiffDrive {
            wheel_radius_m: w.wheel_radius_m,
            wheel_base_m: w.wheel_base_m,
            ticks_per_rev: w.ticks_per_rev,
            max_speed_mps: w.max_speed_mps,
            max_turn_rate_rps: w.max_turn_rate_rps,
        },
        filter: FilterConfig {
            bearing_sigma_rad: w.bearing_sigma_rad,
            outlier_prob: w.outlier_prob,
            fov_half_rad: w.fov_half_rad,
            motion: MotionNoise {
                d_per_m: w.motion_d_per_m,
                d_per_rad: w.motion_d_per_rad,
                rad_per_rad: w.motion_rad_per_rad,
                rad_per_m: w.motion_rad_per_m,
                floor_m: w.motion_floor_m,
                floor_rad: w.motion_floor_rad,
            },
            integration: match w.integration {
                0 => Integration::Euler,
                1 => Integration::Midpoint,
                _ => return None,
            },
            resampler: match w.resampler {
                0 => Resampler::Systematic,
                1 => Resampler::Stratified,
                2 => Resampler::Multinomial,
                3 => Resampler::Residual,
                _ => return None,
            },
            resample_ess: w.resample_ess,
            temper_ess: w.temper_ess,
            stage_ess: w.stage_ess,
            max_stages: w.max_stages,
            roughening: w.roughening,
            robust_stages_below_m: w.robust_stages_below_m,
            class_confusion: w.class_confusion,
            recovery: Recovery {
                alpha_slow: w.recovery_alpha_slow,
                alpha_fast: w.recovery_alpha_fast,
                ratio: w.recovery_ratio,
                max_fraction: w.recovery_max_fraction,
            },
            kld: Kld {
                enabled: match w.kld_enabled {
                    0 => false,
                    1 => true,
                    _ => return None,
                },
                epsilon: w.kld_epsilon,
                z: w.kld_z,
                bin_xy_m: w.kld_bin_xy_m,
                bin_theta_rad: w.kld_bin_theta_rad,
                min_particles: w.kld_min_particles,
                max_particles: w.kld_max_particles,
            },
        },
        driver: DriverConfig {
            speed_mps: w.driver_speed_mps,
            proximity_m: w.driver_proximity_m,
            stop_radius_m: w.driver_stop_radius_m,
            heading_gain: w.driver_heading_gain,
            max_turn_rate_rps: w.driver_max_turn_rate_rps,
            approach_gain: w.driver_approach_gain,
        },
        particles: w.particles,
        init: match w.init {
            WireInit::Global => InitMode::Global,
            WireInit::Around { pose: p, sigma } => InitMode::Around {
                pose: pose(p),
                sigma,
            },
        },
        start_pose: pose(w.start_pose),
        steer: match w.steer {
            0 => SteerSource::Auto,
            1 => SteerSource::Estimate,
            2 => SteerSource::Odometry,
            _ => return None,
        },
        confident_position_m: w.confident_position_m,
        confident_heading_rad: w.confident_heading_rad,
        seed: w.seed,
    })
}

/// The wire form of a landmark.
pub fn wire_landmark(l: &Landmark) -> WireLandmark {
    WireLandmark {
        id: l.id,
        x: l.x,
        y: l.y,
        class: l.class.code(),
    }
}

/// The landmark a wire record describes, or `None` for an unknown class.
pub fn landmark(w: &WireLandmark) -> Option<Landmark> {
    Class::from_u8(w.class).map(|class| Landmark::new(w.id, w.x, w.y, class))
}

/// The wire form of a detection.
pub fn wire_detection(d: &Detection) -> WireDetection {
    WireDetection {
        bearing_rad: d.bearing_rad,
        class: d.class.code(),
        landmark_id: d.landmark_id,
    }
}

/// The detection a wire record describes, or `None` for an unknown class.
pub fn detection(w: &WireDetection) -> Option<Detection> {
    Class::from_u8(w.class).map(|class| Detection {
        bearing_rad: w.bearing_rad,
        class,
        landmark_id: w.landmark_id,
    })
}

/// The wire form of a segment.
pub fn wire_segment(s: &Segment) -> WireSegment {
    WireSegment {
        speed_mps: s.speed_mps,
        turn_rate_rps: s.turn_rate_rps,
        duration_s: s.duration_s,
    }
}

/// The wire form of one step's output.
pub fn wire_output(seq: u32, o: &AppOutput, plan_index: u32, dropped_frames: u32) -> StepOutput {
    let e = &o.estimate;
    let mut flags = 0u8;
    let mut set = |on: bool, f: u8| {
        if on {
            flags |= f;
        }
    };
    set(o.update.resampled, StepOutput::FLAG_RESAMPLED);
    set(o.update.reinitialised, StepOutput::FLAG_REINITIALISED);
    set(o.steered_on_estimate, StepOutput::FLAG_STEERED_ON_ESTIMATE);
    set(o.progress == Progress::Done, StepOutput::FLAG_PLAN_DONE);
    set(o.sensor_error.is_some(), StepOutput::FLAG_SENSOR_ERROR);
    StepOutput {
        seq,
        estimate: [e.pose.x, e.pose.y, e.pose.theta],
        cov: e.cov,
        n_eff: o.update.n_eff,
        odometry: [o.odometry.x, o.odometry.y, o.odometry.theta],
        wheels: [o.wheels.left_mps, o.wheels.right_mps],
        command: [o.command.speed_mps, o.command.turn_rate_rps],
        used: o.update.used,
        rejected: o.update.rejected,
        stages: o.update.stages,
        flags,
        plan_index,
        dropped_frames,
    }
}

/// A plan being received in pieces.
#[derive(Clone, Debug)]
enum PendingPlan<const W: usize> {
    Idle,
    Random { margin_m: f32, seed: u64 },
    Waypoints(Vec<(f32, f32), W>),
    Commands(Vec<Segment, W>),
}

/// Encoders that report one step frame's counts.
struct FrameEncoders(EncoderCounts);

impl ErrorType for FrameEncoders {
    type Error = ErrorKind;
}

impl WheelEncoders for FrameEncoders {
    fn read_counts(&mut self) -> Result<EncoderCounts, ErrorKind> {
        Ok(self.0)
    }
}

/// A bearing sensor that reports one step frame's detections (or its
/// error).
struct FrameSensor<'a> {
    detections: &'a [WireDetection],
    error: Option<u8>,
    unknown_class: u16,
}

impl ErrorType for FrameSensor<'_> {
    type Error = ErrorKind;
}

impl BearingSensor for FrameSensor<'_> {
    fn read_detections(&mut self, out: &mut Detections) -> Result<(), ErrorKind> {
        out.clear();
        if let Some(code) = self.error {
            return Err(ErrorKind::from_code(code));
        }
        for w in self.detections {
            match detection(w) {
                Some(d) => {
                    if out.push(d).is_err() {
                        self.unknown_class += 1;
                    }
                }
                None => self.unknown_class += 1,
            }
        }
        Ok(())
    }
}

/// Motors whose set-point goes into the step's answer.
struct FrameMotors(WheelSpeeds);

impl ErrorType for FrameMotors {
    type Error = ErrorKind;
}

impl Motors for FrameMotors {
    fn set_wheel_speeds(&mut self, speeds: WheelSpeeds) -> Result<(), ErrorKind> {
        self.0 = speeds;
        Ok(())
    }
}

/// The HIL node: an [`App`] of `N` particles, `L` landmarks and `W` plan
/// entries, driven by host frames.
pub struct HilNode<const N: usize, const L: usize, const W: usize> {
    app: App<N, L, W>,
    rx: FrameAccumulator<MAX_FRAME_LEN>,
    tx: [u8; MAX_FRAME_LEN],
    plan: PendingPlan<W>,
    /// The last executed step's `seq` (0: none since reset).
    last_seq: u32,
    last_output: Option<StepOutput>,
    stats: LinkStats,
    dropped_frames: u32,
}

impl<const N: usize, const L: usize, const W: usize> Default for HilNode<N, L, W> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const L: usize, const W: usize> HilNode<N, L, W> {
    /// A node waiting for its configuration.
    pub fn new() -> Self {
        HilNode {
            app: App::unconfigured(Bounds::square(1.0)),
            rx: FrameAccumulator::new(),
            tx: [0; MAX_FRAME_LEN],
            plan: PendingPlan::Idle,
            last_seq: 0,
            last_output: None,
            stats: LinkStats::default(),
            dropped_frames: 0,
        }
    }

    /// The app (to inspect it in tests and on the host).
    pub fn app(&self) -> &App<N, L, W> {
        &self.app
    }

    /// What the node has counted on its link.
    pub fn stats(&self) -> LinkStats {
        self.stats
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
            window = match self.rx.feed::<HostMsg>(window) {
                FeedResult::Consumed => break,
                FeedResult::Success { msg, remaining } => {
                    self.stats.frames_ok = self.stats.frames_ok.wrapping_add(1);
                    self.handle(&msg, out)?;
                    remaining
                }
                FeedResult::Error { error, remaining } => {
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
                    )?;
                    remaining
                }
            };
        }
        Ok(())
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
                    },
                    out,
                )
            }
            HostMsg::Configure(w) => {
                let Some(cfg) = app_config(w) else {
                    return self.error(ErrorCode::InvalidConfig, 0, out);
                };
                if (cfg.particles as usize) > N {
                    return self.error(ErrorCode::Capacity, N as u32, out);
                }
                match self.app.configure(cfg) {
                    Ok(()) => self.ack(msg, out),
                    Err(_) => self.error(ErrorCode::InvalidConfig, 0, out),
                }
            }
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
            HostMsg::AddLandmarks { landmarks } => {
                // Whole or not at all: check everything first.
                let map = self.app.map();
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
            HostMsg::SetPlan(header) => {
                self.plan = match *header {
                    WirePlanHeader::Idle => PendingPlan::Idle,
                    WirePlanHeader::Random { margin_m, seed } => {
                        PendingPlan::Random { margin_m, seed }
                    }
                    WirePlanHeader::Waypoints => PendingPlan::Waypoints(Vec::new()),
                    WirePlanHeader::Commands => PendingPlan::Commands(Vec::new()),
                };
                self.app.set_plan(Plan::Idle);
                self.ack(msg, out)
            }
            HostMsg::AddWaypoints { points } => {
                let PendingPlan::Waypoints(list) = &mut self.plan else {
                    return self.error(ErrorCode::InvalidPlan, 0, out);
                };
                if list.len() + points.len() > W {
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
            HostMsg::AddSegments { segments } => {
                let PendingPlan::Commands(list) = &mut self.plan else {
                    return self.error(ErrorCode::InvalidPlan, 0, out);
                };
                if list.len() + segments.len() > W {
                    return self.error(ErrorCode::Capacity, W as u32, out);
                }
                let seg = |s: &WireSegment| Segment {
                    speed_mps: s.speed_mps,
                    turn_rate_rps: s.turn_rate_rps,
                    duration_s: s.duration_s,
                };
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
            HostMsg::Reset => self.reset(msg, out),
            HostMsg::Step(input) => self.step(input, out),
            HostMsg::RequestParticles { seq } => self.particles(*seq, out),
            HostMsg::GetStats => {
                let stats = self.stats;
                self.send(&DeviceMsg::Stats(stats), out)
            }
        }
    }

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
        if self.app.map().is_empty() {
            return self.error(ErrorCode::InvalidMap, 0, out);
        }
        self.app.set_plan(plan);
        match self.app.reset() {
            Ok(()) => self.ack(msg, out),
            Err(_) => self.error(ErrorCode::InvalidConfig, 0, out),
        }
    }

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
        let mut encoders = FrameEncoders(EncoderCounts {
            left: input.left_ticks,
            right: input.right_ticks,
        });
        let mut sensor = FrameSensor {
            detections: &input.detections,
            error: input.sensor_error,
            unknown_class: 0,
        };
        let mut motors = FrameMotors(WheelSpeeds::STOP);
        let dt = input.dt_s * gap as f32;
        let result = self.app.step(dt, &mut encoders, &mut sensor, &mut motors);
        let unknown = sensor.unknown_class;
        match result {
            Ok(mut o) => {
                o.update.rejected = o.update.rejected.saturating_add(unknown);
                let plan_index = match o.progress {
                    Progress::Active { index } => index,
                    Progress::Done => u32::MAX,
                };
                let wire = wire_output(input.seq, &o, plan_index, self.dropped_frames);
                self.last_seq = input.seq;
                self.last_output = Some(wire);
                self.send(&DeviceMsg::StepOutput(wire), out)
            }
            Err(_) => self.error(ErrorCode::Internal, input.seq, out),
        }
    }

    fn particles<Wr: embedded_io::Write>(
        &mut self,
        seq: u32,
        out: &mut Wr,
    ) -> Result<(), Wr::Error> {
        if !self.app.is_ready() || self.last_output.is_none() {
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
                    let _ = chunk.push([xs[i], ys[i], ts[i], ws[i]]);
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

#[cfg(test)]
mod tests;
