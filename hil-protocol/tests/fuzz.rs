//! Property tests: the decoder against random bytes, random messages and
//! mutated frames.
//!
//! - no input makes the decoder or the accumulator panic;
//! - every message of the protocol round-trips and fits its bound;
//! - a corrupted frame is never accepted as a message that was not sent
//!   (the CRC rejects it);
//! - after any garbage, a delimiter and a valid frame, the frame is
//!   recovered;
//! - decoding into a slot (`decode_host_into`, `feed_host_into`) gives the
//!   message and the error decoding by value gives, for every body.

// Helpers outside #[test] fns unwrap too: a test fails by panicking.
#![allow(clippy::unwrap_used)]

mod common;

use common::feed_all;
use hil_protocol::*;
use proptest::collection::vec;
use proptest::prelude::*;

/// Any f32, NaNs and infinities included (compared by bytes below).
fn f() -> impl Strategy<Value = f32> {
    any::<u32>().prop_map(f32::from_bits)
}

fn hvec<T: Clone + core::fmt::Debug, const N: usize>(
    s: impl Strategy<Value = T>,
) -> impl Strategy<Value = heapless::Vec<T, N>> {
    vec(s, 0..=N).prop_map(|v| heapless::Vec::from_slice(&v).unwrap())
}

fn f3() -> impl Strategy<Value = [f32; 3]> {
    [f(), f(), f()]
}

fn config() -> impl Strategy<Value = WireConfig> {
    let init = prop_oneof![
        Just(WireInit::Global),
        (f3(), f3()).prop_map(|(pose, sigma)| WireInit::Around { pose, sigma }),
    ];
    (
        vec(f(), 45),
        any::<(u32, u32, u64, u32, u32)>(),
        any::<[u8; 6]>(),
        init,
    )
        .prop_map(
            |(v, (ticks_per_rev, particles, seed, kmin, kmax), u, init)| WireConfig {
                wheel_radius_m: v[0],
                wheel_base_m: v[1],
                ticks_per_rev,
                max_speed_mps: v[2],
                max_turn_rate_rps: v[3],
                bearing_sigma_rad: v[4],
                outlier_prob: v[5],
                fov_half_rad: v[6],
                motion_d_per_m: v[7],
                motion_d_per_rad: v[8],
                motion_rad_per_rad: v[9],
                motion_rad_per_m: v[10],
                motion_floor_m: v[11],
                motion_floor_rad: v[12],
                integration: u[0],
                resampler: u[1],
                resample_ess: v[13],
                temper_ess: v[14],
                stage_ess: v[15],
                max_stages: u[2],
                roughening: v[16],
                robust_stages_below_m: v[37],
                class_confusion: v[28],
                recovery_alpha_slow: v[29],
                recovery_alpha_fast: v[30],
                recovery_ratio: v[31],
                recovery_max_fraction: v[32],
                kld_enabled: u[4],
                kld_epsilon: v[33],
                kld_z: v[34],
                kld_bin_xy_m: v[35],
                kld_bin_theta_rad: v[36],
                kld_min_particles: kmin,
                kld_max_particles: kmax,
                camera_enabled: u[5],
                camera_miss_prob: v[38],
                camera_extra_prob: v[39],
                camera_edge_margin_rad: v[40],
                camera_outside_ll: v[41],
                camera_lik_reference: v[42],
                camera_lost_spread_m: v[43],
                driver_speed_mps: v[17],
                driver_proximity_m: v[18],
                driver_stop_radius_m: v[19],
                driver_heading_gain: v[20],
                driver_max_turn_rate_rps: v[21],
                driver_approach_gain: v[22],
                particles,
                init,
                start_pose: [v[23], v[24], v[25]],
                steer: u[3],
                confident_position_m: v[26],
                confident_heading_rad: v[27],
                guard_margin_m: v[44],
                seed,
            },
        )
}

fn step_input() -> impl Strategy<Value = StepInput> {
    let det = (f(), any::<u8>(), any::<Option<u16>>()).prop_map(|(bearing_rad, class, id)| {
        WireDetection {
            bearing_rad,
            class,
            landmark_id: id,
        }
    });
    (
        any::<(u32, i32, i32, Option<u8>)>(),
        f(),
        hvec::<_, DETECTIONS_PER_STEP>(det),
    )
        .prop_map(
            |((seq, left_ticks, right_ticks, sensor_error), dt_s, detections)| StepInput {
                seq,
                dt_s,
                left_ticks,
                right_ticks,
                sensor_error,
                detections,
            },
        )
}

