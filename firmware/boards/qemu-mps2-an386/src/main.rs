//! # qemu-mps2-an386: the firmware on QEMU's Cortex-M4F board
//!
//! The board `qemu-system-arm -machine mps2-an386` emulates: UART0 is the
//! link to the host (a Unix socket in tests, the terminal under
//! `cargo run`), semihosting carries diagnostics and the exit status,
//! SysTick under `-icount shift=0` counts instructions.
//!
//! What it does now, until the HIL server loop replaces the echo:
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

mod cycles;
mod selftest;
mod uart;

use cortex_m_rt::{entry, exception, ExceptionFrame};
use cortex_m_semihosting::{debug, heprintln, hprintln};
use embedded_io::{Read, Write};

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

/// Ends the run through semihosting: QEMU exits with status 0 on success,
/// 1 on failure.
fn exit(success: bool) -> ! {
    debug::exit(if success {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    // Only reached without a semihosting host (a debugger that resumed).
    loop {
        cortex_m::asm::bkpt();
    }
}

/// Reports `why` on semihosting stderr and exits with failure.
fn fail(why: &str) -> ! {
    heprintln!("error: {}", why);
    exit(false)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    heprintln!("panic: {}", info);
    exit(false)
}

#[exception]
#[allow(unsafe_code)]
// SAFETY: cortex-m-rt requires the HardFault handler to be an `unsafe fn`;
// it only reads the stacked frame it is given and then exits.
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    heprintln!("HardFault: {:?}", frame);
    exit(false)
}
