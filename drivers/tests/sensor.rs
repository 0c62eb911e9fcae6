//! The camera frame, the streaming parser and the UART and I2C drivers:
//! golden bytes, corrupt/truncated/garbage/split inputs, and proptests that
//! random bytes never panic and valid frames after garbage are recovered.
// Wire values near π and π/6 are the point of some tests, not
// approximations of the constants.
#![allow(clippy::approx_constant)]

use embedded_hal_mock::eh1::i2c::{Mock as I2cMock, Transaction as I2cT};
use firmware::hal::{BearingSensor, Detection, Detections, Error as _, ErrorKind};
use firmware::map::Class;
use proptest::prelude::*;
use robot_drivers::sensor::frame::{
    decode_frame, encode_frame, EncodeError, Frame, FrameError, CRC, MAX_FRAME_DETECTIONS,
    MAX_FRAME_LEN, MIN_FRAME_LEN,
};
use robot_drivers::sensor::i2c::{I2cCamera, DEFAULT_ADDRESS, REG_FRAME};
use robot_drivers::sensor::parser::FrameParser;
use robot_drivers::sensor::uart::UartCamera;
use robot_drivers::sensor::SensorError;
use std::collections::VecDeque;

/// The example frame of SENSOR_FORMAT.md.
const GOLDEN: [u8; 17] = [
    0xA5, 0x5A, // sync
    0x0C, // len = 2 + 2 * 5
    0x07, // seq
    0x02, // count
    0x74, 0x14, 0x00, 0x03, 0x00, // +0.5236 rad (5236 = 0x1474), red, id 3
    0xF0, 0xD8, 0x02, 0xFF, 0xFF, // -1.0 rad (-10000 = 0xD8F0), cyan, no id
    0xDD, 0x8A, // CRC-16/IBM-3740 = 0x8ADD, little-endian
];

fn golden_detections() -> [Detection; 2] {
    [
        Detection::with_id(0.5236, Class::Red, 3),
        Detection::by_class(-1.0, Class::Cyan),
    ]
}

fn encode(seq: u8, dets: &[Detection]) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_frame(seq, dets, &mut buf).expect("encodable");
    buf[..n].to_vec()
}

/// Every event a parser reports for `bytes` fed in one go.
fn parse_all(bytes: &[u8]) -> (Vec<Result<Frame, FrameError>>, FrameParser) {
    let mut p = FrameParser::new();
    let mut events = Vec::new();
    p.feed(bytes, |e| events.push(e));
    (events, p)
}

fn frames_of(events: &[Result<Frame, FrameError>]) -> Vec<Frame> {
    events.iter().filter_map(|e| e.clone().ok()).collect()
}

/// A UART that delivers scripted chunks, one per `read`, and may fail.
#[derive(Debug, Default)]
struct ChunkReader {
    chunks: VecDeque<Result<Vec<u8>, embedded_io::ErrorKind>>,
}

impl ChunkReader {
    fn push(&mut self, bytes: &[u8]) {
        self.chunks.push_back(Ok(bytes.to_vec()));
    }
    fn fail(&mut self, kind: embedded_io::ErrorKind) {
        self.chunks.push_back(Err(kind));
    }
}

impl embedded_io::ErrorType for ChunkReader {
    type Error = embedded_io::ErrorKind;
}

impl embedded_io::ReadReady for ChunkReader {
    fn read_ready(&mut self) -> Result<bool, Self::Error> {
        Ok(!self.chunks.is_empty())
    }
}

impl embedded_io::Read for ChunkReader {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
        match self.chunks.pop_front() {
            None => Ok(0),
            Some(Err(e)) => Err(e),
            Some(Ok(mut chunk)) => {
                let n = chunk.len().min(buf.len());
                buf[..n].copy_from_slice(&chunk[..n]);
                if n < chunk.len() {
                    self.chunks.push_front(Ok(chunk.split_off(n)));
                }
                Ok(n)
            }
        }
    }
}

