use super::*;
use crate::app::{AppConfig, InitMode, SteerSource};
use crate::driver::{Plan, Segment};
use crate::filter::{Arith, Fixed};
use crate::model::Pose;
use heapless::Vec;
use hil_protocol::{decode_device, encode_host, MAX_FRAME_LEN};
use hil_protocol::{
    Arithmetic, DeviceMsg, ErrorCode, HostMsg, StepInput, WireConfig, WireDetection, WireLandmark,
    WirePlanHeader, WireSegment, PROTOCOL_VERSION,
};
use proptest::prelude::*;

type Node = HilNode<256, 16, 8>;

fn frame(msg: &HostMsg) -> std::vec::Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_host(msg, &mut buf).unwrap();
    buf[..n].to_vec()
}

/// Sends one message and returns every answer.
fn talk<A: Arith>(node: &mut HilNode<256, 16, 8, A>, msg: &HostMsg) -> std::vec::Vec<DeviceMsg> {
    let mut out = std::vec::Vec::new();
    node.receive(&frame(msg), &mut out).unwrap();
    answers(&out)
}

fn answers(bytes: &[u8]) -> std::vec::Vec<DeviceMsg> {
    bytes
        .split_inclusive(|b| *b == 0)
        .map(|f| decode_device(&mut f.to_vec()).unwrap())
        .collect()
}

fn config(particles: u32) -> WireConfig {
    wire_config(&AppConfig {
        particles,
        ..AppConfig::default()
    })
}

fn set_up<A: Arith>(node: &mut HilNode<256, 16, 8, A>) {
    let landmarks: Vec<WireLandmark, 32> = (0..6u16)
        .map(|i| WireLandmark {
            id: i,
            x: [8.0, -8.0, 0.0, 0.0, 6.0, -6.0][usize::from(i)],
            y: [0.0, 0.0, 8.0, -8.0, 6.0, -6.0][usize::from(i)],
            class: (i % 3) as u8,
        })
        .collect();
    let script = [
        HostMsg::Configure(config(200)),
        HostMsg::ClearMap {
            bounds: [-10.0, 10.0, -10.0, 10.0],
        },
        HostMsg::AddLandmarks {
            first: 0,
            landmarks,
        },
        HostMsg::SetPlan(WirePlanHeader::Commands),
        HostMsg::AddSegments {
            first: 0,
            segments: [WireSegment {
                speed_mps: 0.5,
                turn_rate_rps: 0.1,
                duration_s: 10.0,
            }]
            .into_iter()
            .collect(),
        },
        HostMsg::Reset,
    ];
    for msg in &script {
        assert_eq!(
            talk(node, msg),
            [DeviceMsg::Ack { what: msg.tag() }],
            "{msg:?}"
        );
    }
}

fn step(seq: u32, ticks: i32) -> HostMsg {
    use core::f32::consts::{FRAC_PI_2, PI};
    let detections = [0.0f32, PI, FRAC_PI_2, -FRAC_PI_2]
        .iter()
        .enumerate()
        .map(|(i, b)| WireDetection {
            bearing_rad: *b,
            class: (i % 3) as u8,
            landmark_id: Some(i as u16),
        })
        .collect();
    HostMsg::Step(StepInput {
        seq,
        dt_s: 0.1,
        left_ticks: ticks,
        right_ticks: ticks,
        sensor_error: None,
        detections,
    })
}

#[test]
fn config_round_trips_through_the_wire() {
    let mut c = AppConfig::default();
    c.filter.kld.enabled = true;
    c.filter.class_confusion = 0.1;
    c.steer = SteerSource::Odometry;
    c.init = InitMode::Around {
        pose: Pose::new(1.0, 2.0, 0.5),
        sigma: [0.1, 0.2, 0.3],
    };
    assert_eq!(app_config(&wire_config(&c)), Some(c));
    let mut w = wire_config(&c);
    w.resampler = 9;
    assert_eq!(app_config(&w), None);
    // The camera's settings travel too, and bad ones are refused.
    c.filter.camera.miss_prob = 0.125;
    c.guard_margin_m = 2.0;
    assert_eq!(app_config(&wire_config(&c)), Some(c));
    let mut w = wire_config(&c);
    w.camera_enabled = 2;
    assert_eq!(app_config(&w), None);
}

