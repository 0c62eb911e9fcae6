//! # qemu-mps2-an386: the HIL node
//!
//! The core's `App` behind `hil-protocol` frames on UART0: every byte the
//! host sends goes to a [`firmware::hil::HilNode`], every answer frame goes
//! back out. The host (`host-sim --target qemu`) is the world and keeps the
//! clock; the node never speaks unprompted. QEMU is ended by the host.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use embedded_io::Read;
use firmware::hil::HilNode;
use qemu_mps2_an386::{fail, uart};

/// Particle capacity of this build (the host's `--particles` may not exceed
/// it; the node says so in its `Hello`).
pub const PARTICLES: usize = 16_384;
/// Landmark capacity.
pub const LANDMARKS: usize = 256;
/// Waypoint / command-segment capacity.
pub const PLAN: usize = 1024;

type Node = HilNode<PARTICLES, LANDMARKS, PLAN>;

#[entry]
fn main() -> ! {
    let Some(mut uart) = uart::Uart0::take() else {
        fail("UART0 taken twice");
    };
    // The node is large (the particle arrays): it lives in a static, not on
    // the stack of `main`.
    let Some(node) = cortex_m::singleton!(: Node = Node::new()) else {
        fail("node taken twice");
    };
    hprintln!(
        "hil node: {} particles, {} landmarks, {} plan entries",
        PARTICLES,
        LANDMARKS,
        PLAN
    );
    let mut buf = [0u8; 64];
    loop {
        let n = match uart.read(&mut buf) {
            Ok(n) => n,
            Err(e) => {
                // An overrun loses bytes: the frame they were in fails its
                // CRC and the node answers with an error. Carry on.
                cortex_m_semihosting::heprintln!("UART0 read: {}", e);
                continue;
            }
        };
        if node.receive(&buf[..n], &mut uart).is_err() {
            fail("UART0 write failed");
        }
    }
}
