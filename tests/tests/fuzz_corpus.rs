//! The fuzz corpus as a regression suite on stable Rust: every file under
//! `fuzz/corpus/<target>/` goes through the very entry function its
//! `cargo fuzz` target calls (`firmware::hil::fuzz`,
//! `robot_drivers::sensor::fuzz`), which panics where the fuzzer would
//! report a crash.
//!
//! The hand-made seeds the campaign starts from are here too
//! (`FUZZ_WRITE_SEEDS=1` writes them into the corpus folders;
//! `scripts/fuzz-campaign.sh` does).

use firmware::app::AppConfig;
use firmware::hal::Detection;
use firmware::hil::{fuzz, wire_config};
use firmware::map::Class;
use hil_protocol::{
    checksum, decode_frame, encode_host, Error, HostMsg, StepInput, WireDetection, WirePlanHeader,
    CRC_LEN, MAX_FRAME_LEN, PROTOCOL_VERSION,
};
use robot_drivers::sensor::frame::encode_frame;
use std::path::PathBuf;

type Entry = fn(&[u8]);

const TARGETS: [(&str, Entry); 4] = [
    ("hil_node", fuzz::hil_node),
    ("host_frames", fuzz::host_frames),
    ("config", fuzz::config),
    ("sensor_frames", robot_drivers::sensor::fuzz::sensor_frames),
];

fn corpus_dir(target: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/corpus")
        .join(target)
}

fn frame(msg: &HostMsg) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_host(msg, &mut buf).expect("encodes");
    buf[..n].to_vec()
}

/// Valid inputs for each target, to start the fuzzer where the code is.
fn seeds() -> Vec<(&'static str, Vec<u8>)> {
    let cfg = AppConfig {
        particles: 16,
        ..AppConfig::default()
    };
    let step = |seq: u32| {
        let mut s = StepInput {
            seq,
            dt_s: 0.1,
            left_ticks: 40 * seq as i32,
            right_ticks: 38 * seq as i32,
            sensor_error: None,
            detections: Default::default(),
        };
        let _ = s.detections.push(WireDetection {
            bearing_rad: 0.4,
            class: 1,
            landmark_id: Some(1),
        });
        HostMsg::Step(s)
    };
    let msgs = [
        HostMsg::Hello {
            protocol_version: PROTOCOL_VERSION,
        },
        HostMsg::Configure(wire_config(&cfg)),
        HostMsg::SetPlan(WirePlanHeader::Idle),
        HostMsg::Reset,
        step(1),
        step(2),
        HostMsg::RequestParticles { seq: 2 },
        HostMsg::GetStats,
    ];
    let mut out = Vec::new();
    let mut stream = vec![7u8];
    for m in &msgs {
        stream.extend(frame(m));
        out.push(("host_frames", frame(m)));
    }
    out.push(("hil_node", stream));
    out.push((
        "config",
        postcard_body(&frame(&HostMsg::Configure(wire_config(&cfg)))),
    ));
    let mut buf = [0u8; 64];
    let dets = [
        Detection::by_class(0.1, Class::Blue),
        Detection::by_class(-2.0, Class::Red),
    ];
    let n = encode_frame(9, &dets, &mut buf).expect("encodes");
    let mut camera = vec![5u8, 0x00, 0x13];
    camera.extend(&buf[..n]);
    camera.extend(&buf[..n - 1]);
    out.push(("sensor_frames", camera));
    out
}

/// The postcard body of a `Configure` frame: the frame decoded back to
/// its message, which is the `WireConfig` after one tag byte.
fn postcard_body(frame: &[u8]) -> Vec<u8> {
    let mut raw = cobs_decode(&frame[..frame.len() - 1]);
    // Header: version (1) and tag (1); trailer: CRC-32C (4).
    raw.truncate(raw.len() - 4);
    raw.split_off(2)
}

fn cobs_decode(enc: &[u8]) -> Vec<u8> {
    cobs::decode_vec(enc).expect("a frame we encoded")
}

/// The byte stream a frame target's input holds: `hil_node`'s first byte
/// is its chunk size; `host_frames` is all stream.
fn stream_start(target: &str) -> Option<usize> {
    match target {
        "hil_node" => Some(1),
        "host_frames" => Some(0),
        _ => None,
    }
}

/// The frames of an earlier protocol version in a frame target's input:
/// the `(start, end)` of each piece between delimiters that passes its
/// CRC but carries a version byte below [`PROTOCOL_VERSION`] (what the
/// corpus of the last version holds after a bump). Such a frame only
/// reaches the node's version refusal, so a corpus of them tests nothing
/// else. (The refusal's own seed speaks a version from the future, 255,
/// which stays refused.)
fn stale_frames(target: &str, bytes: &[u8]) -> Vec<(usize, usize)> {
    let Some(start) = stream_start(target) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    let mut from = start.min(bytes.len());
    for piece in bytes[from..].split(|&b| b == 0) {
        let end = from + piece.len();
        if !piece.is_empty() && piece.len() <= MAX_FRAME_LEN {
            let mut copy = piece.to_vec();
            if let Err(Error::Version { got }) = decode_frame::<HostMsg>(&mut copy) {
                if got < PROTOCOL_VERSION {
                    out.push((from, end));
                }
            }
        }
        from = end + 1;
    }
    out
}