#[test]
fn bad_camera_settings_are_refused_on_the_wire() {
    let mut node = Node::new();
    set_up(&mut node);
    let bad: [fn(&mut WireConfig); 5] = [
        |w| w.camera_miss_prob = 1.0,
        |w| w.camera_extra_prob = f32::NAN,
        |w| w.camera_outside_ll = 1.0,
        |w| w.camera_lik_reference = -0.5,
        |w| w.guard_margin_m = f32::INFINITY,
    ];
    for (i, spoil) in bad.iter().enumerate() {
        let mut w = config(100);
        spoil(&mut w);
        let answer = talk(&mut node, &HostMsg::Configure(w));
        assert!(
            matches!(
                answer[..],
                [DeviceMsg::Error {
                    code: ErrorCode::InvalidConfig,
                    ..
                }]
            ),
            "case {i}: {answer:?}"
        );
    }
}

/// Each node's `Hello` names its arithmetic, and a fixed-point node runs a
/// session whose snapshot comes back in metres and radians.
#[test]
fn the_hello_names_the_arithmetic_and_a_fixed_node_steps() {
    let hello = HostMsg::Hello {
        protocol_version: PROTOCOL_VERSION,
    };
    let arith = |answer: &[DeviceMsg]| match answer {
        [DeviceMsg::Hello { arith, .. }] => *arith,
        other => panic!("{other:?}"),
    };
    assert_eq!(arith(&talk(&mut Node::new(), &hello)), Arithmetic::Float);
    let mut node: HilNode<256, 16, 8, Fixed> = HilNode::new();
    assert_eq!(arith(&talk(&mut node, &hello)), Arithmetic::Fixed);
    set_up(&mut node);
    for seq in 1..=5 {
        match &talk(&mut node, &step(seq, 10 * seq as i32))[..] {
            [DeviceMsg::StepOutput(o)] => assert_eq!(o.seq, seq),
            other => panic!("step {seq}: {other:?}"),
        }
    }
    let chunks = talk(&mut node, &HostMsg::RequestParticles { seq: 5 });
    let mut n = 0;
    for c in &chunks {
        let DeviceMsg::Particles { particles, .. } = c else {
            panic!("{c:?}")
        };
        for p in particles {
            assert!(p[0].abs() <= 10.5 && p[1].abs() <= 10.5, "{p:?}");
            assert!(p[2].abs() <= core::f32::consts::PI, "{p:?}");
            assert_eq!(p[0], Fixed::pos_f32(Fixed::pos(p[0])), "{p:?}");
        }
        n += particles.len();
    }
    assert_eq!(n, 200);
}

/// A step with more motion than the fixed-point filter takes is refused
/// with a clear error and changes nothing: sent again with sane counts, the
/// node goes on exactly as a node that never saw it.
#[test]
fn a_motion_out_of_the_fixed_range_is_refused_and_changes_nothing() {
    let mut hit: HilNode<256, 16, 8, Fixed> = HilNode::new();
    set_up(&mut hit);
    let mut clean = hit.clone();
    for seq in 1..=3 {
        let a = talk(&mut hit, &step(seq, 10 * seq as i32));
        assert_eq!(a, talk(&mut clean, &step(seq, 10 * seq as i32)));
    }
    // A million ticks in a step: hundreds of metres.
    assert_eq!(
        talk(&mut hit, &step(4, 1_000_000)),
        [DeviceMsg::Error {
            code: ErrorCode::InvalidConfig,
            detail: INVALID_MOTION,
        }]
    );
    for seq in 4..=6 {
        let a = talk(&mut hit, &step(seq, 10 * seq as i32));
        assert!(matches!(a[..], [DeviceMsg::StepOutput(_)]), "{a:?}");
        assert_eq!(
            a,
            talk(&mut clean, &step(seq, 10 * seq as i32)),
            "step {seq}"
        );
    }
    // The float filter takes any finite motion.
    let mut float = Node::new();
    set_up(&mut float);
    let a = talk(&mut float, &step(1, 1_000_000));
    assert!(matches!(a[..], [DeviceMsg::StepOutput(_)]), "{a:?}");
}

