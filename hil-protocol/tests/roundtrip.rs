//! Round trips, size bounds and the error paths of the frame decoder and
//! the accumulator.

// Helpers outside #[test] fns unwrap too: a test fails by panicking.
#![allow(clippy::unwrap_used)]

mod common;

use common::*;
use hil_protocol::*;

/// A frame built by hand: any version byte, any body, a valid CRC.
fn handmade_frame(version: u8, body: &[u8]) -> Vec<u8> {
    let mut raw = vec![version];
    raw.extend_from_slice(body);
    let crc = checksum(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    let mut out = vec![0u8; cobs::max_encoding_length(raw.len()) + 1];
    let n = cobs::try_encode(&raw, &mut out).unwrap();
    out.truncate(n);
    out.push(0x00);
    out
}

#[test]
fn every_message_round_trips() {
    for msg in every_host_msg().into_iter().chain(longest_host_msgs()) {
        let mut frame = frame_host(&msg);
        assert_eq!(frame.iter().filter(|&&b| b == 0).count(), 1);
        assert_eq!(decode_host(&mut frame).unwrap(), msg);
    }
    for msg in every_device_msg().into_iter().chain(longest_device_msgs()) {
        let mut frame = frame_device(&msg);
        assert_eq!(frame.iter().filter(|&&b| b == 0).count(), 1);
        assert_eq!(decode_device(&mut frame).unwrap(), msg);
    }
}

#[test]
fn a_stream_of_every_message_is_recovered_in_any_chunking() {
    let msgs: Vec<HostMsg> = every_host_msg()
        .into_iter()
        .chain(longest_host_msgs())
        .collect();
    let stream: Vec<u8> = msgs.iter().flat_map(frame_host).collect();
    for chunk in [1, 2, 3, 7, 64, 255, 1000, stream.len()] {
        let got: Vec<HostMsg> = feed_all::<HostMsg>(&stream, chunk)
            .into_iter()
            .map(|r| r.unwrap())
            .collect();
        assert_eq!(got, msgs, "chunk {chunk}");
    }
    let msgs = longest_device_msgs();
    let stream: Vec<u8> = msgs.iter().flat_map(frame_device).collect();
    let got: Vec<DeviceMsg> = feed_all::<DeviceMsg>(&stream, 5)
        .into_iter()
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(got, msgs);
}

#[test]
fn the_longest_messages_meet_the_bounds_exactly() {
    let mut buf = [0u8; 2048];
    let host_bodies: Vec<usize> = longest_host_msgs()
        .iter()
        .map(|m| postcard::to_slice(m, &mut buf).unwrap().len())
        .collect();
    assert_eq!(host_bodies.iter().max(), Some(&HostMsg::MAX_WIRE_LEN));
    let device_bodies: Vec<usize> = longest_device_msgs()
        .iter()
        .map(|m| postcard::to_slice(m, &mut buf).unwrap().len())
        .collect();
    assert_eq!(device_bodies.iter().max(), Some(&DeviceMsg::MAX_WIRE_LEN));

    // Each part's bound is met by its longest value.
    let cfg = match &longest_host_msgs()[1] {
        HostMsg::Configure(c) => *c,
        _ => unreachable!(),
    };
    assert_eq!(wire_len(&cfg), WireConfig::MAX_WIRE_LEN);
    let step = match &longest_host_msgs()[8] {
        HostMsg::Step(s) => s.clone(),
        _ => unreachable!(),
    };
    assert_eq!(wire_len(&step), StepInput::MAX_WIRE_LEN);
    let out = match &longest_device_msgs()[2] {
        DeviceMsg::StepOutput(s) => *s,
        _ => unreachable!(),
    };
    assert_eq!(wire_len(&out), StepOutput::MAX_WIRE_LEN);

    // The numbers SPEC.md states.
    assert_eq!(HostMsg::MAX_WIRE_LEN, 599);
    assert_eq!(DeviceMsg::MAX_WIRE_LEN, 529);
    assert_eq!(WireConfig::MAX_WIRE_LEN, 241);
    assert_eq!(MAX_HOST_FRAME_LEN, 608);
    assert_eq!(MAX_DEVICE_FRAME_LEN, 538);
    assert_eq!(MAX_FRAME_LEN, 608);

    for m in longest_host_msgs() {
        assert!(frame_host(&m).len() <= MAX_HOST_FRAME_LEN);
    }
    for m in longest_device_msgs() {
        assert!(frame_device(&m).len() <= MAX_DEVICE_FRAME_LEN);
    }
}

/// The postcard body length of any wire value.
fn wire_len<T: serde::Serialize>(v: &T) -> usize {
    postcard::to_slice(v, &mut [0u8; 2048]).unwrap().len()
}

#[test]
fn tags_are_the_first_body_byte_and_error_codes_are_one_byte() {
    let mut buf = [0u8; MAX_FRAME_LEN];
    for m in every_host_msg() {
        assert_eq!(postcard::to_slice(&m, &mut buf).unwrap()[0], m.tag());
    }
    for m in every_device_msg() {
        assert_eq!(postcard::to_slice(&m, &mut buf).unwrap()[0], m.tag());
    }
    for (i, code) in ErrorCode::ALL.into_iter().enumerate() {
        assert_eq!(code.as_u8() as usize, i);
        assert_eq!(ErrorCode::from_u8(code.as_u8()), Some(code));
        assert_eq!(postcard::to_slice(&code, &mut buf).unwrap(), &[i as u8]);
    }
    assert_eq!(ErrorCode::from_u8(11), None);
}

#[test]
fn a_short_buffer_is_an_error_at_every_length() {
    for msg in longest_host_msgs().into_iter().chain(every_host_msg()) {
        let full = frame_host(&msg);
        for len in 0..full.len() {
            let mut buf = vec![0u8; len];
            assert_eq!(encode_host(&msg, &mut buf), Err(Error::BufferFull));
        }
        let mut buf = vec![0u8; full.len()];
        assert_eq!(encode_host(&msg, &mut buf), Ok(full.len()));
        assert_eq!(buf, full);
    }
}

#[test]
fn another_version_is_told_apart_from_corruption() {
    let body = postcard::to_slice(&HostMsg::Reset, &mut [0u8; 8])
        .unwrap()
        .to_vec();
    let mut other = handmade_frame(PROTOCOL_VERSION + 1, &body);
    assert_eq!(
        decode_host(&mut other.clone()),
        Err(Error::Version {
            got: PROTOCOL_VERSION + 1
        })
    );
    let e = decode_host(&mut other).unwrap_err();
    assert_eq!(
        (e.code(), e.detail()),
        (ErrorCode::Version, u32::from(PROTOCOL_VERSION) + 1)
    );

    let mut same = handmade_frame(PROTOCOL_VERSION, &body);
    assert_eq!(same, frame_host(&HostMsg::Reset));
    same[3] ^= 0x40; // a CRC byte
    assert_eq!(decode_host(&mut same), Err(Error::Crc));
}

#[test]
fn an_intact_frame_with_a_bad_body_is_a_decode_error() {
    // Unknown tag.
    let mut f = handmade_frame(PROTOCOL_VERSION, &[12]);
    assert!(matches!(decode_host(&mut f), Err(Error::Decode(_))));
    // A sequence longer than its capacity.
    let mut body = vec![3u8, 0, 33];
    body.extend(std::iter::repeat_n(0x01, 33 * 11));
    let mut f = handmade_frame(PROTOCOL_VERSION, &body);
    assert!(matches!(decode_host(&mut f), Err(Error::Decode(_))));
    // Truncated body.
    let mut f = handmade_frame(PROTOCOL_VERSION, &[8, 1, 0, 0]);
    assert!(matches!(decode_host(&mut f), Err(Error::Decode(_))));
    // A bad Option tag.
    let mut f = handmade_frame(PROTOCOL_VERSION, &[8, 1, 0, 0, 0, 0x3F, 0, 0, 2, 0]);
    assert!(matches!(decode_host(&mut f), Err(Error::Decode(_))));
    // A valid message and more.
    let mut f = handmade_frame(PROTOCOL_VERSION, &[7, 7]);
    assert_eq!(decode_host(&mut f), Err(Error::TrailingBytes));
    assert_eq!(Error::TrailingBytes.code(), ErrorCode::Decode);
    // A host message is not a device message.
    let mut f = frame_host(&HostMsg::GetStats);
    assert!(matches!(decode_device(&mut f), Err(Error::Decode(_))));
}

#[test]
fn malformed_frames_are_refused() {
    for bytes in [
        &[][..],
        &[0x00],
        &[0x01, 0x00],
        &[0x05, 0x01, 0x02, 0x03, 0x04, 0x00], // COBS code past the end
        &[0x03, 0x01, 0x01, 0x00],             // 2 raw bytes
        &[0x01, 0x01, 0x01, 0x01, 0x01],       // 4 zero bytes: too short
        &[0x02, 0x00, 0x01, 0x00],             // a zero inside
    ] {
        assert_eq!(
            decode_host(&mut bytes.to_vec()),
            Err(Error::Malformed),
            "{bytes:02X?}"
        );
    }
}

#[test]
fn an_overlong_frame_is_reported_once_and_the_next_frame_is_recovered() {
    let mut acc = FrameAccumulator::<16>::new();
    let long = frame_host(&HostMsg::ClearMap { bounds: [1.0; 4] });
    assert!(long.len() > 17);
    let short = frame_host(&HostMsg::Reset);
    let mut stream = long.clone();
    stream.extend_from_slice(&short);
    // In one go.
    let FeedResult::Error { error, remaining } = acc.feed::<HostMsg>(&stream) else {
        panic!("expected an error")
    };
    assert_eq!(error, Error::FrameTooLong);
    assert_eq!(error.code(), ErrorCode::FrameTooLong);
    assert_eq!(remaining, &short[..]);
    assert!(matches!(
        acc.feed::<HostMsg>(remaining),
        FeedResult::Success {
            msg: HostMsg::Reset,
            remaining: &[]
        }
    ));
    // Byte by byte: the overflow is reported at the delimiter, once.
    let mut results = Vec::new();
    for b in &stream {
        match acc.feed::<HostMsg>(std::slice::from_ref(b)) {
            FeedResult::Consumed => {}
            FeedResult::Success { msg, .. } => results.push(Ok(msg)),
            FeedResult::Error { error, .. } => results.push(Err(error)),
        }
    }
    assert_eq!(results, vec![Err(Error::FrameTooLong), Ok(HostMsg::Reset)]);
    // A frame of exactly N bytes fits.
    let exact = frame_host(&HostMsg::RequestParticles { seq: u32::MAX });
    let mut acc = FrameAccumulator::<{ 13 - 1 }>::new();
    assert_eq!(exact.len(), 13);
    assert!(matches!(
        acc.feed::<HostMsg>(&exact),
        FeedResult::Success { .. }
    ));
}

#[test]
fn empty_frames_are_skipped_and_garbage_before_a_delimiter_is_reported() {
    let reset = frame_host(&HostMsg::Reset);
    let mut stream = vec![0x00, 0x00, 0x00];
    stream.extend_from_slice(&reset);
    stream.extend_from_slice(&[0x00, 0x00]);
    assert_eq!(feed_all::<HostMsg>(&stream, 1), vec![Ok(HostMsg::Reset)]);

    let mut stream = vec![0x42; 7];
    stream.push(0x00);
    stream.extend_from_slice(&reset);
    let got = feed_all::<HostMsg>(&stream, 3);
    assert_eq!(got.len(), 2);
    assert!(got[0].is_err());
    assert_eq!(got[1], Ok(HostMsg::Reset));

    let mut acc = FrameAccumulator::<MAX_FRAME_LEN>::default();
    assert!(matches!(acc.feed::<HostMsg>(&[]), FeedResult::Consumed));
    assert!(matches!(
        acc.feed::<HostMsg>(&reset[..4]),
        FeedResult::Consumed
    ));
    assert_eq!(acc.pending(), 4);
    acc.reset();
    assert_eq!(acc.pending(), 0);
    assert!(matches!(
        acc.feed::<HostMsg>(&reset),
        FeedResult::Success {
            msg: HostMsg::Reset,
            ..
        }
    ));
}

#[test]
fn errors_display() {
    let all = [
        Error::BufferFull,
        Error::Encode(postcard::Error::SerializeSeqLengthUnknown),
        Error::Malformed,
        Error::Crc,
        Error::Version { got: 9 },
        Error::Decode(postcard::Error::DeserializeBadEnum),
        Error::TrailingBytes,
        Error::FrameTooLong,
    ];
    for e in all {
        assert!(!e.to_string().is_empty());
    }
    for c in ErrorCode::ALL {
        assert!(!c.to_string().is_empty());
    }
}