fn host_msg() -> impl Strategy<Value = HostMsg> {
    let landmark = (any::<u16>(), f(), f(), any::<u8>())
        .prop_map(|(id, x, y, class)| WireLandmark { id, x, y, class });
    let segment = (f(), f(), f()).prop_map(|(speed_mps, turn_rate_rps, duration_s)| WireSegment {
        speed_mps,
        turn_rate_rps,
        duration_s,
    });
    let header = prop_oneof![
        Just(WirePlanHeader::Idle),
        (f(), any::<u64>()).prop_map(|(margin_m, seed)| WirePlanHeader::Random { margin_m, seed }),
        Just(WirePlanHeader::Waypoints),
        Just(WirePlanHeader::Commands),
    ];
    prop_oneof![
        any::<u8>().prop_map(|protocol_version| HostMsg::Hello { protocol_version }),
        config().prop_map(HostMsg::Configure),
        [f(), f(), f(), f()].prop_map(|bounds| HostMsg::ClearMap { bounds }),
        (any::<u16>(), hvec(landmark))
            .prop_map(|(first, landmarks)| HostMsg::AddLandmarks { first, landmarks }),
        header.prop_map(HostMsg::SetPlan),
        (any::<u16>(), hvec([f(), f()]))
            .prop_map(|(first, points)| HostMsg::AddWaypoints { first, points }),
        (any::<u16>(), hvec(segment))
            .prop_map(|(first, segments)| HostMsg::AddSegments { first, segments }),
        Just(HostMsg::Reset),
        step_input().prop_map(HostMsg::Step),
        any::<u32>().prop_map(|seq| HostMsg::RequestParticles { seq }),
        Just(HostMsg::GetStats),
        Just(HostMsg::Reboot),
    ]
}

fn device_msg() -> impl Strategy<Value = DeviceMsg> {
    let out = (
        any::<(u32, u16, u16, u8, u8, u32, u32)>(),
        vec(f(), 17),
        any::<u8>(),
    )
        .prop_map(
            |((seq, used, rejected, stages, flags, plan_index, dropped_frames), v, drive_mode)| {
                StepOutput {
                    seq,
                    estimate: [v[0], v[1], v[2]],
                    cov: [v[3], v[4], v[5], v[6], v[7], v[8]],
                    n_eff: v[9],
                    odometry: [v[10], v[11], v[12]],
                    wheels: [v[13], v[14]],
                    command: [v[15], v[16]],
                    used,
                    rejected,
                    stages,
                    flags,
                    plan_index,
                    dropped_frames,
                    drive_mode,
                    step_cycles: seq.wrapping_mul(7),
                }
            },
        );
    prop_oneof![
        any::<(u8, u32, u16, u16, u16)>().prop_map(|(v, p, l, w, d)| DeviceMsg::Hello {
            protocol_version: v,
            particle_capacity: p,
            landmark_capacity: l,
            plan_capacity: w,
            max_detections: d,
            boot: p ^ 0x5a5a,
            arith: if v % 2 == 0 {
                Arithmetic::Float
            } else {
                Arithmetic::Fixed
            },
        }),
        any::<u8>().prop_map(|what| DeviceMsg::Ack { what }),
        out.prop_map(DeviceMsg::StepOutput),
        (any::<(u32, u32, u32)>(), hvec([f(), f(), f(), f()])).prop_map(
            |((seq, offset, total), particles)| DeviceMsg::Particles {
                seq,
                offset,
                total,
                particles,
            }
        ),
        any::<[u32; 6]>().prop_map(|s| DeviceMsg::Stats(LinkStats {
            frames_ok: s[0],
            crc_errors: s[1],
            decode_errors: s[2],
            overflows: s[3],
            out_of_order: s[4],
            stack_peak_bytes: s[5],
        })),
        (0..ErrorCode::ALL.len(), any::<u32>()).prop_map(|(i, detail)| DeviceMsg::Error {
            code: ErrorCode::ALL[i],
            detail,
        }),
    ]
}

/// The postcard body: messages are compared by it, so NaNs compare equal
/// to themselves.
fn body<T: serde::Serialize>(msg: &T) -> Vec<u8> {
    postcard::to_slice(msg, &mut [0u8; 1024]).unwrap().to_vec()
}

fn frame<T: serde::Serialize>(msg: &T) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_frame(msg, &mut buf).unwrap();
    buf[..n].to_vec()
}

