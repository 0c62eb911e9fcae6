//! # qemu-microbit: the firmware on QEMU's micro:bit (nRF51822, Cortex-M0)
//!
//! The board `qemu-system-arm -machine microbit` emulates: a Cortex-M0 with
//! no FPU and 16 KB of RAM, which the nodes link for (built for 16
//! detections a step: README.md has the arithmetic). Its UART ([`uart`]) is the link to the host,
//! semihosting carries diagnostics and the exit status, SysTick under
//! `-icount shift=0` counts instructions ([`cycles`]).
//!
//! The binaries share this library:
//!
//! - `qemu-microbit` (`src/main.rs`): the HIL node — the core's `App`
//!   behind `hil-protocol` frames on the UART ([`node`]), which
//!   `host-sim --target qemu-m0` drives; `qemu-microbit-fixed`, the same
//!   node with the fixed-point filter (`--arith fixed`);
//! - `bench` (`src/bin/bench.rs`): instruction counts of the filter
//!   compiled for thumbv6m, run on QEMU's mps2-an385 (a Cortex-M3 with
//!   4 MiB of RAM: the same instructions, more room), and `bench-fixed`,
//!   the same for the fixed-point filter (both: [`bench::run`]).
//!
//! The Cortex-M0 (ARMv6-M) has no atomic read-modify-write instructions:
//! shared state here is either written by one side only or guarded by a
//! critical section (`critical-section-single-core`).
//!
//! Any panic prints its message on semihosting stderr and exits with
//! failure; so does a HardFault.
#![no_std]

pub mod bench;
pub mod cycles;
pub mod node;
// The M4F board's high-water mark (cortex-m-rt paints the stack at reset),
// the same code for the same linker symbols: `Stats` carries it.
#[path = "../../qemu-mps2-an386/src/stack.rs"]
pub mod stack;
pub mod uart;

use cortex_m_rt::{exception, ExceptionFrame};
use cortex_m_semihosting::{debug, heprintln};

/// Ends the run through semihosting: QEMU exits with status 0 on success,
/// 1 on failure.
pub fn exit(success: bool) -> ! {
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
pub fn fail(why: &str) -> ! {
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