fn read(
    cam: &mut UartCamera<ChunkReader>,
) -> Result<Detections, SensorError<embedded_io::ErrorKind>> {
    let mut out = Detections::new();
    // Stale contents must be cleared on every outcome.
    out.push(Detection::by_class(9.0, Class::Blue))
        .expect("room for one");
    match cam.read_detections(&mut out) {
        Ok(()) => Ok(out),
        Err(e) => {
            assert!(out.is_empty(), "out must be empty on error");
            Err(e)
        }
    }
}

// ---- the frame format ------------------------------------------------------

#[test]
fn golden_bytes_of_the_documented_example() {
    assert_eq!(encode(7, &golden_detections()), GOLDEN);
    let (frame, used) = decode_frame(&GOLDEN).unwrap();
    assert_eq!(used, GOLDEN.len());
    assert_eq!(frame.seq, 7);
    assert_eq!(frame.detections.as_slice(), &golden_detections());
    // The CRC's standard check value, as SENSOR_FORMAT.md states it.
    assert_eq!(CRC.checksum(b"123456789"), 0x29B1);
}

#[test]
fn empty_and_largest_frames() {
    let empty = encode(0, &[]);
    assert_eq!(empty.len(), MIN_FRAME_LEN);
    assert!(decode_frame(&empty).unwrap().0.detections.is_empty());

    let many: Vec<Detection> = (0..MAX_FRAME_DETECTIONS as u16)
        .map(|i| {
            Detection::with_id(
                -3.0 + 0.125 * f32::from(i),
                Class::ALL[usize::from(i) % 3],
                i,
            )
        })
        .collect();
    let bytes = encode(255, &many);
    assert_eq!(bytes.len(), MAX_FRAME_LEN);
    assert_eq!(
        decode_frame(&bytes).unwrap().0.detections.as_slice(),
        many.as_slice()
    );
}

#[test]
fn bearing_quantisation_and_range() {
    // 1e-4 rad units: round to nearest.
    let bytes = encode(1, &[Detection::by_class(0.123_46, Class::Red)]);
    let d = decode_frame(&bytes).unwrap().0.detections[0];
    assert_eq!(d.bearing_rad, 0.1235);
    // ±π fit, beyond does not.
    for b in [core::f32::consts::PI, -core::f32::consts::PI, 3.1416] {
        let bytes = encode(1, &[Detection::by_class(b, Class::Red)]);
        assert!(decode_frame(&bytes).is_ok());
    }
    let mut buf = [0u8; MAX_FRAME_LEN];
    for b in [3.1417, -3.2, f32::NAN, f32::INFINITY] {
        assert_eq!(
            encode_frame(1, &[Detection::by_class(b, Class::Red)], &mut buf),
            Err(EncodeError::Bearing)
        );
    }
}

#[test]
fn encode_errors() {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let d = Detection::by_class(0.0, Class::Red);
    assert_eq!(
        encode_frame(0, &[d; 49], &mut buf),
        Err(EncodeError::TooMany)
    );
    assert_eq!(
        encode_frame(0, &[d], &mut buf[..11]),
        Err(EncodeError::BufferTooSmall)
    );
    assert_eq!(
        encode_frame(0, &[Detection::with_id(0.0, Class::Red, 0xFFFF)], &mut buf),
        Err(EncodeError::ReservedId)
    );
}

#[test]
fn decode_frame_errors() {
    assert_eq!(decode_frame(&[]), Err(FrameError::Incomplete));
    assert_eq!(decode_frame(&[0xA5]), Err(FrameError::Incomplete));
    assert_eq!(decode_frame(&[0xA5, 0x5A]), Err(FrameError::Incomplete));
    assert_eq!(decode_frame(&GOLDEN[..16]), Err(FrameError::Incomplete));
    assert_eq!(decode_frame(&[0x5A, 0xA5, 0x02]), Err(FrameError::Sync));
    for len in [0u8, 1, 3, 6, 243, 255] {
        assert_eq!(
            decode_frame(&[0xA5, 0x5A, len, 0, 0]),
            Err(FrameError::Length(len))
        );
    }
    let mut bad = GOLDEN;
    bad[7] ^= 0x01;
    assert_eq!(decode_frame(&bad), Err(FrameError::Crc));
}