/// A frame around any body: version byte and CRC valid, so the body
/// reaches the message decoder whatever it holds.
fn frame_of_body(body: &[u8]) -> Vec<u8> {
    let mut raw = vec![PROTOCOL_VERSION];
    raw.extend_from_slice(body);
    let crc = checksum(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    let mut out = vec![0u8; cobs::max_encoding_length(raw.len()) + 1];
    let n = cobs::encode(&raw, &mut out);
    out.truncate(n);
    out.push(0);
    out
}

/// Both decoders on one frame: the same message (by its encoding) or the
/// same error, whatever the slot held before.
fn decoders_agree(frame: &[u8], slot: &mut HostMsg) -> core::result::Result<(), TestCaseError> {
    let by_value = decode_host(&mut frame.to_vec());
    let in_place = decode_host_into(&mut frame.to_vec(), slot);
    match (by_value, in_place) {
        (Ok(m), Ok(())) => prop_assert_eq!(body(&m), body(slot)),
        (Err(a), Err(b)) => prop_assert_eq!(a, b),
        (a, b) => prop_assert!(false, "by value {:?}, in place {:?}", a, b),
    }
    Ok(())
}

/// One way a link can damage a stream.
#[derive(Clone, Debug)]
enum Mutation {
    FlipBit { at: usize, bit: u8 },
    Drop { at: usize },
    Duplicate { at: usize },
    Insert { at: usize, byte: u8 },
    Truncate { at: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Mutation::FlipBit { at, bit }),
        any::<usize>().prop_map(|at| Mutation::Drop { at }),
        any::<usize>().prop_map(|at| Mutation::Duplicate { at }),
        (any::<usize>(), any::<u8>()).prop_map(|(at, byte)| Mutation::Insert { at, byte }),
        any::<usize>().prop_map(|at| Mutation::Truncate { at }),
    ]
}

