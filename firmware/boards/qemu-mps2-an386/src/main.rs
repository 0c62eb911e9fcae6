//! # qemu-mps2-an386: the HIL node
//!
//! The core's `App` behind `hil-protocol` frames on UART0: every byte the
//! host sends goes to a [`firmware::hil::HilNode`], every answer frame goes
//! back out. The host (`host-sim --target qemu`) is the world and keeps the
//! clock; the node never speaks unprompted. QEMU is ended by the host.
//!
//! Each boot is numbered (a counter in RAM the reset leaves alone) and the
//! node's `Hello` says which, so the host notices a reset; a `Reboot`
//! message resets the machine (`SYSRESETREQ`). Each step is timed by the
//! SysTick instruction count (`-icount shift=0`; QEMU's DWT cycle counter
//! reads 0), reported as the step output's `step_cycles`. The stack is
//! painted at boot; `Stats` reports its high-water mark.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use embedded_io::Read;
use firmware::hil::HilNode;
use qemu_mps2_an386::{cycles, fail, stack, uart};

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
    let node = take_node();
    // Building the node went deep (see `stack`): measure that, then paint
    // again so the host sees what the running node takes.
    let boot_peak = stack::peak_bytes();
    stack::repaint();
    let Some(core) = cortex_m::Peripherals::take() else {
        fail("core peripherals taken twice");
    };
    // Runs (and counts) for the life of this boot.
    let _clock = cycles::Cycles::start(core.SYST);
    node.set_step_counter(cycles::instructions);
    node.set_stack_probe(stack::peak_bytes);
    let boot = next_boot();
    node.set_boot(boot);
    hprintln!(
        "hil node: {} particles, {} landmarks, {} plan entries, boot {}, {} B of stack to build the node",
        PARTICLES,
        LANDMARKS,
        PLAN,
        boot,
        boot_peak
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
        if node.reboot_requested() {
            // The acknowledgement is out (UART0 writes are synchronous).
            cortex_m::peripheral::SCB::sys_reset();
        }
    }
}

/// The node, in a static: it is large (the particle arrays), too large
/// for `main`'s frame. Not inlined, so that the by-value construction's
/// temporary lives in this function's frame, gone once it returns, and not
/// in `main`'s for the life of the program.
#[inline(never)]
fn take_node() -> &'static mut Node {
    match cortex_m::singleton!(: Node = Node::new()) {
        Some(node) => node,
        None => fail("node taken twice"),
    }
}

/// Marks [`BOOTS`] as holding a count.
const BOOTS_MAGIC: u32 = 0xB007_C0DE;

/// `[BOOTS_MAGIC, boots]`, in RAM that neither the start-up code
/// (`.uninit` is not zeroed) nor a system reset clears.
// SAFETY (the attribute): `.uninit` is cortex-m-rt's NOLOAD RAM section,
// meant for exactly this; nothing else is placed by name there.
#[allow(unsafe_code)]
#[link_section = ".uninit.BOOTS"]
static mut BOOTS: core::mem::MaybeUninit<[u32; 2]> = core::mem::MaybeUninit::uninit();

/// This boot's number: one more than the last, or 1 when the RAM held no
/// count (power-on).
fn next_boot() -> u32 {
    let p = core::ptr::addr_of_mut!(BOOTS).cast::<[u32; 2]>();
    #[allow(unsafe_code)]
    // SAFETY: called once, from `main`, before any interrupt could touch
    // BOOTS (nothing else does); the pointer is to a static of exactly
    // this size and alignment; RAM always holds some bits, and every bit
    // pattern is a valid `[u32; 2]` (an unknown one fails the magic).
    let boot = unsafe {
        let [magic, n] = p.read_volatile();
        let boot = if magic == BOOTS_MAGIC {
            n.wrapping_add(1).max(1)
        } else {
            1
        };
        p.write_volatile([BOOTS_MAGIC, boot]);
        boot
    };
    boot
}
