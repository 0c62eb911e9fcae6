//! The real firmware in QEMU: boot, bit-exact self-test, UART echo, exit
//! status.
//!
//! Builds `firmware/boards/qemu-mps2-an386` for thumbv7em-none-eabihf, boots
//! its `selftest` binary in `qemu-system-arm -machine mps2-an386 -icount shift=0` and checks
//!
//! - that the estimate of the fixed filter scenario computed on the
//!   emulated Cortex-M4F has the same `f32` bits as the same scenario
//!   computed here on the host (the scenario is one file, `selftest.rs` of
//!   the board, compiled into both);
//! - that UART0 echoes a few hundred random bytes unchanged;
//! - that EOT (0x04) ends the run with a successful exit status;
//! - that SysTick under `-icount` counts 40 instructions a tick and the
//!   self-test's count is the same on every boot.
//!
//! Without `qemu-system-arm` the tests skip loudly, unless `CI` is set
//! (to anything but empty, `0` or `false`): in CI a missing QEMU fails.
//! `scripts/ensure-qemu.sh` installs it.

use host_sim::qemu;

/// The scenario both sides run (the board's own file).
#[path = "../../firmware/boards/qemu-mps2-an386/src/selftest.rs"]
mod selftest;

use qemu::{QemuBoard, QemuOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

/// The self-test ELF, built once per test binary; `None` (after a loud
/// message) when QEMU is missing outside CI.
fn firmware_elf() -> Option<&'static Path> {
    static ELF: OnceLock<Option<PathBuf>> = OnceLock::new();
    ELF.get_or_init(|| {
        let dir = tests::qemu_release_dir("board self-test")?;
        check_shared_crate_versions();
        Some(dir.join(qemu::SELFTEST_BIN))
    })
    .as_deref()
}

/// The versions a lockfile pins for each package name.
fn locked_versions(lockfile: &Path) -> Vec<(String, String)> {
    let text = std::fs::read_to_string(lockfile)
        .unwrap_or_else(|e| panic!("reading {}: {e}", lockfile.display()));
    let mut out = Vec::new();
    let mut name = None;
    for line in text.lines() {
        if let Some(n) = line.strip_prefix("name = ") {
            name = Some(n.trim_matches('"').to_string());
        } else if let Some(v) = line.strip_prefix("version = ") {
            if let Some(n) = name.take() {
                out.push((n, v.trim_matches('"').to_string()));
            }
        }
    }
    out
}

/// The board has its own Cargo.lock: the crates the core computes with
/// must resolve to the same versions there as in the root workspace, or
/// the host and the board would not be running the same arithmetic.
fn check_shared_crate_versions() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let host = locked_versions(&root.join("Cargo.lock"));
    let board = locked_versions(&root.join("firmware/boards/qemu-mps2-an386/Cargo.lock"));
    for krate in [
        "libm",
        "micromath",
        "rand_core",
        "rand_xorshift",
        "heapless",
    ] {
        let pick = |lock: &[(String, String)]| {
            let mut v: Vec<String> = lock
                .iter()
                .filter(|(n, _)| n == krate)
                .map(|(_, v)| v.clone())
                .collect();
            v.sort();
            v
        };
        let (h, b) = (pick(&host), pick(&board));
        // A crate the board does not link (an optional feature) is fine.
        if !b.is_empty() {
            assert!(
                b.iter().all(|v| h.contains(v)),
                "{krate}: the board's Cargo.lock has {b:?}, the root's {h:?}; \
                 align them (cargo update -p {krate} --precise … in the board dir)"
            );
        }
    }
}

fn launch(elf: &Path) -> QemuBoard {
    let opts = QemuOptions {
        read_timeout: Some(Duration::from_secs(60)),
        ..QemuOptions::default()
    };
    QemuBoard::launch(elf, &opts).unwrap_or_else(|e| panic!("{e}"))
}

