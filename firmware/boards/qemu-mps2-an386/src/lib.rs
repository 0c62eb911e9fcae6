//! # qemu-mps2-an386: the firmware on QEMU's Cortex-M4F board
//!
//! The board `qemu-system-arm -machine mps2-an386` emulates: UART0 is the
//! link to the host (a Unix socket in tests, the terminal under
//! `cargo run`), semihosting carries diagnostics and the exit status,
//! SysTick under `-icount shift=0` counts instructions, and the stack is
//! painted at boot so its high-water mark can be read ([`stack`]).
//!
//! Two binaries share this library:
//!
//! - `qemu-mps2-an386` (`src/main.rs`): the HIL node — the core's `App`
//!   behind `hil-protocol` frames on UART0, which `host-sim --target qemu`
//!   drives;
//! - `selftest` (`src/bin/selftest.rs`): a fixed filter scenario whose
//!   estimate bits it prints, then a UART echo (the link and bit-exactness
//!   smoke test).
//!
//! Any panic prints its message on semihosting stderr and exits with
//! failure; so does a HardFault.
#![no_std]

pub mod cycles;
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
