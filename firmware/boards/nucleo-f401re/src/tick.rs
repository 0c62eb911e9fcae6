//! The control clock: TIM5 interrupts at the wheel-speed loop's rate
//! (`robot.rs`'s `SPEED_LOOP_HZ`, 100 Hz), runs one period of the loop
//! ([`crate::wheels::on_tick`]) and every `SPEED_LOOP_HZ / CONTROL_HZ`-th
//! time counts a control period; the main loop sleeps until the count
//! moves.
//!
//! The count, not the wall clock, is the step's `dt`: a step that takes
//! longer than a period (1000 particles and many detections can) makes the
//! next wait return at once with two or more periods elapsed, and the core
//! is told the true `dt`, so odometry and the motion model stay right while
//! the loop rate drops. Step durations are measured with the DWT cycle
//! counter at the 84 MHz core clock.

use core::cell::RefCell;
use core::sync::atomic::{AtomicU32, Ordering};
use critical_section::Mutex;
use stm32f4xx_hal::pac::{self, interrupt};
use stm32f4xx_hal::prelude::*;
use stm32f4xx_hal::rcc::Rcc;
use stm32f4xx_hal::timer::{CounterHz, Event, Flag};

/// Control steps per second.
pub const CONTROL_HZ: u32 = 10;
/// One control period, seconds.
#[cfg(not(feature = "hil-link"))]
pub const PERIOD_S: f32 = 1.0 / CONTROL_HZ as f32;
/// The core clock, Hz (see `board::SYSCLK_HZ`).
pub const CYCLES_PER_US: u32 = crate::board::SYSCLK_HZ / 1_000_000;

/// Periods since start (wraps).
static TICKS: AtomicU32 = AtomicU32::new(0);
/// TIM5, once started (its interrupt clears the update flag).
static TIMER: Mutex<RefCell<Option<CounterHz<pac::TIM5>>>> = Mutex::new(RefCell::new(None));

/// Speed-loop periods per control period.
const LOOP_PER_CONTROL: u32 = crate::robot::SPEED_LOOP_HZ / CONTROL_HZ;
/// Speed-loop periods since the last control period (the interrupt's own).
static SUB: AtomicU32 = AtomicU32::new(0);

/// Milliseconds since start at the control resolution (wraps).
pub fn now_ms() -> u32 {
    now().wrapping_mul(1000 / CONTROL_HZ)
}

/// Starts TIM5 at the speed loop's rate with its update interrupt.
pub fn start(tim5: pac::TIM5, rcc: &mut Rcc) -> Result<(), stm32f4xx_hal::timer::Error> {
    let mut timer = tim5.counter_hz(rcc);
    timer.start(crate::robot::SPEED_LOOP_HZ.Hz())?;
    timer.listen(Event::Update);
    critical_section::with(|cs| TIMER.borrow(cs).replace(Some(timer)));
    crate::board::unmask(pac::Interrupt::TIM5);
    Ok(())
}

/// Periods since start.
pub fn now() -> u32 {
    TICKS.load(Ordering::Acquire)
}

/// Sleeps until the period count differs from `last`; returns it.
#[cfg(not(feature = "hil-link"))]
pub fn wait_for_tick(last: u32) -> u32 {
    loop {
        let now = now();
        if now != last {
            return now;
        }
        sleep_unless(|| TICKS.load(Ordering::Acquire) != last);
    }
}

/// Sleeps until the next interrupt unless `ready()` already holds.
///
/// Checked with interrupts masked, so an interrupt that makes `ready()` true
/// between the check and the `wfi` still wakes the core (a pending
/// interrupt ends `wfi` even while masked; it runs when the mask lifts).
pub fn sleep_unless(ready: impl Fn() -> bool) {
    cortex_m::interrupt::free(|_| {
        if !ready() {
            cortex_m::asm::wfi();
        }
    });
}

/// The DWT cycle counter (enabled by `board::Board::init`).
pub fn cycles() -> u32 {
    cortex_m::peripheral::DWT::cycle_count()
}

#[interrupt]
fn TIM5() {
    critical_section::with(|cs| {
        if let Some(timer) = TIMER.borrow_ref_mut(cs).as_mut() {
            timer.clear_flags(Flag::Update);
        }
    });
    crate::wheels::on_tick();
    // Only this interrupt touches SUB.
    let sub = SUB.load(Ordering::Relaxed) + 1;
    if sub >= LOOP_PER_CONTROL {
        SUB.store(0, Ordering::Relaxed);
        TICKS.fetch_add(1, Ordering::Release);
    } else {
        SUB.store(sub, Ordering::Relaxed);
    }
}
