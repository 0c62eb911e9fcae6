//! Sample messages shared by the integration tests.
#![allow(dead_code)]

use hil_protocol::*;

/// A configuration with the firmware's default values (`AppConfig::default`).
pub fn default_config() -> WireConfig {
    WireConfig {
        wheel_radius_m: 0.05,
        wheel_base_m: 0.3,
        ticks_per_rev: 1024,
        max_speed_mps: 1.5,
        max_turn_rate_rps: 2.0,
        bearing_sigma_rad: 2.0 * core::f32::consts::PI / 180.0,
        outlier_prob: 0.02,
        fov_half_rad: core::f32::consts::PI,
        motion_d_per_m: 0.02,
        motion_d_per_rad: 0.005,
        motion_rad_per_rad: 0.03,
        motion_rad_per_m: 0.12,
        motion_floor_m: 0.002,
        motion_floor_rad: 0.001,
        integration: 1,
        resampler: 0,
        resample_ess: 0.2,
        temper_ess: 0.1,
        stage_ess: 0.5,
        max_stages: 8,
        roughening: 1.0,
        robust_stages_below_m: 2.0,
        class_confusion: 0.0,
        recovery_alpha_slow: 0.000_25,
        recovery_alpha_fast: 0.005,
        recovery_ratio: 0.5,
        recovery_max_fraction: 1.0,
        kld_enabled: 0,
        kld_epsilon: 0.05,
        kld_z: 2.326,
        kld_bin_xy_m: 0.25,
        kld_bin_theta_rad: 5.0 * core::f32::consts::PI / 180.0,
        kld_min_particles: 200,
        kld_max_particles: 5000,
        camera_enabled: 1,
        camera_miss_prob: 0.05,
        camera_extra_prob: 0.1,
        camera_edge_margin_rad: 0.07,
        camera_outside_ll: -20.0,
        camera_lik_reference: 0.2,
        camera_lost_spread_m: 2.0,
        driver_speed_mps: 1.0,
        driver_proximity_m: 1.0,
        driver_stop_radius_m: 0.05,
        driver_heading_gain: 2.0,
        driver_max_turn_rate_rps: 1.5,
        driver_approach_gain: 1.0,
        particles: 1000,
        init: WireInit::Global,
        start_pose: [0.0; 3],
        steer: 0,
        confident_position_m: 1.0,
        confident_heading_rad: 0.2,
        guard_margin_m: 0.5,
        seed: 1,
    }
}

/// A configuration whose every float is a short exact value, for golden
/// bytes a reader can check by hand.
pub fn golden_config() -> WireConfig {
    WireConfig {
        wheel_radius_m: 0.5,
        wheel_base_m: 2.0,
        ticks_per_rev: 1024,
        max_speed_mps: 1.5,
        max_turn_rate_rps: 2.0,
        bearing_sigma_rad: 0.25,
        outlier_prob: 0.0,
        fov_half_rad: 1.0,
        motion_d_per_m: 0.5,
        motion_d_per_rad: 0.25,
        motion_rad_per_rad: 0.5,
        motion_rad_per_m: 0.25,
        motion_floor_m: 0.0,
        motion_floor_rad: 0.0,
        integration: 1,
        resampler: 3,
        resample_ess: 0.5,
        temper_ess: 0.25,
        stage_ess: 0.5,
        max_stages: 8,
        roughening: 1.0,
        robust_stages_below_m: 2.0,
        class_confusion: 0.125,
        recovery_alpha_slow: 0.25,
        recovery_alpha_fast: 0.5,
        recovery_ratio: 0.5,
        recovery_max_fraction: 1.0,
        kld_enabled: 1,
        kld_epsilon: 0.0625,
        kld_z: 2.0,
        kld_bin_xy_m: 0.25,
        kld_bin_theta_rad: 0.125,
        kld_min_particles: 100,
        kld_max_particles: 300,
        camera_enabled: 1,
        camera_miss_prob: 0.0625,
        camera_extra_prob: 0.125,
        camera_edge_margin_rad: 0.0625,
        camera_outside_ll: -16.0,
        camera_lik_reference: 0.25,
        camera_lost_spread_m: 2.0,
        driver_speed_mps: 1.0,
        driver_proximity_m: 1.0,
        driver_stop_radius_m: 0.25,
        driver_heading_gain: 2.0,
        driver_max_turn_rate_rps: 1.5,
        driver_approach_gain: 1.0,
        particles: 300,
        init: WireInit::Around {
            pose: [1.0, -1.0, 0.5],
            sigma: [0.5, 0.5, 0.25],
        },
        start_pose: [1.0, -1.0, 0.5],
        steer: 2,
        confident_position_m: 1.0,
        confident_heading_rad: 0.25,
        guard_margin_m: 0.5,
        seed: 300,
    }
}