fn apply(stream: &mut Vec<u8>, m: &Mutation) {
    if stream.is_empty() {
        return;
    }
    let i = |at: usize| at % stream.len();
    match *m {
        Mutation::FlipBit { at, bit } => {
            let k = i(at);
            stream[k] ^= 1 << bit;
        }
        Mutation::Drop { at } => {
            stream.remove(i(at));
        }
        Mutation::Duplicate { at } => {
            let k = i(at);
            stream.insert(k, stream[k]);
        }
        Mutation::Insert { at, byte } => {
            let k = i(at);
            stream.insert(k, byte);
        }
        Mutation::Truncate { at } => {
            stream.truncate(i(at));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn random_bytes_never_panic(bytes in vec(any::<u8>(), 0..2048), chunk in 1usize..300) {
        let _ = feed_all::<HostMsg>(&bytes, chunk);
        let _ = feed_all::<DeviceMsg>(&bytes, chunk);
        let _ = decode_host(&mut bytes.clone());
        let _ = decode_device(&mut bytes.clone());
        // A small accumulator overflows often.
        let mut acc = FrameAccumulator::<8>::new();
        let mut window = &bytes[..];
        loop {
            window = match acc.feed::<HostMsg>(window) {
                FeedResult::Consumed => break,
                FeedResult::Success { remaining, .. } | FeedResult::Error { remaining, .. } => remaining,
            };
        }
    }

    #[test]
    fn host_messages_round_trip_within_bounds(msg in host_msg()) {
        let f = frame(&msg);
        prop_assert!(f.len() <= MAX_HOST_FRAME_LEN);
        prop_assert!(body(&msg).len() <= HostMsg::MAX_WIRE_LEN);
        prop_assert_eq!(f.iter().position(|&b| b == 0), Some(f.len() - 1));
        let back = decode_host(&mut f.clone()).unwrap();
        prop_assert_eq!(body(&back), body(&msg));
        prop_assert_eq!(back.tag(), msg.tag());
    }

    #[test]
    fn device_messages_round_trip_within_bounds(msg in device_msg()) {
        let f = frame(&msg);
        prop_assert!(f.len() <= MAX_DEVICE_FRAME_LEN);
        prop_assert!(body(&msg).len() <= DeviceMsg::MAX_WIRE_LEN);
        prop_assert_eq!(f.iter().position(|&b| b == 0), Some(f.len() - 1));
        let back = decode_device(&mut f.clone()).unwrap();
        prop_assert_eq!(body(&back), body(&msg));
    }

    #[test]
    fn a_clean_stream_is_recovered_in_any_chunking(
        msgs in vec(host_msg(), 1..6),
        chunk in 1usize..700,
    ) {
        let stream: Vec<u8> = msgs.iter().flat_map(frame).collect();
        let got = feed_all::<HostMsg>(&stream, chunk);
        prop_assert_eq!(got.len(), msgs.len());
        for (g, m) in got.iter().zip(&msgs) {
            prop_assert_eq!(body(g.as_ref().unwrap()), body(m));
        }
    }

    #[test]
    fn corrupted_frames_are_never_misread_and_the_link_resyncs(
        msgs in vec(host_msg(), 1..4),
        mutations in vec(mutation(), 1..5),
        chunk in 1usize..700,
        last in host_msg(),
    ) {
        let sent: Vec<Vec<u8>> = msgs.iter().map(body).collect();
        let mut stream: Vec<u8> = msgs.iter().flat_map(frame).collect();
        for m in &mutations {
            apply(&mut stream, m);
        }
        // Whatever survived: every message accepted was one that was sent.
        for r in feed_all::<HostMsg>(&stream, chunk).iter().flatten() {
            prop_assert!(sent.contains(&body(r)), "accepted a message never sent: {:?}", r);
        }
        // Resync: a delimiter, then a valid frame, is always recovered.
        stream.push(0x00);
        stream.extend_from_slice(&frame(&last));
        let got = feed_all::<HostMsg>(&stream, chunk);
        let tail = got.last().unwrap().as_ref().unwrap();
        prop_assert_eq!(body(tail), body(&last));
    }

    #[test]
    fn device_frames_resync_after_garbage(
        garbage in vec(any::<u8>(), 0..2000),
        msg in device_msg(),
        chunk in 1usize..700,
    ) {
        let mut stream = garbage;
        stream.push(0x00);
        stream.extend_from_slice(&frame(&msg));
        let got = feed_all::<DeviceMsg>(&stream, chunk);
        let tail = got.last().unwrap().as_ref().unwrap();
        prop_assert_eq!(body(tail), body(&msg));
    }

    /// Deterministic for a flip in a data byte (CRC-32C catches every
    /// single-bit error); for a COBS code byte, with probability 1 - 2^-32.
    #[test]
    fn a_single_bit_flip_is_rejected(msg in host_msg(), at in any::<usize>(), bit in 0u8..8) {
        let mut f = frame(&msg);
        let k = at % (f.len() - 1); // not the delimiter
        f[k] ^= 1 << bit;
        for r in feed_all::<HostMsg>(&f, f.len()) {
            prop_assert!(r.is_err(), "a flipped frame decoded: {:?}", r);
        }
    }

    #[test]
    fn decoding_into_a_slot_gives_the_message(msg in host_msg(), before in host_msg()) {
        let mut slot = before;
        decode_host_into(&mut frame(&msg), &mut slot).unwrap();
        prop_assert_eq!(body(&slot), body(&msg));
    }

    /// Bodies the CRC lets through: a message's, damaged (cut short, a bit
    /// flipped, a byte inserted: a batch over capacity, an unknown tag, a
    /// bad option byte, trailing bytes), and random bytes.
    #[test]
    fn decoding_into_a_slot_agrees_with_decoding_by_value(
        msg in host_msg(),
        mutations in vec(mutation(), 0..3),
        noise in vec(any::<u8>(), 0..64),
        before in host_msg(),
    ) {
        let mut damaged = body(&msg);
        for m in &mutations {
            apply(&mut damaged, m);
        }
        let mut slot = before.clone();
        decoders_agree(&frame_of_body(&damaged), &mut slot)?;
        let mut slot = before;
        decoders_agree(&frame_of_body(&noise), &mut slot)?;
    }

    #[test]
    fn feeding_into_a_slot_agrees_with_feeding_by_value(
        msgs in vec(host_msg(), 1..4),
        mutations in vec(mutation(), 0..4),
        chunk in 1usize..700,
    ) {
        let mut stream: Vec<u8> = msgs.iter().flat_map(frame).collect();
        for m in &mutations {
            apply(&mut stream, m);
        }
        let by_value = feed_all::<HostMsg>(&stream, chunk);
        let mut acc = FrameAccumulator::<MAX_FRAME_LEN>::new();
        let mut slot = HostMsg::Reset;
        let mut in_place = Vec::new();
        for piece in stream.chunks(chunk) {
            let mut window = piece;
            loop {
                window = match acc.feed_host_into(window, &mut slot) {
                    FeedResult::Consumed => break,
                    FeedResult::Success { remaining, .. } => {
                        in_place.push(Ok(body(&slot)));
                        remaining
                    }
                    FeedResult::Error { error, remaining } => {
                        in_place.push(Err(error));
                        remaining
                    }
                };
            }
        }
        let by_value: Vec<_> = by_value.into_iter().map(|r| r.map(|m| body(&m))).collect();
        prop_assert_eq!(by_value, in_place);
    }
}
