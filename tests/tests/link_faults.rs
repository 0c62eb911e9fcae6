//! What real links do, survived: a board that resets mid-run, a link that
//! goes silent for 5 s, truncated and reordered frames, and 10 % of frames
//! damaged with bit flips, each seeded by `--link-faults`. Every run ends,
//! counts what happened, records every step in `dataset.jsonl`, marks the
//! lost ones in the trace (`answered` false), and re-localises; on QEMU the
//! same faults give the trace the in-process node gives.
//!
//! The QEMU test skips loudly without `qemu-system-arm` unless `CI` is set.

use host_sim::config::SimConfig;
use host_sim::link::{HostLinkStats, LinkFaults};
use host_sim::output::{trace_csv, Summary};
use host_sim::qemu;
use host_sim::sim::{self, RunOptions, RunOutput, Target};

fn cfg(steps: u32) -> SimConfig {
    SimConfig {
        steps,
        seed: 5,
        ..SimConfig::default()
    }
}

fn run(cfg: &SimConfig, target: Target, spec: &str) -> RunOutput {
    let faults = Some(LinkFaults::parse(spec).expect("a fault spec"));
    sim::run_with(cfg, &RunOptions { target, faults }, &mut |_, _| {})
        .unwrap_or_else(|e| panic!("{spec}: run failed: {e}"))
}

/// Runs `spec` on sil, checks the common promises, returns the host counts.
fn survives(spec: &str) -> HostLinkStats {
    let c = cfg(300);
    let out = run(&c, Target::Sil, spec);
    let host = out.link.expect("a link report").host;
    // Every step is in the dataset and in the trace, lost or not.
    assert_eq!(out.dataset.steps.len(), 300, "{spec}");
    assert_eq!(out.record.steps.len(), 300, "{spec}");
    let unanswered = out.record.steps.iter().filter(|s| !s.answered).count() as u32;
    let undelivered = out.dataset.steps.iter().filter(|s| !s.delivered).count() as u32;
    assert_eq!(unanswered, host.outputs_lost, "{spec}: {host:?}");
    assert_eq!(undelivered, host.steps_lost, "{spec}: {host:?}");
    // Re-localised by the end.
    let s = Summary::of_run(&out, &c, "sil");
    assert!(s.final_position_error_m < 0.5, "{spec}: {s:?}");
    println!("{spec}: {host:?}");
    host
}

#[test]
fn a_board_reset_mid_run_is_noticed_and_set_up_again() {
    let h = survives("reset=0.02");
    assert!(h.resets_injected >= 3, "{h:?}");
    assert_eq!(h.reboots_detected, h.resets_injected, "{h:?}");
    // The step each reset hit is lost, no other.
    assert_eq!(h.outputs_lost, h.resets_injected, "{h:?}");
}

#[test]
fn five_seconds_of_silence_then_the_link_comes_back() {
    let h = survives("silence=5");
    // 5 s at dt 0.1: 50 steps.
    assert_eq!(h.frames_silenced, 50, "{h:?}");
    assert_eq!(h.steps_lost, 50, "{h:?}");
}

#[test]
fn truncated_and_reordered_frames() {
    let t = survives("truncate=0.05");
    assert!(t.frames_truncated > 10, "{t:?}");
    let r = survives("reorder=0.05");
    assert!(r.frames_reordered > 5, "{r:?}");
    // A reordered step reaches the firmware late and is refused as stale.
    assert_eq!(r.steps_lost, r.frames_reordered, "{r:?}");
}

#[test]
fn ten_percent_of_frames_dropped_with_bit_flips() {
    let h = survives("drop=0.1,flip=0.0001");
    assert!(h.frames_corrupted_out > 20, "{h:?}");
}

#[test]
fn every_fault_at_once_on_qemu_gives_sil_trace() {
    let Some(dir) = tests::qemu_release_dir("link faults") else {
        return;
    };
    let spec = "reset=0.02,truncate=0.03,reorder=0.03,drop=0.05,flip=0.0001,silence=2";
    let c = cfg(200);
    let sil = run(&c, Target::Sil, spec);
    let m4 = run(&c, Target::Qemu(Some(dir.join(qemu::BOARD_BIN))), spec);
    let (a, b) = (sil.link.expect("report"), m4.link.expect("report"));
    assert!(b.host.reboots_detected > 0, "{b:?}");
    assert_eq!(a.host, b.host);
    assert_eq!(trace_csv(&sil.record), trace_csv(&m4.record));
}
