//! # bench: deterministic instruction counts of the filter on the Cortex-M0
//!
//! (`bench-fixed` is the same for the fixed-point filter,
//! `ParticleFilter<N, Fixed>`; the body is the library's `bench::run`.)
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
//! bench: math=libm instructions_per_tick=40 arch=thumbv6m arith=float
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
use firmware::filter::{FilterConfig, Float, ParticleFilter};
use qemu_microbit::bench::{run, CAPACITY};
use qemu_microbit::fail;

#[entry]
fn main() -> ! {
    // The filter lives in a static, not on main's stack.
    let Some(pf) = cortex_m::singleton!(: ParticleFilter<CAPACITY, Float> =
        ParticleFilter::new(FilterConfig::default()))
    else {
        fail("filter taken twice");
    };
    run(pf)
}
