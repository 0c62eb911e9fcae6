//! # qemu-microbit: the float HIL node on the Cortex-M0
//!
//! The core's `App` (float filter, every `f32` operation a software
//! routine) behind `hil-protocol` frames on the nRF51 UART: the library's
//! [`qemu_microbit::node`] loop, driven by `host-sim --target qemu-m0`. The
//! fixed-point node is `src/bin/qemu-microbit-fixed.rs`.
//!
//! The micro:bit's 16 KB of RAM bound the capacity: 16 detections a step
//! (the `firmware` feature `max-detections-16`, Cargo.toml) and
//! [`PARTICLES`]; README.md has the arithmetic.
#![no_std]
#![no_main]

/// Particle capacity of this build (the host's `--particles` may not exceed
/// it; the node says so in its `Hello`). README.md: what 16 KB hold.
pub const PARTICLES: usize = 144;

qemu_microbit::node_main!(firmware::filter::Float, PARTICLES);
