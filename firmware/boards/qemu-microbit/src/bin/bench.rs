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

use core::hint::black_box;
use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use firmware::bench_scenario::{self, Sensing};
use firmware::filter::ParticleFilter;
use firmware::hil::HilNode;
use firmware::{geometry, math, sampling};
use qemu_microbit::{cycles, exit, fail};

/// Capacity of the filter every case runs in.
const CAPACITY: usize = 400;

/// `(particles, detections, measured steps, sensing)`, known ids: the
/// issue-14 cases (100 × 1, 400 × 1, 400 × 10), enough steps that each is
/// millions of instructions, so the 40-instruction tick and the clock reads
/// are far below 0.1%.
const CASES: [(usize, usize, u32, Sensing); 3] = [
    (100, 1, 100, Sensing::KNOWN),
    (400, 1, 30, Sensing::KNOWN),
    (400, 10, 20, Sensing::KNOWN),
];

/// Calls per primitive measured.
const PRIM_CALLS: u32 = 1000;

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

    // The cost of the clock itself: one interval is two reads.
    let mut ticks = 0u64;
    for _ in 0..1000 {
        let t0 = clock.now();
        let t1 = clock.now();
        ticks += t1 - t0;
    }
    hprintln!("clock: intervals=1000 ticks={}", ticks);

    primitives(&clock);

    // The filter lives in a static, not on main's stack.
    let Some(pf) = cortex_m::singleton!(: ParticleFilter<CAPACITY> =
        ParticleFilter::new(firmware::filter::FilterConfig::default()))
    else {
        fail("filter taken twice");
    };
    for (n, d, steps, sensing) in CASES {
        let Ok((mut world, map, mut rng)) = bench_scenario::setup_with(pf, n, d, sensing) else {
            fail("scenario setup refused");
        };
        // Marks the start of the measured steps (for instruction traces of
        // QEMU, `-d exec`: docs/BENCHMARKS.md).
        hprintln!("measure: particles={} detections={}", n, d);
        let t = bench_scenario::measure(pf, &mut world, &map, &mut rng, steps, || clock.now());
        // Known-id cases print what they always printed.
        if sensing.class_only {
            hprintln!(
                "case: particles={} detections={} correspondence=class class_confusion_pct={} warmup={} steps={} predict={} update={} estimate={} resampled={} staged={} reinitialised={} position_error_mm={}",
                n,
                d,
                (sensing.class_confusion * 100.0 + 0.5) as u32,
                bench_scenario::WARMUP_STEPS,
                t.steps,
                t.predict,
                t.update,
                t.estimate,
                t.resampled,
                t.staged,
                t.reinitialised,
                t.position_error_mm
            );
        } else {
            hprintln!(
                "case: particles={} detections={} warmup={} steps={} predict={} update={} estimate={} resampled={} staged={} reinitialised={} position_error_mm={}",
                n,
                d,
                bench_scenario::WARMUP_STEPS,
                t.steps,
                t.predict,
                t.update,
                t.estimate,
                t.resampled,
                t.staged,
                t.reinitialised,
                t.position_error_mm
            );
        }
    }
    hprintln!("done");
    exit(true)
}

/// Ticks for `PRIM_CALLS` calls of `f` on varying inputs, and for the same
/// loop with `f` replaced by a pass-through (the loop's own cost).
fn time_calls(clock: &cycles::Cycles, mut f: impl FnMut(f32, f32) -> f32) -> (u64, u64) {
    let input = |i: u32| {
        let t = i as f32 * (1.0 / PRIM_CALLS as f32);
        (black_box(8.0 * t - 4.0), black_box(3.0 - 5.0 * t))
    };
    let t0 = clock.now();
    for i in 0..PRIM_CALLS {
        let (a, b) = input(i);
        black_box(f(a, b));
    }
    let t1 = clock.now();
    for i in 0..PRIM_CALLS {
        let (a, b) = input(i);
        black_box(a + b);
    }
    let t2 = clock.now();
    (t1 - t0, t2 - t1)
}

/// Instruction costs of the math the filter is made of.
fn primitives(clock: &cycles::Cycles) {
    let mut rng = bench_scenario::filter_rng();
    let report = |name: &str, (ticks, empty): (u64, u64)| {
        hprintln!(
            "prim: name={} calls={} ticks={} empty_ticks={}",
            name,
            PRIM_CALLS,
            ticks,
            empty
        );
    };
    report("atan2", time_calls(clock, math::atan2));
    report("sin", time_calls(clock, |a, _| math::sin(a)));
    report("cos", time_calls(clock, |a, _| math::cos(a)));
    report("exp", time_calls(clock, |a, _| math::exp(a)));
    report("ln", time_calls(clock, |a, b| math::ln(a * a + b)));
    report("sqrt", time_calls(clock, |a, b| math::sqrt(a * a + b)));
    report(
        "wrap_angle",
        time_calls(clock, |a, b| geometry::wrap(a * b)),
    );
    report(
        "normal",
        time_calls(clock, |a, _| a + sampling::normal(&mut rng)),
    );
    report(
        "uniform",
        time_calls(clock, |a, _| a + sampling::uniform(&mut rng)),
    );
}