/// A step with `n` detections, as a simulated run produces them: a step
/// count in the thousands, cumulative ticks in the hundred thousands,
/// recognised landmarks with small ids.
pub fn representative_step(n: usize) -> HostMsg {
    let mut detections = heapless::Vec::new();
    for i in 0..n {
        detections
            .push(WireDetection {
                bearing_rad: -1.2 + 0.06 * i as f32,
                class: (i % 3) as u8,
                landmark_id: Some(i as u16),
            })
            .unwrap();
    }
    HostMsg::Step(StepInput {
        seq: 1000,
        dt_s: 0.1,
        left_ticks: 123_456,
        right_ticks: 118_001,
        sensor_error: None,
        detections,
    })
}

/// The answer to a representative step.
pub fn representative_output() -> DeviceMsg {
    DeviceMsg::StepOutput(StepOutput {
        seq: 1000,
        estimate: [3.21, -4.56, 1.234],
        cov: [0.01, 0.001, -0.0005, 0.012, 0.0007, 0.0004],
        n_eff: 612.5,
        odometry: [3.3, -4.4, 1.2],
        wheels: [0.95, 1.05],
        command: [1.0, 0.333],
        used: 1,
        rejected: 0,
        stages: 1,
        flags: StepOutput::FLAG_STEERED_ON_ESTIMATE,
        plan_index: 3,
        dropped_frames: 0,
        drive_mode: 0,
        step_cycles: 1_234_567,
    })
}

pub fn landmarks(n: usize) -> heapless::Vec<WireLandmark, LANDMARKS_PER_MSG> {
    (0..n)
        .map(|i| WireLandmark {
            id: i as u16,
            x: i as f32,
            y: 1.0 - i as f32,
            class: (i % 3) as u8,
        })
        .collect()
}

/// One message of every host kind (and every plan header), with values a
/// reader can check by hand.
pub fn every_host_msg() -> Vec<HostMsg> {
    let mut step = StepInput {
        seq: 1,
        dt_s: 0.5,
        left_ticks: 300,
        right_ticks: -2,
        sensor_error: None,
        detections: heapless::Vec::new(),
    };
    step.detections
        .push(WireDetection {
            bearing_rad: 0.25,
            class: 2,
            landmark_id: Some(5),
        })
        .unwrap();
    step.detections
        .push(WireDetection {
            bearing_rad: -1.0,
            class: 1,
            landmark_id: None,
        })
        .unwrap();
    vec![
        HostMsg::Hello {
            protocol_version: PROTOCOL_VERSION,
        },
        HostMsg::Configure(golden_config()),
        HostMsg::ClearMap {
            bounds: [-2.0, 2.0, -1.0, 1.0],
        },
        HostMsg::AddLandmarks {
            first: 32,
            landmarks: landmarks(2),
        },
        HostMsg::SetPlan(WirePlanHeader::Idle),
        HostMsg::SetPlan(WirePlanHeader::Random {
            margin_m: 1.0,
            seed: 300,
        }),
        HostMsg::SetPlan(WirePlanHeader::Waypoints),
        HostMsg::SetPlan(WirePlanHeader::Commands),
        HostMsg::AddWaypoints {
            first: 0,
            points: heapless::Vec::from_slice(&[[1.0, 2.0], [-1.0, 0.5]]).unwrap(),
        },
        HostMsg::AddSegments {
            first: 300,
            segments: heapless::Vec::from_slice(&[WireSegment {
                speed_mps: 1.0,
                turn_rate_rps: -0.5,
                duration_s: 2.0,
            }])
            .unwrap(),
        },
        HostMsg::Reset,
        HostMsg::Step(step.clone()),
        HostMsg::Step(StepInput {
            seq: 2,
            sensor_error: Some(0),
            detections: heapless::Vec::new(),
            ..step
        }),
        HostMsg::RequestParticles { seq: 128 },
        HostMsg::GetStats,
        HostMsg::Reboot,
    ]
}

