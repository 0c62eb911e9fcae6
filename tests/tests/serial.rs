//! `--target serial` without hardware: the QEMU Cortex-M4F HIL node with
//! its UART on a pseudo-terminal (`-serial pty`), driven over that
//! `/dev/pts/N` by the serial transport, writes the same `trace.csv` as
//! the in-process node, byte for byte, with and without link faults.
//!
//! Skips loudly without `qemu-system-arm` unless `CI` is set.

use host_sim::link::{LinkFaults, SerialOptions};
use host_sim::output::trace_csv;
use host_sim::qemu::{self, QemuOptions, QemuPty};
use host_sim::sim::Target;

use tests::{cfg, run_on as run};

fn board() -> Option<QemuPty> {
    let dir = tests::qemu_release_dir("serial over a pty")?;
    let board = QemuPty::launch(&dir.join(qemu::BOARD_BIN), &QemuOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(board.pty().starts_with("/dev/pts/"), "{:?}", board.pty());
    Some(board)
}

#[test]
fn serial_over_a_pty_writes_the_trace_sil_writes() {
    let Some(board) = board() else { return };
    let c = cfg(100, 5);
    let serial = run(&c, Target::Serial(SerialOptions::new(board.pty())), None);
    let sil = run(&c, Target::Sil, None);
    assert_eq!(
        trace_csv(&sil.record),
        trace_csv(&serial.record),
        "the trace over the pty differs from sil's"
    );
    assert_eq!(serial.dataset.header.target, "serial");
    // A second run on the same board: the port was released and the node
    // takes a new configuration.
    let faults = LinkFaults {
        drop: 0.02,
        flip: 0.001,
        dup: 0.01,
        ..LinkFaults::NONE
    };
    let serial = run(
        &c,
        Target::Serial(SerialOptions::new(board.pty())),
        Some(faults),
    );
    let sil = run(&c, Target::Sil, Some(faults));
    // Lost answers are retransmitted: nothing is lost, steps were resent.
    assert!(serial
        .link
        .is_some_and(|l| l.host.steps_lost == 0 && l.host.step_retries > 0));
    assert_eq!(trace_csv(&sil.record), trace_csv(&serial.record));
}