/// `bytes` with every stale frame rewritten at [`PROTOCOL_VERSION`]: the
/// version byte replaced and the CRC recomputed (the body is kept as it
/// is, so it decodes where the layout did not change).
fn upgraded(target: &str, bytes: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut at = 0;
    for (start, end) in stale_frames(target, bytes) {
        out.extend(&bytes[at..start]);
        let mut raw = cobs::decode_vec(&bytes[start..end]).expect("it passed its CRC");
        raw[0] = PROTOCOL_VERSION;
        let body = raw.len() - CRC_LEN;
        let crc = checksum(&raw[..body]);
        raw[body..].copy_from_slice(&crc.to_le_bytes());
        out.extend(cobs::encode_vec(&raw));
        at = end;
    }
    out.extend(&bytes[at..]);
    out
}

#[test]
fn the_seeds_exercise_each_target() {
    let write = std::env::var_os("FUZZ_WRITE_SEEDS").is_some();
    for (i, (target, bytes)) in seeds().into_iter().enumerate() {
        let entry = TARGETS.iter().find(|t| t.0 == target).expect("a target").1;
        entry(&bytes);
        if write {
            let dir = corpus_dir(target);
            std::fs::create_dir_all(&dir).expect("corpus dir");
            std::fs::write(dir.join(format!("seed-{i:02}")), &bytes).expect("write seed");
        }
    }
    // A `Hello` in a frame of a version from the future: refused.
    let future = at_version(
        &frame(&HostMsg::Hello {
            protocol_version: 255,
        }),
        255,
    );
    let mut stream = vec![255u8];
    stream.extend(&future);
    for (target, bytes) in [("host_frames", &future), ("hil_node", &stream)] {
        assert!(stale_frames(target, bytes).is_empty());
        let entry = TARGETS.iter().find(|t| t.0 == target).expect("a target").1;
        entry(bytes);
        if write {
            std::fs::write(corpus_dir(target).join("version-refused"), bytes).expect("write seed");
        }
    }
}

/// `frame` (a whole frame, delimiter included) at protocol version
/// `version`: the version byte replaced and the CRC recomputed.
fn at_version(frame: &[u8], version: u8) -> Vec<u8> {
    let mut raw = cobs_decode(&frame[..frame.len() - 1]);
    raw[0] = version;
    let body = raw.len() - CRC_LEN;
    let crc = checksum(&raw[..body]);
    raw[body..].copy_from_slice(&crc.to_le_bytes());
    let mut out = cobs::encode_vec(&raw);
    out.push(0);
    out
}

#[test]
fn every_corpus_file_passes_its_target() {
    let mut total = 0;
    for (target, entry) in TARGETS {
        let dir = corpus_dir(target);
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.expect("dir entry").path())
            .collect();
        files.sort();
        assert!(!files.is_empty(), "{} is empty", dir.display());
        for f in &files {
            let bytes = std::fs::read(f).expect("corpus file");
            let r = std::panic::catch_unwind(|| entry(&bytes));
            assert!(r.is_ok(), "{target}: {} fails", f.display());
        }
        total += files.len();
    }
    assert!(total >= TARGETS.len());
}

/// The frame targets' corpus speaks today's protocol: a file holding a
/// frame that passes its CRC at another version (the corpus of the last
/// version, after a bump) fails here, naming the fix:
/// `FUZZ_UPGRADE_CORPUS=1 cargo test -p tests --test fuzz_corpus` rewrites
/// each such frame's version byte and CRC in place (then rerun the
/// campaign, which re-minimises). The one seed that tests the refusal
/// itself speaks a version from the future (255), not an earlier one.
#[test]
fn the_corpus_speaks_the_current_protocol_version() {
    let upgrade = std::env::var_os("FUZZ_UPGRADE_CORPUS").is_some();
    let mut stale = Vec::new();
    for target in ["hil_node", "host_frames"] {
        for e in std::fs::read_dir(corpus_dir(target)).expect("corpus dir") {
            let path = e.expect("dir entry").path();
            let bytes = std::fs::read(&path).expect("corpus file");
            if stale_frames(target, &bytes).is_empty() {
                continue;
            }
            if upgrade {
                std::fs::write(&path, upgraded(target, &bytes)).expect("rewrite");
            } else {
                stale.push(path.display().to_string());
            }
        }
    }
    assert!(
        stale.is_empty(),
        "{} corpus files hold frames of an earlier protocol version than {PROTOCOL_VERSION} \
         (rewrite them: FUZZ_UPGRADE_CORPUS=1 cargo test -p tests --test fuzz_corpus): {:?}",
        stale.len(),
        &stale[..stale.len().min(5)]
    );
}

#[test]
fn a_stale_frame_is_found_and_upgraded() {
    let current = frame(&HostMsg::GetStats);
    let mut old = vec![3u8];
    old.extend(at_version(&current, PROTOCOL_VERSION - 1));
    old.extend(&current);
    assert_eq!(stale_frames("hil_node", &old).len(), 1);
    assert!(stale_frames("hil_node", &current).is_empty());
    let new = upgraded("hil_node", &old);
    assert!(stale_frames("hil_node", &new).is_empty());
    let mut expected = vec![3u8];
    expected.extend(&current);
    expected.extend(&current);
    assert_eq!(new, expected);
}
