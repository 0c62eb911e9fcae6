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
    encode_host, HostMsg, StepInput, WireDetection, WirePlanHeader, MAX_FRAME_LEN, PROTOCOL_VERSION,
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
    let mut out = Vec::new();
    let mut i = 0;
    while i < enc.len() {
        let code = enc[i] as usize;
        out.extend(&enc[i + 1..(i + code).min(enc.len())]);
        i += code;
        if code < 0xff && i < enc.len() {
            out.push(0);
        }
    }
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