/// Reads up to and including the first `\n`, byte by byte (so nothing
/// after it is consumed).
fn read_line(board: &mut QemuBoard) -> Vec<u8> {
    let mut line = Vec::new();
    let mut b = [0u8; 1];
    while line.last() != Some(&b'\n') {
        match board.read(&mut b) {
            Ok(0) => panic!("UART closed after {line:?}; stderr: {:?}", board.stderr()),
            Ok(_) => line.push(b[0]),
            Err(e) => panic!("reading the self-test line after {line:?}: {e}"),
        }
        assert!(line.len() <= 64, "no newline in {line:?}");
    }
    line
}

/// Ends the run with EOT and returns the firmware's semihosting stdout.
fn finish(mut board: QemuBoard) -> String {
    board.write_all(&[0x04]).expect("send EOT");
    let status = board
        .wait_timeout(Duration::from_secs(60))
        .expect("wait for QEMU")
        .unwrap_or_else(|| panic!("QEMU still running 60 s after EOT"));
    let stderr = board.stderr().unwrap_or_default();
    assert!(
        status.success(),
        "firmware exited with {status}; stderr:\n{stderr}"
    );
    board.stdout().expect("QEMU stdout")
}

/// The value of `key=` in the semihosting output line starting `prefix`.
fn ticks(stdout: &str, prefix: &str) -> u64 {
    let line = stdout
        .lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("no {prefix:?} line in {stdout:?}"));
    let after = line
        .split_once(if prefix == "selftest:" {
            "ticks="
        } else {
            "-> "
        })
        .unwrap_or_else(|| panic!("malformed {line:?}"))
        .1;
    let digits: String = after.chars().take_while(char::is_ascii_digit).collect();
    digits.parse().unwrap_or_else(|e| panic!("{line:?}: {e}"))
}

/// xorshift32: the echo test's byte source.
fn random_bytes(n: usize, mut s: u32) -> Vec<u8> {
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            (s >> 24) as u8
        })
        .filter(|&b| b != 0x04)
        .collect()
}

#[test]
fn selftest_bits_match_the_host_and_uart_echoes() {
    let Some(elf) = firmware_elf() else { return };
    let host_bits = selftest::selftest_estimate().expect("host self-test");
    let expect = selftest::format_line(host_bits);

    let mut board = launch(elf);
    let line = read_line(&mut board);
    assert_eq!(
        String::from_utf8_lossy(&line),
        String::from_utf8_lossy(&expect),
        "Cortex-M4F estimate bits (left) differ from the host's (right): \
         host x={} y={} θ={}",
        f32::from_bits(host_bits[0]),
        f32::from_bits(host_bits[1]),
        f32::from_bits(host_bits[2]),
    );

    let data = random_bytes(600, 0x1234_5678);
    assert!(data.len() > 500);
    board.write_all(&data).expect("send");
    let mut echo = vec![0u8; data.len()];
    board.read_exact(&mut echo).expect("read the echo");
    assert_eq!(echo, data, "UART echo differs");

    let stdout = finish(board);
    eprintln!("firmware semihosting output:\n{stdout}");
}

#[test]
fn systick_counts_instructions_deterministically() {
    let Some(elf) = firmware_elf() else { return };
    let mut runs = Vec::new();
    for _ in 0..2 {
        let mut board = launch(elf);
        read_line(&mut board);
        let stdout = finish(board);
        runs.push((ticks(&stdout, "calibration:"), ticks(&stdout, "selftest:")));
    }
    eprintln!("(calibration ticks, self-test ticks) per boot: {runs:?}");
    // delay(1_000_000) is 2_000_002 instructions: 50_000 ticks of 40.
    let (calibration, selftest) = runs[0];
    assert!(
        calibration.abs_diff(50_000) <= 1,
        "SysTick is not 40 instructions a tick under -icount shift=0: {calibration}"
    );
    assert_eq!(runs[0], runs[1], "counts differ between boots");
    assert!(selftest > 0);
}