#[test]
fn a_session_steps_and_answers_in_order() {
    let mut node = Node::new();
    match talk(
        &mut node,
        &HostMsg::Hello {
            protocol_version: PROTOCOL_VERSION,
        },
    )[..]
    {
        [DeviceMsg::Hello {
            particle_capacity: 256,
            landmark_capacity: 16,
            ..
        }] => {}
        ref other => panic!("{other:?}"),
    }
    assert!(matches!(
        talk(&mut node, &step(1, 0))[..],
        [DeviceMsg::Error {
            code: ErrorCode::NotReady,
            ..
        }]
    ));
    set_up(&mut node);
    // Before the first step: the initial cloud is seq 0, and only seq 0.
    let initial = talk(&mut node, &HostMsg::RequestParticles { seq: 0 });
    assert_eq!(initial.len(), 7, "{initial:?}");
    assert!(matches!(
        initial[0],
        DeviceMsg::Particles {
            offset: 0,
            total: 200,
            ..
        }
    ));
    assert!(matches!(
        talk(&mut node, &HostMsg::RequestParticles { seq: 1 })[..],
        [DeviceMsg::Error {
            code: ErrorCode::OutOfOrder,
            detail: 0
        }]
    ));
    for seq in 1..=5 {
        match &talk(&mut node, &step(seq, 10 * seq as i32))[..] {
            [DeviceMsg::StepOutput(o)] => assert_eq!(o.seq, seq),
            other => panic!("{other:?}"),
        }
    }
    // Particles of the last step: ⌈200 / 32⌉ = 7 chunks covering 0..200.
    let chunks = talk(&mut node, &HostMsg::RequestParticles { seq: 5 });
    assert_eq!(chunks.len(), 7);
    let mut seen = 0;
    for c in &chunks {
        match c {
            DeviceMsg::Particles {
                offset,
                total: 200,
                particles,
                ..
            } => {
                assert_eq!(*offset as usize, seen);
                seen += particles.len();
            }
            other => panic!("{other:?}"),
        }
    }
    assert_eq!(seen, 200);
    assert!(matches!(
        talk(&mut node, &HostMsg::RequestParticles { seq: 4 })[..],
        [DeviceMsg::Error {
            code: ErrorCode::OutOfOrder,
            detail: 5
        }]
    ));
}

#[test]
fn duplicates_are_answered_again_without_stepping() {
    let mut node = Node::new();
    set_up(&mut node);
    let a = talk(&mut node, &step(1, 5));
    let b = talk(&mut node, &step(1, 5));
    assert_eq!(a, b);
    assert_eq!(node.app().filter().len(), 200);
    // Stale steps are refused.
    talk(&mut node, &step(2, 10));
    assert!(matches!(
        talk(&mut node, &step(1, 5))[..],
        [DeviceMsg::Error {
            code: ErrorCode::OutOfOrder,
            detail: 3
        }]
    ));
}