/// A frame with a valid CRC over the given body bytes (after `len`).
fn with_crc(body: &[u8]) -> Vec<u8> {
    let mut f = vec![0xA5, 0x5A, body.len() as u8];
    f.extend_from_slice(body);
    let crc = CRC.checksum(&f[2..]);
    f.extend_from_slice(&crc.to_le_bytes());
    f
}

#[test]
fn content_errors_behind_a_good_crc() {
    // count says 1, len says 2 detections.
    let f = with_crc(&[0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
    assert_eq!(decode_frame(&f), Err(FrameError::Count));
    // Bearing 31417 (beyond π).
    let raw = 31_417i16.to_le_bytes();
    let f = with_crc(&[0, 1, raw[0], raw[1], 0, 0xFF, 0xFF]);
    assert_eq!(decode_frame(&f), Err(FrameError::Bearing));
    // Unknown class: that detection is skipped and counted.
    let f = with_crc(&[4, 2, 0x10, 0x00, 7, 0xFF, 0xFF, 0x20, 0x00, 1, 5, 0]);
    let (frame, _) = decode_frame(&f).unwrap();
    assert_eq!(frame.unknown_class, 1);
    assert_eq!(
        frame.detections.as_slice(),
        &[Detection::with_id(0.0032, Class::Blue, 5)]
    );
}

// ---- the streaming parser --------------------------------------------------

#[test]
fn parser_reports_frames_in_order() {
    let mut stream = encode(1, &golden_detections());
    stream.extend(encode(2, &[]));
    stream.extend(encode(3, &golden_detections()[..1]));
    let (events, p) = parse_all(&stream);
    let seqs: Vec<u8> = frames_of(&events).iter().map(|f| f.seq).collect();
    assert_eq!(seqs, [1, 2, 3]);
    assert_eq!(p.stats().frames, 3);
    assert_eq!(p.stats().rejected(), 0);
    assert_eq!(p.pending(), 0);
}

#[test]
fn parser_skips_garbage_before_a_frame() {
    let mut stream = vec![0x00, 0xFF, 0xA5, 0x00, 0x5A, 0x12, 0xA5, 0xA5];
    stream.extend_from_slice(&GOLDEN);
    let (events, p) = parse_all(&stream);
    assert_eq!(frames_of(&events).len(), 1);
    assert_eq!(p.stats().garbage_bytes, 8);
    assert_eq!(p.stats().rejected(), 0, "{:?}", p.stats());
}

#[test]
fn parser_rejects_a_corrupt_crc_and_keeps_going() {
    let mut bad = GOLDEN;
    bad[10] ^= 0x80; // a bearing byte
    let mut stream = bad.to_vec();
    stream.extend(encode(8, &[]));
    let (events, p) = parse_all(&stream);
    assert_eq!(events[0], Err(FrameError::Crc));
    assert_eq!(
        frames_of(&events).iter().map(|f| f.seq).collect::<Vec<_>>(),
        [8]
    );
    assert_eq!(p.stats().crc_errors, 1);
    // The rejected candidate's other bytes were skipped as garbage.
    assert_eq!(p.stats().garbage_bytes, GOLDEN.len() as u32 - 1);
}

#[test]
fn parser_recovers_the_frame_after_a_truncated_one() {
    // The first frame lost its last 6 bytes; the next starts right after.
    let next = encode(9, &golden_detections());
    let mut stream = GOLDEN[..13].to_vec();
    stream.extend_from_slice(&next);
    let (events, p) = parse_all(&stream);
    assert_eq!(events[0], Err(FrameError::Truncated));
    let frames = frames_of(&events);
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].seq, 9);
    assert_eq!(frames[0].detections.as_slice(), &golden_detections());
    assert_eq!(p.stats().truncated, 1);
}

#[test]
fn parser_recovers_a_frame_that_starts_inside_a_bad_header() {
    // A sync pair with an invalid length byte, then a real frame.
    let mut stream = vec![0xA5, 0x5A, 0xFE];
    stream.extend_from_slice(&GOLDEN);
    let (events, p) = parse_all(&stream);
    assert_eq!(events[0], Err(FrameError::Length(0xFE)));
    assert_eq!(frames_of(&events).len(), 1);
    assert_eq!(p.stats().bad_length, 1);
}

