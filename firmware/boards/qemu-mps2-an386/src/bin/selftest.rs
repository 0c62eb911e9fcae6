//! # selftest: a fixed filter scenario on the Cortex-M4F, then a UART echo
//!
//! The board's second binary (the first, `qemu-mps2-an386`, is the HIL
//! node). It checks the link and the arithmetic before any protocol:
//!
//! 1. Runs the fixed filter scenario of [`selftest`] on the M4F, timing it
//!    with [`cycles`], and sends the estimate's bits over UART0 as one line
//!    `XXXXXXXX YYYYYYYY TTTTTTTT\n`. The tick counts go to semihosting
//!    stdout (`selftest: ticks=…`, `calibration: …`).
//! 2. Echoes every byte it receives on UART0 until it receives `0x04`
//!    (EOT, not echoed), then exits with success.
//!
//! Any panic prints its message on semihosting stderr and exits with
//! failure; so does a HardFault.
#![no_std]
#![no_main]

#[path = "../selftest.rs"]
mod selftest;

use cortex_m_rt::entry;
use cortex_m_semihosting::{heprintln, hprintln};
use embedded_io::{Read, Write};
use qemu_mps2_an386::{cycles, exit, fail, uart};

/// The byte that ends the echo session (ASCII EOT, Ctrl-D).
const EOT: u8 = 0x04;

/// Iterations of the calibration delay loop (`2n + 2` instructions).
const CALIBRATION_LOOPS: u32 = 1_000_000;

#[entry]
fn main() -> ! {
    let Some(core) = cortex_m::Peripherals::take() else {
        fail("core peripherals taken twice");
    };
    let Some(mut uart) = uart::Uart0::take() else {
        fail("UART0 taken twice");
    };
    let clock = cycles::Cycles::start(core.SYST);

    // Calibrate: a loop of known instruction count.
    let t0 = clock.now();
    cortex_m::asm::delay(CALIBRATION_LOOPS);
    let calib = clock.now() - t0;
    hprintln!(
        "calibration: delay({}) = {} instructions -> {} ticks",
        CALIBRATION_LOOPS,
        2 * u64::from(CALIBRATION_LOOPS) + 2,
        calib
    );

    let t0 = clock.now();
    let bits = match selftest::selftest_estimate() {
        Ok(bits) => bits,
        Err(e) => {
            heprintln!("selftest failed: {:?}", e);
            exit(false);
        }
    };
    let ticks = clock.now() - t0;
    hprintln!(
        "selftest: ticks={} (~{} instructions at {} per tick)",
        ticks,
        ticks * cycles::INSTRUCTIONS_PER_TICK,
        cycles::INSTRUCTIONS_PER_TICK
    );

    if uart.write_all(&selftest::format_line(bits)).is_err() {
        fail("UART0 write failed");
    }
    echo(&mut uart)
}

/// Echoes bytes until EOT, then exits with success.
fn echo(uart: &mut uart::Uart0) -> ! {
    let mut buf = [0u8; 16];
    loop {
        let n = match uart.read(&mut buf) {
            Ok(n) => n,
            Err(e) => {
                heprintln!("UART0 read: {}", e);
                exit(false);
            }
        };
        let (data, eot) = match buf[..n].iter().position(|&b| b == EOT) {
            Some(i) => (&buf[..i], true),
            None => (&buf[..n], false),
        };
        if uart.write_all(data).is_err() {
            fail("UART0 write failed");
        }
        if eot {
            // Let the last echoed byte leave before QEMU stops.
            let _ = uart.flush();
            exit(true);
        }
    }
}
