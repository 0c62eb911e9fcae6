//! The fuzz campaign's entry point for the camera's frame parser: what
//! `fuzz/fuzz_targets/sensor_frames.rs` hands its input to, and what
//! `tests/tests/fuzz_corpus.rs` feeds every committed corpus file through.
//!
//! [`sensor_frames`] **panics when a property fails** (that is how a
//! fuzzer sees a failure). Behind the `fuzz` feature: no board links it.
//!
//! # Examples
//!
//! ```
//! robot_drivers::sensor::fuzz::sensor_frames(&[3, 0xA5, 0x5A, 0x02, 0x00]);
//! ```

use super::frame::{decode_frame, encode_frame, Frame, FrameError, MAX_FRAME_LEN};
use super::parser::FrameParser;
use heapless::Vec;

/// Results compared between the two feeds, at most.
const KEPT: usize = 64;

/// Arbitrary bytes into a [`FrameParser`], in chunks of the first byte's
/// size and all at once: it must not panic, both feeds must report the
/// same frames and rejections in the same order, and every frame must
/// encode again to bytes that decode to the same frame.
pub fn sensor_frames(data: &[u8]) {
    let Some((&chunk, bytes)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(chunk).max(1);
    let mut chunked: Vec<Result<Frame, FrameError>, KEPT> = Vec::new();
    let mut parser = FrameParser::new();
    for piece in bytes.chunks(chunk) {
        parser.feed(piece, |r| {
            let _ = chunked.push(r);
        });
    }
    let mut whole: Vec<Result<Frame, FrameError>, KEPT> = Vec::new();
    let mut again = FrameParser::new();
    again.feed(bytes, |r| {
        let _ = whole.push(r);
    });
    assert_eq!(chunked, whole, "the chunking changed what was parsed");
    assert_eq!(
        parser.stats(),
        again.stats(),
        "the chunking changed the counts"
    );
    for frame in chunked.iter().flatten() {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = match encode_frame(frame.seq, &frame.detections, &mut buf) {
            Ok(n) => n,
            Err(e) => panic!("a parsed frame does not encode: {e:?}"),
        };
        match decode_frame(&buf[..n]) {
            Ok((back, used)) => {
                assert_eq!(used, n, "the re-encoded frame has another length");
                assert_eq!(back.seq, frame.seq);
                assert_eq!(
                    back.detections, frame.detections,
                    "the round trip changed it"
                );
            }
            Err(e) => panic!("a re-encoded frame does not decode: {e:?}"),
        }
    }
}
