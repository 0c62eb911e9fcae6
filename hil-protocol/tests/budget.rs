//! The link budget SPEC.md states: bytes per lock-step exchange and the
//! step rate a 115200-baud 8N1 UART carries. Run with `--nocapture` to see
//! the table.

// Helpers outside #[test] fns unwrap too: a test fails by panicking.
#![allow(clippy::unwrap_used)]

mod common;

use common::*;
use hil_protocol::*;

/// Bits on the line per byte at 8N1: start, 8 data, stop.
const BITS_PER_BYTE: usize = 10;
const BAUD: usize = 115_200;

/// (host→firmware bytes, firmware→host bytes) of one step with `n`
/// representative detections.
fn exchange(n: usize) -> (usize, usize) {
    (
        frame_host(&representative_step(n)).len(),
        frame_device(&representative_output()).len(),
    )
}

/// Lock-step: the host waits for each answer, so the two directions add
/// up (the firmware's compute time comes on top).
fn max_steps_per_s(bytes: usize) -> f64 {
    BAUD as f64 / (BITS_PER_BYTE * bytes) as f64
}

#[test]
fn bytes_per_step_and_rate_at_115200_baud() {
    println!("detections  host->fw  fw->host  total  steps/s@115200");
    let mut rows = Vec::new();
    for n in [0, 1, 40, 64] {
        let (up, down) = exchange(n);
        let rate = max_steps_per_s(up + down);
        println!(
            "{n:>10}  {up:>8}  {down:>8}  {:>5}  {rate:>14.1}",
            up + down
        );
        rows.push((n, up, down, (rate * 10.0).floor() / 10.0));
    }
    let worst = MAX_HOST_FRAME_LEN + MAX_DEVICE_FRAME_LEN;
    println!(
        "worst case (bounds)      {MAX_HOST_FRAME_LEN:>8}  {MAX_DEVICE_FRAME_LEN:>8}  {worst:>5}  {:>14.1}",
        max_steps_per_s(worst)
    );

    // The numbers in SPEC.md.
    assert_eq!(rows[1], (1, 29, 89, 97.6));
    assert_eq!(rows[2], (40, 302, 89, 29.4));
    assert_eq!(rows[0].1, 22);
    assert_eq!(rows[3].1, 470);
    // A step frame grows by 7 bytes per recognised detection (f32 bearing,
    // class byte, Some + 1-byte id), plus COBS's byte in 254.
    assert_eq!(rows[2].1 - rows[1].1, 39 * 7);
    assert_eq!(worst, 1146);
}