/// The step output of the golden bytes (`golden.rs`), also one of
/// [`every_device_msg`].
pub fn sample_step_output() -> StepOutput {
    StepOutput {
        seq: 1,
        estimate: [1.0, -1.0, 0.5],
        cov: [0.25, 0.0, 0.0, 0.25, 0.0, 0.5],
        n_eff: 150.0,
        odometry: [1.0, -1.0, 0.5],
        wheels: [0.5, 1.0],
        command: [0.75, 0.5],
        used: 2,
        rejected: 1,
        stages: 0,
        flags: StepOutput::FLAG_RESAMPLED | StepOutput::FLAG_PLAN_DONE,
        plan_index: 3,
        dropped_frames: 200,
        drive_mode: 1,
        step_cycles: 0x0102_0304,
    }
}

/// One message of every device kind (and every error code).
pub fn every_device_msg() -> Vec<DeviceMsg> {
    let mut v = vec![
        DeviceMsg::Hello {
            protocol_version: PROTOCOL_VERSION,
            particle_capacity: 2000,
            landmark_capacity: 64,
            plan_capacity: 32,
            max_detections: 64,
            boot: 2,
            arith: Arithmetic::Fixed,
        },
        DeviceMsg::Ack { what: 7 },
        DeviceMsg::StepOutput(sample_step_output()),
        DeviceMsg::Particles {
            seq: 1,
            offset: 32,
            total: 33,
            particles: heapless::Vec::from_slice(&[[1.0, -1.0, 0.5, -2.0]]).unwrap(),
        },
        DeviceMsg::Stats(LinkStats {
            frames_ok: 1000,
            crc_errors: 1,
            decode_errors: 2,
            overflows: 0,
            out_of_order: 127,
            stack_peak_bytes: 2048,
        }),
    ];
    for code in ErrorCode::ALL {
        v.push(DeviceMsg::Error {
            code,
            detail: code.as_u8() as u32,
        });
    }
    v
}