#[test]
fn parser_does_not_hold_a_frame_behind_a_garbage_length_byte() {
    // A sync pair whose (valid) length byte claims 187 bytes, then an empty
    // frame: the frame is delivered the moment its last byte arrives, not
    // after 187 bytes that may never come (proptest found this one).
    let frame = encode(7, &[]);
    let mut stream = vec![0xA5, 0x5A, 182];
    stream.extend_from_slice(&frame);
    let mut p = FrameParser::new();
    let mut events = Vec::new();
    for (i, b) in stream.iter().enumerate() {
        p.feed(core::slice::from_ref(b), |e| events.push((i, e)));
    }
    assert_eq!(events.len(), 2, "{events:?}");
    assert_eq!(events[0], (stream.len() - 1, Err(FrameError::Truncated)));
    let (at, Ok(f)) = &events[1] else {
        panic!("{events:?}")
    };
    assert_eq!((*at, f.seq), (stream.len() - 1, 7));
    assert_eq!(p.pending(), 0);
    assert_eq!(p.stats().truncated, 1);
    assert_eq!(p.stats().garbage_bytes, 2);

    // Nested: two garbage headers, each claiming more than is there, and a
    // real frame with detections inside both.
    let frame = encode(8, &golden_detections());
    let mut stream = vec![0x11, 0xA5, 0x5A, 242, 0x22, 0xA5, 0x5A, 52];
    stream.extend_from_slice(&frame);
    for chunk in 1..=stream.len() {
        let mut p = FrameParser::new();
        let mut events = Vec::new();
        for c in stream.chunks(chunk) {
            p.feed(c, |e| events.push(e));
        }
        assert_eq!(
            events,
            [
                Err(FrameError::Truncated),
                Err(FrameError::Truncated),
                Ok(decode_frame(&frame).unwrap().0)
            ],
            "chunk {chunk}"
        );
        assert_eq!(p.pending(), 0);
    }
}

#[test]
fn parser_handles_every_split() {
    let mut stream = encode(1, &golden_detections());
    stream.extend(encode(2, &[Detection::by_class(0.1, Class::Blue)]));
    for cut in 0..=stream.len() {
        let mut p = FrameParser::new();
        let mut seqs = Vec::new();
        p.feed(&stream[..cut], |e| seqs.push(e.unwrap().seq));
        p.feed(&stream[cut..], |e| seqs.push(e.unwrap().seq));
        assert_eq!(seqs, [1, 2], "cut at {cut}");
    }
    // Byte by byte.
    let mut p = FrameParser::new();
    let mut n = 0;
    for b in &stream {
        p.feed(core::slice::from_ref(b), |e| {
            assert!(e.is_ok());
            n += 1;
        });
    }
    assert_eq!(n, 2);
}

#[test]
fn parser_counts_sequence_gaps() {
    let mut stream = encode(250, &[]);
    stream.extend(encode(251, &[]));
    stream.extend(encode(254, &[])); // 2 missed
    stream.extend(encode(1, &[])); // wraps: 255, 0 missed
    let (_, p) = parse_all(&stream);
    assert_eq!(p.stats().missed, 4);
}

