//! # nucleo-f401re: the localization firmware on a real robot controller
//!
//! An ST NUCLEO-F401RE (STM32F401RE: Cortex-M4F at 84 MHz, 512 KiB flash,
//! 96 KiB RAM) drives a two-wheeled robot: quadrature encoders on TIM2 and
//! TIM3, DIR+PWM H-bridges on TIM4, a bearing camera on USART1, and the HIL
//! link on USART2 (the on-board ST-LINK's virtual COM port). The pin map is
//! in [`board`] and README.md. Logs are defmt over RTT (`probe-rs run`).
//!
//! Two builds, chosen by a cargo feature:
//!
//! - **standalone** (default): [`standalone`] runs `App::step` at 10 Hz
//!   (TIM5) with the real drivers from `robot_drivers`, localising against
//!   the map and driving the plan in `mission.rs`.
//! - **`--features hil-link`**: [`hil_link`] serves `firmware::hil::HilNode`
//!   on USART2 so `host-sim` on the bench can drive the real processor; the
//!   motors stay stopped.
//!
//! Nothing that arrives on a wire can panic: the camera parser and the HIL
//! node reject bad bytes with counters. A real panic (a bug) prints through
//! `panic-probe` and halts.
#![no_std]
#![no_main]

mod board;
#[cfg(feature = "hil-link")]
mod hil_link;
#[cfg(not(feature = "hil-link"))]
mod mission;
mod ring;
mod robot;
#[cfg(not(feature = "hil-link"))]
mod standalone;
mod tick;

use cortex_m_rt::entry;
use defmt_rtt as _;
use panic_probe as _;

#[entry]
fn main() -> ! {
    let board = match board::Board::init(&robot::WIRING) {
        Ok(board) => board,
        Err(e) => halt(defmt::intern!("board init failed"), e),
    };
    #[cfg(feature = "hil-link")]
    hil_link::run(board);
    #[cfg(not(feature = "hil-link"))]
    standalone::run(board);
}

/// Logs why the firmware cannot go on and sleeps forever (the motors are
/// stopped or were never enabled).
fn halt<E: defmt::Format>(what: defmt::Str, why: E) -> ! {
    defmt::error!("{=istr}: {}", what, why);
    loop {
        cortex_m::asm::wfi();
    }
}