/// One host message of every kind with every varint and sequence at its
/// longest: their encodings are the longest possible.
pub fn longest_host_msgs() -> Vec<HostMsg> {
    let mut cfg = golden_config();
    cfg.ticks_per_rev = u32::MAX;
    cfg.particles = u32::MAX;
    cfg.seed = u64::MAX;
    cfg.kld_min_particles = u32::MAX;
    cfg.kld_max_particles = u32::MAX;
    let lm = WireLandmark {
        id: u16::MAX,
        x: 1.0,
        y: 1.0,
        class: 255,
    };
    let det = WireDetection {
        bearing_rad: 1.0,
        class: 255,
        landmark_id: Some(u16::MAX),
    };
    let seg = WireSegment {
        speed_mps: 1.0,
        turn_rate_rps: 1.0,
        duration_s: 1.0,
    };
    vec![
        HostMsg::Hello {
            protocol_version: 255,
        },
        HostMsg::Configure(cfg),
        HostMsg::ClearMap { bounds: [1.0; 4] },
        HostMsg::AddLandmarks {
            first: u16::MAX,
            landmarks: core::iter::repeat_n(lm, LANDMARKS_PER_MSG).collect(),
        },
        HostMsg::SetPlan(WirePlanHeader::Random {
            margin_m: 1.0,
            seed: u64::MAX,
        }),
        HostMsg::AddWaypoints {
            first: u16::MAX,
            points: core::iter::repeat_n([1.0, 1.0], WAYPOINTS_PER_MSG).collect(),
        },
        HostMsg::AddSegments {
            first: u16::MAX,
            segments: core::iter::repeat_n(seg, SEGMENTS_PER_MSG).collect(),
        },
        HostMsg::Reset,
        HostMsg::Step(StepInput {
            seq: u32::MAX,
            dt_s: 1.0,
            left_ticks: i32::MIN,
            right_ticks: i32::MIN,
            sensor_error: Some(255),
            detections: core::iter::repeat_n(det, DETECTIONS_PER_STEP).collect(),
        }),
        HostMsg::RequestParticles { seq: u32::MAX },
        HostMsg::GetStats,
    ]
}

/// One device message of every kind at its longest.
pub fn longest_device_msgs() -> Vec<DeviceMsg> {
    vec![
        DeviceMsg::Hello {
            protocol_version: 255,
            particle_capacity: u32::MAX,
            landmark_capacity: u16::MAX,
            plan_capacity: u16::MAX,
            max_detections: u16::MAX,
            boot: u32::MAX,
            arith: Arithmetic::Fixed,
        },
        DeviceMsg::Ack { what: 255 },
        DeviceMsg::StepOutput(StepOutput {
            seq: u32::MAX,
            estimate: [1.0; 3],
            cov: [1.0; 6],
            n_eff: 1.0,
            odometry: [1.0; 3],
            wheels: [1.0; 2],
            command: [1.0; 2],
            used: u16::MAX,
            rejected: u16::MAX,
            stages: 255,
            flags: 255,
            plan_index: u32::MAX,
            dropped_frames: u32::MAX,
            drive_mode: 255,
            step_cycles: u32::MAX,
        }),
        DeviceMsg::Particles {
            seq: u32::MAX,
            offset: u32::MAX,
            total: u32::MAX,
            particles: core::iter::repeat_n([1.0; 4], PARTICLES_PER_CHUNK).collect(),
        },
        DeviceMsg::Stats(LinkStats {
            frames_ok: u32::MAX,
            crc_errors: u32::MAX,
            decode_errors: u32::MAX,
            overflows: u32::MAX,
            out_of_order: u32::MAX,
            stack_peak_bytes: u32::MAX,
        }),
        DeviceMsg::Error {
            code: ErrorCode::Internal,
            detail: u32::MAX,
        },
    ]
}

/// Encodes a host message into a fresh vector.
pub fn frame_host(msg: &HostMsg) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_host(msg, &mut buf).unwrap();
    buf[..n].to_vec()
}

/// Encodes a device message into a fresh vector.
pub fn frame_device(msg: &DeviceMsg) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_device(msg, &mut buf).unwrap();
    buf[..n].to_vec()
}

/// Feeds `stream` through a fresh accumulator in chunks of `chunk` bytes
/// and collects every result.
pub fn feed_all<T: serde::de::DeserializeOwned>(stream: &[u8], chunk: usize) -> Vec<Result<T>> {
    let mut acc = FrameAccumulator::<MAX_FRAME_LEN>::new();
    let mut out = Vec::new();
    for piece in stream.chunks(chunk.max(1)) {
        let mut window = piece;
        loop {
            window = match acc.feed::<T>(window) {
                FeedResult::Consumed => break,
                FeedResult::Success { msg, remaining } => {
                    out.push(Ok(msg));
                    remaining
                }
                FeedResult::Error { error, remaining } => {
                    out.push(Err(error));
                    remaining
                }
            };
        }
    }
    out
}