#[test]
fn parser_drops_a_content_error_frame_whole() {
    let mut stream = with_crc(&[0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
    stream.extend_from_slice(&GOLDEN);
    let (events, p) = parse_all(&stream);
    assert_eq!(events[0], Err(FrameError::Count));
    assert_eq!(frames_of(&events).len(), 1);
    assert_eq!(p.stats().invalid, 1);
    assert_eq!(p.stats().garbage_bytes, 0);
}

// ---- the UART driver -------------------------------------------------------

#[test]
fn uart_returns_the_latest_frame_then_not_ready() {
    let mut r = ChunkReader::default();
    let mut stream = encode(1, &[Detection::by_class(0.1, Class::Red)]);
    stream.extend(encode(2, &golden_detections()));
    r.push(&stream);
    let mut cam = UartCamera::new(r);
    assert_eq!(read(&mut cam).unwrap().as_slice(), &golden_detections());
    let e = read(&mut cam).unwrap_err();
    assert_eq!(e, SensorError::NoNewFrame);
    assert_eq!(e.kind(), ErrorKind::NotReady);
    assert_eq!(cam.stats().frames, 2);
}

#[test]
fn uart_frame_split_across_reads() {
    let mut cam = UartCamera::new(ChunkReader::default());
    // Nothing yet.
    assert_eq!(read(&mut cam).unwrap_err(), SensorError::NoNewFrame);
    cam.reader_mut().push(&GOLDEN[..4]);
    assert_eq!(read(&mut cam).unwrap_err(), SensorError::NoNewFrame);
    cam.reader_mut().push(&GOLDEN[4..11]);
    cam.reader_mut().push(&GOLDEN[11..16]);
    assert_eq!(read(&mut cam).unwrap_err(), SensorError::NoNewFrame);
    cam.reader_mut().push(&GOLDEN[16..]);
    assert_eq!(read(&mut cam).unwrap().len(), 2);
}

#[test]
fn uart_corrupt_frame_is_invalid_data() {
    let mut bad = GOLDEN;
    bad[3] ^= 0x01;
    let mut r = ChunkReader::default();
    r.push(&bad);
    let mut cam = UartCamera::new(r);
    let e = read(&mut cam).unwrap_err();
    assert_eq!(e, SensorError::Corrupt(FrameError::Crc));
    assert_eq!(e.kind(), ErrorKind::InvalidData);
    // Reported once: then nothing new.
    assert_eq!(read(&mut cam).unwrap_err(), SensorError::NoNewFrame);
}

#[test]
fn uart_truncated_frame_then_good_one_returns_the_good_one() {
    let mut r = ChunkReader::default();
    r.push(&GOLDEN[..9]);
    r.push(&encode(3, &[Detection::by_class(0.2, Class::Blue)]));
    let mut cam = UartCamera::new(r);
    let dets = read(&mut cam).unwrap();
    assert_eq!(dets.as_slice(), &[Detection::by_class(0.2, Class::Blue)]);
    assert_eq!(cam.stats().truncated, 1);
}

#[test]
fn uart_truncated_frame_at_the_end_waits() {
    // A frame cut off by the end of what has arrived is not an error yet.
    let mut r = ChunkReader::default();
    r.push(&GOLDEN[..10]);
    let mut cam = UartCamera::new(r);
    assert_eq!(read(&mut cam).unwrap_err(), SensorError::NoNewFrame);
    assert_eq!(cam.stats().rejected(), 0);
}

#[test]
fn uart_garbage_only_is_invalid_data() {
    let mut r = ChunkReader::default();
    r.push(&[0x11, 0x22, 0x33, 0x44]);
    let mut cam = UartCamera::new(r);
    assert_eq!(
        read(&mut cam).unwrap_err(),
        SensorError::Corrupt(FrameError::Sync)
    );
    assert_eq!(cam.stats().garbage_bytes, 4);
    // Garbage before a frame in the same reading does not hide the frame.
    cam.reader_mut().push(&[0x00, 0x01]);
    cam.reader_mut().push(&GOLDEN);
    assert!(read(&mut cam).is_ok());
}

#[test]
fn uart_read_error_is_a_bus_error_and_drops_the_partial_frame() {
    let mut r = ChunkReader::default();
    r.push(&GOLDEN[..7]);
    r.fail(embedded_io::ErrorKind::Other);
    let mut cam = UartCamera::new(r);
    let e = read(&mut cam).unwrap_err();
    assert!(matches!(
        e,
        SensorError::Bus {
            kind: ErrorKind::Bus,
            ..
        }
    ));
    assert_eq!(e.kind(), ErrorKind::Bus);
    // The rest of the interrupted frame is garbage now, the next frame good.
    cam.reader_mut().push(&GOLDEN[7..]);
    cam.reader_mut().push(&GOLDEN);
    assert!(read(&mut cam).is_ok());
    assert_eq!(cam.stats().rejected(), 0);

    let mut r = ChunkReader::default();
    r.fail(embedded_io::ErrorKind::TimedOut);
    assert_eq!(
        read(&mut UartCamera::new(r)).unwrap_err().kind(),
        ErrorKind::Timeout
    );
}

#[test]
fn uart_read_budget_bounds_one_reading() {
    let mut r = ChunkReader::default();
    for seq in 0..10 {
        r.push(&encode(seq, &golden_detections()));
    }
    let mut cam = UartCamera::new(r).with_read_budget(2 * GOLDEN.len());
    assert_eq!(cam.read_budget(), 34);
    let mut seen = Vec::new();
    while let Ok(d) = read(&mut cam) {
        seen.push(d.len());
    }
    // Two frames per reading: five readings.
    assert_eq!(seen.len(), 5);
    assert_eq!(cam.stats().frames, 10);
}

#[test]
fn uart_over_an_embedded_io_slice() {
    let bytes = GOLDEN;
    let mut cam = UartCamera::new(&bytes[..]);
    let mut out = Detections::new();
    cam.read_detections(&mut out).unwrap();
    assert_eq!(out.len(), 2);
}

#[test]
fn app_step_with_the_uart_camera() {
    // The core's step reads the camera through the trait; a corrupt frame
    // is a sensor error in the step's output, not a failure of the step.
    use core::convert::Infallible;
    use firmware::app::{App, AppConfig};
    use firmware::hal::{EncoderCounts, ErrorType, Motors, WheelEncoders, WheelSpeeds};
    use firmware::map::{Bounds, Landmark};
    struct Rig;
    impl ErrorType for Rig {
        type Error = Infallible;
    }
    impl WheelEncoders for Rig {
        fn read_counts(&mut self) -> Result<EncoderCounts, Infallible> {
            Ok(EncoderCounts::default())
        }
    }
    impl Motors for Rig {
        fn set_wheel_speeds(&mut self, _: WheelSpeeds) -> Result<(), Infallible> {
            Ok(())
        }
    }
    let cfg = AppConfig {
        particles: 64,
        ..AppConfig::default()
    };
    let mut app: App<64, 4, 4> = App::new(cfg, Bounds::square(5.0)).unwrap();
    app.map_mut()
        .push(Landmark::new(3, 2.0, 1.0, Class::Red))
        .unwrap();
    app.reset().unwrap();
    let mut cam = UartCamera::new(ChunkReader::default());
    cam.reader_mut().push(&GOLDEN);
    let out = app.step(0.1, &mut Rig, &mut cam, &mut Rig).unwrap();
    assert_eq!(out.sensor_error, None);
    assert!(out.update.used > 0, "{:?}", out.update);
    let mut bad = GOLDEN;
    bad[5] ^= 1;
    cam.reader_mut().push(&bad);
    let out = app.step(0.1, &mut Rig, &mut cam, &mut Rig).unwrap();
    assert_eq!(out.sensor_error, Some(ErrorKind::InvalidData));
    let out = app.step(0.1, &mut Rig, &mut cam, &mut Rig).unwrap();
    assert_eq!(out.sensor_error, Some(ErrorKind::NotReady));
}

// ---- the I2C driver --------------------------------------------------------

/// The camera's answer to a read of `len` bytes at REG_FRAME.
fn answer(frame: &[u8], len: usize) -> Vec<u8> {
    let mut a = vec![0u8; len];
    let n = frame.len().min(len);
    a[..n].copy_from_slice(&frame[..n]);
    a
}

const FIRST: usize = 3 + 2 + 8 * 5 + 2;

#[test]
fn i2c_reads_a_short_frame_in_one_transaction() {
    let mut i2c = I2cMock::new(&[
        I2cT::write_read(DEFAULT_ADDRESS, vec![REG_FRAME], answer(&GOLDEN, FIRST)),
        // The same frame again: not new.
        I2cT::write_read(DEFAULT_ADDRESS, vec![REG_FRAME], answer(&GOLDEN, FIRST)),
    ]);
    let mut cam = I2cCamera::new(&mut i2c, DEFAULT_ADDRESS);
    assert_eq!(cam.first_read_len(), FIRST);
    let mut out = Detections::new();
    cam.read_detections(&mut out).unwrap();
    assert_eq!(out.as_slice(), &golden_detections());
    assert_eq!(cam.read_detections(&mut out), Err(SensorError::NoNewFrame));
    assert!(out.is_empty());
    assert_eq!(cam.stats().frames, 1);
    assert_eq!(cam.stats().unchanged, 1);
    i2c.done();
}

#[test]
fn i2c_reads_a_long_frame_in_two_transactions() {
    let many: Vec<Detection> = (0..20u16)
        .map(|i| Detection::with_id(f32::from(i * 100) / 10_000.0, Class::Blue, i))
        .collect();
    let frame = encode(4, &many);
    let mut i2c = I2cMock::new(&[
        I2cT::write_read(DEFAULT_ADDRESS, vec![REG_FRAME], answer(&frame, FIRST)),
        I2cT::write_read(DEFAULT_ADDRESS, vec![REG_FRAME], frame.clone()),
    ]);
    let mut cam = I2cCamera::new(&mut i2c, DEFAULT_ADDRESS);
    let mut out = Detections::new();
    cam.read_detections(&mut out).unwrap();
    assert_eq!(out.as_slice(), many.as_slice());
    i2c.done();
}

#[test]
fn i2c_no_frame_yet_corrupt_and_nack() {
    let mut bad = GOLDEN.to_vec();
    bad[6] ^= 0x40;
    let mut i2c = I2cMock::new(&[
        I2cT::write_read(0x21, vec![REG_FRAME], vec![0; 12]),
        // 12 bytes are not the whole frame: a second read of 17.
        I2cT::write_read(0x21, vec![REG_FRAME], bad[..12].to_vec()),
        I2cT::write_read(0x21, vec![REG_FRAME], bad),
        I2cT::write_read(0x21, vec![REG_FRAME], vec![0; 12]).with_error(
            embedded_hal::i2c::ErrorKind::NoAcknowledge(
                embedded_hal::i2c::NoAcknowledgeSource::Address,
            ),
        ),
    ]);
    let mut cam = I2cCamera::new(&mut i2c, 0x21).with_first_read_detections(1);
    assert_eq!(cam.first_read_len(), 12);
    let mut out = Detections::new();
    assert_eq!(cam.read_detections(&mut out), Err(SensorError::NoNewFrame));
    let e = cam.read_detections(&mut out).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidData, "{e:?}");
    let e = cam.read_detections(&mut out).unwrap_err();
    assert!(matches!(e, SensorError::Bus { .. }));
    assert_eq!(cam.stats().bus_errors, 1);
    assert_eq!(cam.stats().rejected, 1);
    i2c.done();
}

#[test]
fn i2c_error_kinds() {
    use embedded_hal::i2c::{ErrorKind as K, NoAcknowledgeSource};
    use robot_drivers::sensor::i2c::i2c_error_kind;
    assert_eq!(i2c_error_kind(K::Bus), ErrorKind::Bus);
    assert_eq!(i2c_error_kind(K::ArbitrationLoss), ErrorKind::Bus);
    assert_eq!(
        i2c_error_kind(K::NoAcknowledge(NoAcknowledgeSource::Address)),
        ErrorKind::Bus
    );
    assert_eq!(i2c_error_kind(K::Overrun), ErrorKind::Overrun);
    assert_eq!(i2c_error_kind(K::Other), ErrorKind::Other);
}

// ---- properties -------------------------------------------------------------

fn detection() -> impl Strategy<Value = Detection> {
    (
        -31_416i16..=31_416,
        0usize..3,
        prop::option::of(0u16..0xFFFF),
    )
        .prop_map(|(raw, c, id)| Detection {
            bearing_rad: f32::from(raw) / 10_000.0,
            class: Class::ALL[c],
            landmark_id: id,
        })
}

fn frame_strategy() -> impl Strategy<Value = (u8, Vec<Detection>)> {
    (
        any::<u8>(),
        prop::collection::vec(detection(), 0..=MAX_FRAME_DETECTIONS),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    /// Random bytes in random chunks never panic the parser, the frame
    /// decoder or the UART driver, and every reading is well-formed.
    #[test]
    fn random_bytes_never_panic(
        bytes in prop::collection::vec(any::<u8>(), 0..2048),
        cuts in prop::collection::vec(1usize..300, 0..20),
    ) {
        let _ = decode_frame(&bytes);
        let mut r = ChunkReader::default();
        let mut rest = &bytes[..];
        for c in cuts {
            let (a, b) = rest.split_at(c.min(rest.len()));
            r.push(a);
            rest = b;
        }
        r.push(rest);
        let mut cam = UartCamera::new(r).with_read_budget(97);
        for _ in 0..64 {
            match read(&mut cam) {
                Ok(d) => prop_assert!(d.len() <= MAX_FRAME_DETECTIONS),
                Err(e) => prop_assert!(matches!(e.kind(), ErrorKind::NotReady | ErrorKind::InvalidData)),
            }
        }
        prop_assert!(cam.stats().frames <= bytes.len() as u32 / MIN_FRAME_LEN as u32);
    }

    /// Sync-heavy random bytes (to exercise every resync path) never panic.
    #[test]
    fn sync_heavy_bytes_never_panic(
        bytes in prop::collection::vec(prop::sample::select(vec![0xA5u8, 0x5A, 0x02, 0x07, 0x0C, 0x00, 0xFF]), 0..3000),
    ) {
        let (events, p) = parse_all(&bytes);
        prop_assert!(p.pending() < MAX_FRAME_LEN);
        prop_assert_eq!(events.len() as u32, p.stats().frames + p.stats().rejected());
    }

    /// Encoding then decoding gives the detections back exactly.
    #[test]
    fn encode_decode_roundtrip((seq, dets) in frame_strategy()) {
        let bytes = encode(seq, &dets);
        let (frame, n) = decode_frame(&bytes).unwrap();
        prop_assert_eq!(n, bytes.len());
        prop_assert_eq!(frame.seq, seq);
        prop_assert_eq!(frame.detections.as_slice(), dets.as_slice());
    }

    /// Valid frames after random garbage are all recovered, in order, in
    /// any chunking; the UART driver reports the last of them.
    #[test]
    fn valid_frames_after_garbage_are_recovered(
        garbage in prop::collection::vec(any::<u8>(), 0..600),
        frames in prop::collection::vec(frame_strategy(), 1..5),
        chunk in 1usize..64,
    ) {
        let mut stream = garbage.clone();
        for (seq, dets) in &frames {
            stream.extend(encode(*seq, dets));
        }
        let mut p = FrameParser::new();
        let mut got = Vec::new();
        for c in stream.chunks(chunk) {
            p.feed(c, |e| if let Ok(f) = e { got.push(f) });
        }
        // Any frame found in the garbage itself comes first; the valid
        // frames are the last ones, all of them.
        prop_assert!(got.len() >= frames.len());
        let tail = &got[got.len() - frames.len()..];
        for (f, (seq, dets)) in tail.iter().zip(&frames) {
            prop_assert_eq!(f.seq, *seq);
            prop_assert_eq!(f.detections.as_slice(), dets.as_slice());
        }
        prop_assert_eq!(p.pending(), 0);

        let mut r = ChunkReader::default();
        for c in stream.chunks(chunk) {
            r.push(c);
        }
        // The stream may exceed one reading's budget: read until nothing
        // new, the last good reading is the last frame.
        let mut cam = UartCamera::new(r);
        let mut reading = None;
        for _ in 0..8 {
            match read(&mut cam) {
                Ok(d) => reading = Some(d),
                Err(SensorError::NoNewFrame) => break,
                Err(_) => {}
            }
        }
        let last = &frames[frames.len() - 1].1;
        let reading = reading.unwrap();
        prop_assert_eq!(reading.as_slice(), last.as_slice());
    }
}
