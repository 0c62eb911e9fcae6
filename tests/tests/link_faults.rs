//! What real links do, survived: a board that resets mid-run, a link that
//! goes silent for 5 s, truncated and reordered frames, 10 % of frames
//! dropped and a bit flip in every hundredth byte, each seeded by
//! `--link-faults`. Every run ends, counts what happened, records every
//! step in `dataset.jsonl` (with how many times it was sent), marks the
//! lost ones in the trace (`answered` false), and re-localises. The host
//! retransmits a step whose answer is missing or damaged, and the firmware
//! answers a repeated `seq` from its cache without stepping again: so every
//! fault but a reset gives exactly the fault-free trace. A reset loses the
//! step it hit (the board comes back unconfigured; the host sets it up
//! again and the filter restarts). On QEMU the same faults give the trace
//! the in-process node gives.
//!
//! The QEMU test skips loudly without `qemu-system-arm` unless `CI` is set.

use host_sim::config::SimConfig;
use host_sim::link::{HostLinkStats, LinkFaults};
use host_sim::output::{trace_csv, Summary};
use host_sim::qemu;
use host_sim::sim::{self, RunOptions, RunOutput, Target};
use std::sync::OnceLock;

fn cfg(steps: u32) -> SimConfig {
    SimConfig {
        steps,
        seed: 5,
        ..SimConfig::default()
    }
}

fn run(cfg: &SimConfig, target: Target, spec: &str) -> RunOutput {
    let faults = Some(LinkFaults::parse(spec).expect("a fault spec"));
    sim::run_with(
        cfg,
        &RunOptions {
            target,
            faults,
            ..RunOptions::default()
        },
        &mut |_, _| {},
    )
    .unwrap_or_else(|e| panic!("{spec}: run failed: {e}"))
}

/// The fault-free trace of the 300-step run on sil.
fn clean_trace() -> &'static str {
    static CLEAN: OnceLock<String> = OnceLock::new();
    CLEAN.get_or_init(|| {
        let c = cfg(300);
        let out = sim::run_with(&c, &RunOptions::default(), &mut |_, _| {})
            .unwrap_or_else(|e| panic!("fault-free run failed: {e}"));
        trace_csv(&out.record)
    })
}

/// Runs `spec` on sil, checks that nothing was lost and the trace is the
/// fault-free one, returns the host counts.
fn nothing_lost(spec: &str) -> HostLinkStats {
    let (host, trace) = survives_with_trace(spec);
    assert_eq!(
        (host.steps_lost, host.outputs_lost),
        (0, 0),
        "{spec}: {host:?}"
    );
    assert!(
        trace == clean_trace(),
        "{spec}: the trace differs from the fault-free one"
    );
    host
}

/// Runs `spec` on sil, checks the common promises, returns the host counts.
fn survives(spec: &str) -> HostLinkStats {
    survives_with_trace(spec).0
}

fn survives_with_trace(spec: &str) -> (HostLinkStats, String) {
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
    // The in-process node's filter is timed (issue 11; presence only).
    assert!(s.filter_us_per_step.is_some_and(|us| us >= 0.0), "{spec}");
    // A retransmitted step is one line, with its tries.
    let tries: u32 = out.dataset.steps.iter().map(|s| s.tries - 1).sum();
    assert_eq!(tries, host.step_retries, "{spec}: {host:?}");
    println!("{spec}: {host:?}");
    (host, trace_csv(&out.record))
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
    let h = nothing_lost("silence=5");
    // 5 s at dt 0.1: 50 step frames, each retransmitted.
    assert_eq!(h.frames_silenced, 50, "{h:?}");
    assert_eq!(h.step_retries, 50, "{h:?}");
}

#[test]
fn truncated_and_reordered_frames() {
    let t = nothing_lost("truncate=0.05");
    assert!(t.frames_truncated > 10, "{t:?}");
    // A reordered step reaches the firmware after its retransmission,
    // which it answers from its cache.
    let r = nothing_lost("reorder=0.05");
    assert!(r.frames_reordered > 5, "{r:?}");
    assert!(r.step_retries >= r.frames_reordered, "{r:?}");
}

#[test]
fn ten_percent_of_frames_dropped() {
    let h = nothing_lost("drop=0.1");
    assert!(h.frames_corrupted_out > 20, "{h:?}");
    assert!(h.step_retries > 30, "{h:?}");
}

#[test]
fn a_bit_flip_in_every_hundredth_byte() {
    let h = nothing_lost("flip=0.01");
    // Most frames arrive damaged, both ways; every step still gets through.
    assert!(h.frames_corrupted_out > h.frames_sent / 2, "{h:?}");
    assert!(h.step_retries > 10 * 300, "{h:?}");
}

#[test]
fn dropped_and_flipped_together() {
    nothing_lost("drop=0.1,flip=0.01");
}

#[test]
fn a_retransmission_that_never_gets_through_is_a_clear_error() {
    let c = cfg(20);
    let faults = Some(LinkFaults::parse("drop=1").expect("a fault spec"));
    let Err(err) = sim::run_with(
        &c,
        &RunOptions {
            target: Target::Sil,
            faults,
            ..RunOptions::default()
        },
        &mut |_, _| {},
    ) else {
        panic!("a link that drops everything fails the run");
    };
    let msg = err.to_string();
    assert!(msg.contains("after 2000 tries"), "{msg}");
}

#[test]
fn dropped_and_flipped_on_qemu_gives_the_fault_free_trace() {
    let Some(dir) = tests::qemu_release_dir("link faults") else {
        return;
    };
    let c = cfg(100);
    let clean = run(&c, Target::Sil, "drop=0");
    let m4 = run(
        &c,
        Target::Qemu(Some(dir.join(qemu::BOARD_BIN))),
        "drop=0.1,flip=0.01",
    );
    let h = m4.link.expect("report").host;
    assert_eq!((h.steps_lost, h.outputs_lost), (0, 0), "{h:?}");
    assert!(h.step_retries > 100, "{h:?}");
    assert_eq!(trace_csv(&clean.record), trace_csv(&m4.record));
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
