//! Hardware in the loop: the same run on the in-process node (`sil`), the
//! core called directly (`direct`) and the real Cortex-M4F firmware in QEMU
//! (`qemu`) computes the same bits, with and without link faults, and a
//! recorded dataset replays to the same trace on both link targets.
//!
//! The QEMU tests skip loudly without `qemu-system-arm` unless `CI` is set
//! (`scripts/ensure-qemu.sh` installs it); in CI they must run.

use host_sim::link::LinkFaults;
use host_sim::output::{trace_csv, Summary};
use host_sim::qemu;
use host_sim::sim::{self, Target};

use tests::{cfg, run_on as run};

fn qemu_target() -> Option<Target> {
    let dir = tests::qemu_release_dir("HIL")?;
    Some(Target::Qemu(Some(dir.join(qemu::BOARD_BIN))))
}

const FAULTS: LinkFaults = LinkFaults {
    drop: 0.02,
    flip: 0.001,
    dup: 0.01,
    ..LinkFaults::NONE
};

/// The estimate fields of a summary, as bits.
fn estimates(s: &Summary) -> Vec<Option<u64>> {
    vec![
        s.converged_step.map(u64::from),
        s.position_rmse_m.map(f64::to_bits),
        s.heading_rmse_deg.map(f64::to_bits),
        Some(s.final_position_error_m.to_bits()),
        Some(s.final_heading_error_deg.to_bits()),
    ]
}

#[test]
fn frames_change_nothing_direct_and_sil_agree() {
    let c = cfg(120, 5);
    let direct = run(&c, Target::Direct, None);
    let sil = run(&c, Target::Sil, None);
    assert_eq!(trace_csv(&direct.record), trace_csv(&sil.record));
}

#[test]
fn faults_on_sil_are_counted_and_predicted_through() {
    let c = cfg(200, 5);
    let out = run(&c, Target::Sil, Some(FAULTS));
    let link = out.link.expect("link report");
    // The host retransmits a step whose answer is missing or damaged:
    // nothing is lost (tests/tests/link_faults.rs holds the trace to the
    // fault-free one).
    assert!(
        link.host.steps_lost == 0 && link.host.outputs_lost == 0 && link.host.step_retries > 0,
        "{link:?}"
    );
    let fw = link.firmware.expect("firmware stats");
    assert!(fw.crc_errors + fw.decode_errors > 0, "{fw:?}");
    // Every lost input shows up as a gap in the firmware's seq count, but
    // for those at the very end (no later step reveals them).
    let trailing = out
        .dataset
        .steps
        .iter()
        .rev()
        .take_while(|s| !s.delivered)
        .count() as u32;
    assert_eq!(fw.out_of_order, link.host.steps_lost - trailing, "{link:?}");
    let s = Summary::of_run(&out, &c, "sil");
    assert!(s.converged_step.is_some_and(|k| k <= 20), "{s:?}");
    assert!(s.position_rmse_m.unwrap() < 0.3);
    // Replay reproduces the trace byte for byte.
    let again = sim::replay(&out.dataset, &Target::Sil).expect("replay");
    assert_eq!(trace_csv(&out.record), trace_csv(&again.record));
}

#[test]
fn qemu_computes_the_same_bits_as_the_host() {
    let Some(qemu) = qemu_target() else { return };
    let c = cfg(300, 5);
    let sil = run(&c, Target::Sil, None);
    let m4 = run(&c, qemu, None);
    assert_eq!(
        trace_csv(&sil.record),
        trace_csv(&m4.record),
        "the Cortex-M4F trace differs from the x86 one"
    );
    let (a, b) = (
        Summary::of_run(&sil, &c, "sil"),
        Summary::of_run(&m4, &c, "qemu"),
    );
    assert_eq!(estimates(&a), estimates(&b));
    assert!(a.converged_step.is_some());
}

#[test]
fn faulty_qemu_run_converges_reports_losses_and_replays_on_both_targets() {
    let Some(qemu) = qemu_target() else { return };
    let c = cfg(300, 5);
    let out = run(&c, qemu.clone(), Some(FAULTS));
    let s = Summary::of_run(&out, &c, "qemu");
    assert!(s.converged_step.is_some(), "{s:?}");
    let link = out.link.expect("link report");
    // The host retransmits a step whose answer is missing or damaged:
    // nothing is lost (tests/tests/link_faults.rs holds the trace to the
    // fault-free one).
    assert!(
        link.host.steps_lost == 0 && link.host.outputs_lost == 0 && link.host.step_retries > 0,
        "{link:?}"
    );
    assert!(link.firmware.is_some_and(|f| f.crc_errors > 0), "{link:?}");
    // The same faults on the in-process node give the same run.
    let sil = run(&c, Target::Sil, Some(FAULTS));
    assert_eq!(trace_csv(&sil.record), trace_csv(&out.record));
    for target in [Target::Sil, qemu] {
        let again = sim::replay(&out.dataset, &target).expect("replay");
        assert_eq!(
            trace_csv(&out.record),
            trace_csv(&again.record),
            "replay on {} differs",
            target.name()
        );
    }
}
