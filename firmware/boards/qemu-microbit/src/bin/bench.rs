//! # bench: deterministic instruction counts of the filter on the Cortex-M0
//!
//! The board's second binary: the filter compiled for `thumbv6m-none-eabi`
//! (soft float), run on QEMU's mps2-an385 (`-machine mps2-an385`, a
//! Cortex-M3 with 4 MiB of RAM: it executes the same ARMv6-M instructions,
//! one virtual nanosecond each, and has room for the cases the micro:bit's
//! 16 KB cannot hold). It runs the fixed scenario of
//! [`bench_scenario`] (the same file `host-sim bench` and the criterion
//! benches compile) for each of the compiled-in [`CASES`], timing
//! predict, update (with resampling) and estimate with SysTick
//! ([`cycles`]). Under `qemu-system-arm -icount shift=0` a tick of the
//! an385's 25 MHz clock is exactly 40 instructions, so every count is the same on every run and every host
//! (`host-sim bench --target qemu-m0` and `tests/tests/budgets.rs` read them).
//!
//! Everything goes to semihosting stdout as `key=value` lines, raw ticks
//! only (the host does the division):
//!
//! ```text
//! bench: math=libm instructions_per_tick=40 arch=thumbv6m
//! sizes: particle_filter_400=… hil_node_200_48_16=…
//! clock: intervals=1000 ticks=…
//! prim: name=atan2 calls=1000 ticks=… empty_ticks=…
//! measure: particles=400 detections=10
//! case: particles=400 detections=10 warmup=20 steps=20 predict=… update=… estimate=… resampled=… staged=… reinitialised=… position_error_mm=…
//! done
//! ```
//!
//! then exits with success. UART0 is not used.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use firmware::bench_scenario::{self, Sensing};
use firmware::filter::ParticleFilter;
use firmware::hil::HilNode;

use qemu_microbit::{cycles, exit, fail};

/// Capacity of the filter every case runs in.
const CAPACITY: usize = 400;

/// `(particles, detections, measured steps, sensing)`, known ids: the
/// issue-14 cases (100 × 1, 400 × 1, 400 × 10), enough steps that each is
/// millions of instructions, so the 40-instruction tick and the clock reads
/// are far below 0.1%.
const CASES: [bench_scenario::Case; 3] = [
    (100, 1, 100, Sensing::KNOWN),
    (400, 1, 30, Sensing::KNOWN),
    (400, 10, 20, Sensing::KNOWN),
];

/// The math backend of this build.
const MATH: &str = "libm";

#[entry]
fn main() -> ! {
    let Some(core) = cortex_m::Peripherals::take() else {
        fail("core peripherals taken twice");
    };
    let clock = cycles::Cycles::start(core.SYST, cycles::AN385_CLOCK_HZ);
    hprintln!(
        "bench: math={} instructions_per_tick={} arch=thumbv6m",
        MATH,
        1_000_000_000 / cycles::AN385_CLOCK_HZ
    );
    hprintln!(
        "sizes: particle_filter_400={} hil_node_200_48_16={}",
        core::mem::size_of::<ParticleFilter<400>>(),
        core::mem::size_of::<HilNode<200, 48, 16>>(),
    );

    // The filter lives in a static, not on main's stack.
    let Some(pf) = cortex_m::singleton!(: ParticleFilter<CAPACITY> =
        ParticleFilter::new(firmware::filter::FilterConfig::default()))
    else {
        fail("filter taken twice");
    };
    let mut out = cortex_m_semihosting::hio::hstdout().unwrap_or_else(|()| fail("no semihosting"));
    match bench_scenario::report(pf, &CASES, || clock.now(), &mut out) {
        Ok(()) => {}
        Err(bench_scenario::ReportError::Setup(_)) => fail("scenario setup refused"),
        Err(bench_scenario::ReportError::Write) => fail("semihosting write failed"),
    }
    hprintln!("done");
    exit(true)
}