#[test]
fn a_gap_of_lost_steps_is_predicted_through() {
    // Two nodes see the same world; one loses steps 3 and 4.
    let (mut all, mut gappy) = (Node::new(), Node::new());
    set_up(&mut all);
    set_up(&mut gappy);
    let mut last = None;
    for seq in 1..=6 {
        talk(&mut all, &step(seq, 40 * seq as i32));
        if seq == 3 || seq == 4 {
            continue;
        }
        last = Some(talk(&mut gappy, &step(seq, 40 * seq as i32)));
    }
    assert_eq!(gappy.stats().out_of_order, 2);
    match &last.unwrap()[..] {
        [DeviceMsg::StepOutput(o)] => {
            // Odometry integrates the cumulative counts: the distance since
            // the first step (whose counts are the reference), gap or not.
            let d = (o.odometry[0].powi(2) + o.odometry[1].powi(2)).sqrt();
            let expect = (240.0 - 40.0) * AppConfig::default().robot.metres_per_tick();
            assert!((d - expect).abs() < 1e-4, "{d} vs {expect}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_board_that_refuses_kld_refuses_it_on_the_wire() {
    let mut node = Node::new();
    node.refuse_kld();
    set_up(&mut node);
    let mut kld = config(100);
    kld.kld_enabled = 1;
    assert!(matches!(
        talk(&mut node, &HostMsg::Configure(kld))[..],
        [DeviceMsg::Error {
            code: ErrorCode::Capacity,
            detail: 0
        }]
    ));
    // Without KLD the same board takes the configuration.
    assert!(matches!(
        talk(&mut node, &HostMsg::Configure(config(100)))[..],
        [DeviceMsg::Ack { .. }]
    ));
}

#[test]
fn bad_setup_is_refused_and_changes_nothing() {
    let mut node = Node::new();
    set_up(&mut node);
    let too_many = config(10_000);
    assert!(matches!(
        talk(&mut node, &HostMsg::Configure(too_many))[..],
        [DeviceMsg::Error {
            code: ErrorCode::Capacity,
            detail: 256
        }]
    ));
    let mut bad = config(100);
    bad.bearing_sigma_rad = f32::NAN;
    assert!(matches!(
        talk(&mut node, &HostMsg::Configure(bad))[..],
        [DeviceMsg::Error {
            code: ErrorCode::InvalidConfig,
            ..
        }]
    ));
    // A landmark batch with one bad entry is refused whole.
    let before = node.app().map().len();
    let lms: Vec<WireLandmark, 32> = [
        WireLandmark {
            id: 40,
            x: 1.0,
            y: 1.0,
            class: 0,
        },
        WireLandmark {
            id: 41,
            x: 1.0,
            y: 1.0,
            class: 9,
        },
    ]
    .into_iter()
    .collect();
    assert!(matches!(
        talk(
            &mut node,
            &HostMsg::AddLandmarks {
                first: before as u16,
                landmarks: lms
            }
        )[..],
        [DeviceMsg::Error {
            code: ErrorCode::InvalidMap,
            detail: 1
        }]
    ));
    assert_eq!(node.app().map().len(), before);
    // An empty waypoint plan cannot start.
    talk(&mut node, &HostMsg::SetPlan(WirePlanHeader::Waypoints));
    assert!(matches!(
        talk(&mut node, &HostMsg::Reset)[..],
        [DeviceMsg::Error {
            code: ErrorCode::InvalidPlan,
            ..
        }]
    ));
    // A bad dt is refused.
    let mut node = Node::new();
    set_up(&mut node);
    let HostMsg::Step(mut s) = step(1, 0) else {
        unreachable!()
    };
    s.dt_s = f32::NAN;
    assert!(matches!(
        talk(&mut node, &HostMsg::Step(s))[..],
        [DeviceMsg::Error {
            code: ErrorCode::InvalidConfig,
            ..
        }]
    ));
}

/// A step of `n` detections (landmarks 0..6 in turn).
fn step_of(seq: u32, n: usize) -> HostMsg {
    let HostMsg::Step(mut s) = step(seq, 0) else {
        unreachable!()
    };
    s.detections = (0..n)
        .map(|i| WireDetection {
            bearing_rad: 0.01 * i as f32,
            class: (i % 3) as u8,
            landmark_id: Some((i % 6) as u16),
        })
        .collect();
    HostMsg::Step(s)
}

#[test]
fn the_detection_capacity_is_advertised_and_a_step_over_it_refused() {
    use crate::hal::MAX_DETECTIONS;
    let mut node = Node::new();
    match &talk(
        &mut node,
        &HostMsg::Hello {
            protocol_version: PROTOCOL_VERSION,
        },
    )[..]
    {
        [DeviceMsg::Hello { max_detections, .. }] => {
            assert_eq!(usize::from(*max_detections), MAX_DETECTIONS);
        }
        other => panic!("{other:?}"),
    }
    set_up(&mut node);
    // At the capacity: stepped, every detection used.
    match &talk(&mut node, &step_of(1, MAX_DETECTIONS))[..] {
        [DeviceMsg::StepOutput(o)] => assert_eq!(usize::from(o.used), MAX_DETECTIONS),
        other => panic!("{other:?}"),
    }
    // Over it (a `max-detections-*` build: the wire carries more), an
    // error naming the capacity, and the node steps on.
    if MAX_DETECTIONS < hil_protocol::DETECTIONS_PER_STEP {
        assert!(matches!(
            talk(&mut node, &step_of(2, MAX_DETECTIONS + 1))[..],
            [DeviceMsg::Error {
                code: ErrorCode::Capacity,
                detail
            }] if detail as usize == MAX_DETECTIONS
        ));
        assert!(matches!(
            talk(&mut node, &step_of(2, 1))[..],
            [DeviceMsg::StepOutput(_)]
        ));
    }
}

#[test]
fn nan_bearings_and_unknown_classes_are_dropped_not_fatal() {
    let mut node = Node::new();
    set_up(&mut node);
    let HostMsg::Step(mut s) = step(1, 0) else {
        unreachable!()
    };
    s.detections[0].bearing_rad = f32::NAN;
    s.detections[1].class = 200;
    match &talk(&mut node, &HostMsg::Step(s))[..] {
        [DeviceMsg::StepOutput(o)] => {
            assert_eq!(o.used, 2);
            assert_eq!(o.rejected, 2);
            assert!(o.estimate.iter().all(|v| v.is_finite()));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn corrupt_frames_get_an_error_and_keep_the_state() {
    let mut node = Node::new();
    set_up(&mut node);
    talk(&mut node, &step(1, 10));
    let before = node.app().filter().xs().to_vec();
    let mut f = frame(&step(2, 20));
    f[7] ^= 0x10;
    let mut out = std::vec::Vec::new();
    node.receive(&f, &mut out).unwrap();
    assert!(matches!(
        answers(&out)[..],
        [DeviceMsg::Error {
            code: ErrorCode::Crc,
            ..
        }]
    ));
    assert_eq!(node.app().filter().xs(), &before[..]);
    assert_eq!(node.stats().crc_errors, 1);
    // And the next good frame is taken.
    assert!(matches!(
        talk(&mut node, &step(2, 20))[..],
        [DeviceMsg::StepOutput(_)]
    ));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn garbage_never_panics_and_every_answer_decodes(
        chunks in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..700), 1..6)
    ) {
        let mut node = Node::new();
        set_up(&mut node);
        for c in &chunks {
            let mut out = std::vec::Vec::new();
            node.receive(c, &mut out).unwrap();
            for f in out.split_inclusive(|b| *b == 0) {
                prop_assert!(decode_device(&mut f.to_vec()).is_ok());
            }
        }
        // The node still works after the garbage.
        let mut out = std::vec::Vec::new();
        node.receive(&[0], &mut out).unwrap();
        let a = talk(&mut node, &HostMsg::GetStats);
        prop_assert!(matches!(a[..], [DeviceMsg::Stats(_)]));
    }

    #[test]
    fn mutated_steps_never_panic(seq in 1u32..4, flips in proptest::collection::vec((0usize..300, 0u8..8), 0..4)) {
        let mut node = Node::new();
        set_up(&mut node);
        let mut f = frame(&step(seq, 7));
        let n = f.len();
        for (i, bit) in flips {
            let i = i % (n - 1);
            f[i] ^= 1 << bit;
        }
        let mut out = std::vec::Vec::new();
        node.receive(&f, &mut out).unwrap();
        prop_assert!(!out.is_empty());
    }
}

fn lm(id: u16) -> WireLandmark {
    WireLandmark {
        id,
        x: f32::from(id) - 4.0,
        y: 1.0,
        class: (id % 3) as u8,
    }
}

fn lms(first: u16, ids: core::ops::Range<u16>) -> HostMsg {
    HostMsg::AddLandmarks {
        first,
        landmarks: ids.map(lm).collect(),
    }
}

fn acked(node: &mut Node, msg: &HostMsg) {
    assert_eq!(
        talk(node, msg),
        [DeviceMsg::Ack { what: msg.tag() }],
        "{msg:?}"
    );
}

fn out_of_order(node: &mut Node, msg: &HostMsg, next: u32) {
    assert_eq!(
        talk(node, msg),
        [DeviceMsg::Error {
            code: ErrorCode::OutOfOrder,
            detail: next
        }],
        "{msg:?}"
    );
}

#[test]
fn a_repeated_landmark_batch_is_acknowledged_again_and_changes_nothing() {
    let mut node = Node::new();
    acked(&mut node, &HostMsg::Configure(config(100)));
    let clear = HostMsg::ClearMap {
        bounds: [-10.0, 10.0, -10.0, 10.0],
    };
    acked(&mut node, &clear);
    acked(&mut node, &clear);
    acked(&mut node, &lms(0, 0..4));
    acked(&mut node, &lms(0, 0..4)); // the Ack was lost
    acked(&mut node, &lms(4, 4..7));
    let map = format!("{:?}", node.app().map());
    // Repeats of any batch in place, whole or in part, change nothing.
    for repeat in [lms(4, 4..7), lms(0, 0..4), lms(2, 2..5), lms(7, 7..7)] {
        acked(&mut node, &repeat);
        assert_eq!(format!("{:?}", node.app().map()), map, "{repeat:?}");
    }
    // What is not the next batch nor a repeat is refused, with the next
    // index, and changes nothing either.
    let mut other = lms(0, 0..4);
    if let HostMsg::AddLandmarks { landmarks, .. } = &mut other {
        landmarks[3].x += 0.5;
    }
    for (bad, why) in [
        (other, "differs"),
        (lms(9, 9..10), "past the end"),
        (lms(5, 5..9), "straddles"),
    ] {
        out_of_order(&mut node, &bad, 7);
        assert_eq!(format!("{:?}", node.app().map()), map, "{why}");
    }
    acked(&mut node, &lms(7, 7..8));
    assert_eq!(node.app().map().len(), 8);
}

#[test]
fn repeated_plan_batches_and_resets_change_nothing() {
    let mut node = Node::new();
    set_up(&mut node);
    let points = |first: u16, pts: &[[f32; 2]]| HostMsg::AddWaypoints {
        first,
        points: pts.iter().copied().collect(),
    };
    acked(&mut node, &HostMsg::SetPlan(WirePlanHeader::Waypoints));
    acked(&mut node, &HostMsg::SetPlan(WirePlanHeader::Waypoints));
    acked(&mut node, &points(0, &[[1.0, 2.0], [3.0, 4.0]]));
    acked(&mut node, &points(0, &[[1.0, 2.0], [3.0, 4.0]]));
    acked(&mut node, &points(2, &[[5.0, 6.0]]));
    acked(&mut node, &points(1, &[[3.0, 4.0], [5.0, 6.0]]));
    out_of_order(&mut node, &points(1, &[[3.0, 4.5]]), 3);
    out_of_order(&mut node, &points(4, &[[7.0, 8.0]]), 3);
    acked(&mut node, &HostMsg::Reset);
    let particles = std::vec::Vec::from(node.app().filter().xs());
    acked(&mut node, &HostMsg::Reset);
    assert_eq!(node.app().filter().xs(), &particles[..], "a second Reset");
    assert_eq!(
        node.app().driver().plan(),
        &Plan::waypoints(&[(1.0, 2.0), (3.0, 4.0), (5.0, 6.0)]).unwrap()
    );

    let seg = WireSegment {
        speed_mps: 0.5,
        turn_rate_rps: 0.1,
        duration_s: 2.0,
    };
    let segments = |first: u16, n: usize| HostMsg::AddSegments {
        first,
        segments: core::iter::repeat_n(seg, n).collect(),
    };
    acked(&mut node, &HostMsg::SetPlan(WirePlanHeader::Commands));
    acked(&mut node, &segments(0, 2));
    acked(&mut node, &segments(0, 2));
    out_of_order(&mut node, &segments(3, 1), 2);
    acked(&mut node, &segments(2, 1));
    acked(&mut node, &HostMsg::Reset);
    let s = Segment {
        speed_mps: 0.5,
        turn_rate_rps: 0.1,
        duration_s: 2.0,
    };
    assert_eq!(
        node.app().driver().plan(),
        &Plan::commands(&[s, s, s]).unwrap()
    );
}
