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
//! node reject bad bytes with counters. A real panic (a bug) first forces
//! both motor PWM outputs off (the handler below), then logs over defmt and
//! halts; the independent watchdog, no longer fed, resets the MCU.
#![no_std]
#![no_main]

mod board;
#[cfg(feature = "hil-link")]
mod hil_link;
#[cfg(not(feature = "hil-link"))]
mod mission;
#[cfg(any(not(feature = "camera-i2c"), feature = "hil-link"))]
// With the camera on I2C only the HIL link's half of it is used.
#[cfg_attr(feature = "camera-i2c", allow(dead_code))]
mod ring;
mod robot;
#[cfg(not(feature = "hil-link"))]
mod standalone;
mod tick;
mod wheels;

use cortex_m_rt::entry;
use defmt_rtt as _;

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

/// A panic: the motors first, then the log, then a fault (which probe-rs
/// reports with a backtrace, as panic-probe did). The watchdog is not fed
/// any more, so a robot on its own resets, PWM off, after `watchdog_ms`.
#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    cortex_m::interrupt::disable();
    pwm_off();
    defmt::error!("panic: {}", defmt::Display2Format(info));
    cortex_m::asm::udf()
}

/// Forces both motor PWM outputs (TIM4 CH3, CH4) inactive and disables
/// them, whatever the rest of the firmware holds: a panic may have happened
/// with the motors' owner borrowed.
fn pwm_off() {
    #[allow(unsafe_code)]
    // SAFETY: only the panic handler uses this, with interrupts disabled and
    // never returning, so no other access to TIM4 can run after it; the
    // writes only turn the outputs off.
    let tim4 = unsafe { stm32f4xx_hal::pac::TIM4::steal() };
    tim4.ccmr2_output()
        .modify(|_, w| w.oc3m().force_inactive().oc4m().force_inactive());
    tim4.ccer()
        .modify(|_, w| w.cc3e().clear_bit().cc4e().clear_bit());
}
