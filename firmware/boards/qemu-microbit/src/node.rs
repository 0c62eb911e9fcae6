//! The HIL node's main loop, shared by the two node binaries: the float
//! node (`qemu-microbit`, `src/main.rs`) and the fixed-point node
//! (`qemu-microbit-fixed`, `src/bin/qemu-microbit-fixed.rs`), which differ
//! only in their filter's arithmetic and capacity ([`node_main!`]).
//!
//! Every byte the host sends goes to a [`firmware::hil::HilNode`], every
//! answer frame goes back out on the UART. The host
//! (`host-sim --target qemu-m0 [--arith fixed]`) is the world and keeps the
//! clock; the node's `Hello` names its arithmetic, so a host asking for the
//! other is refused before anything runs. Each step is timed by the SysTick
//! instruction count (`-icount shift=0`), reported as the step output's
//! `step_cycles`.

use crate::{cycles, fail, uart};
use cortex_m_semihosting::hprintln;
use embedded_io::Read;
use firmware::filter::Arith;
use firmware::hil::HilNode;

/// Landmark capacity (the host's default map has 40).
pub const LANDMARKS: usize = 48;
/// Waypoint / command-segment capacity.
pub const PLAN: usize = 16;

/// A node of `N` particles in the arithmetic `A`.
pub type Node<const N: usize, A> = HilNode<N, LANDMARKS, PLAN, A>;

/// Serves the host on the UART until the run ends (QEMU is killed, or a
/// write fails): `node` is built in place by [`node_main!`].
pub fn serve<const N: usize, A: Arith>(node: &'static mut Node<N, A>) -> ! {
    let Some(mut uart) = uart::Uart::take() else {
        fail("UART taken twice");
    };
    let Some(core) = cortex_m::Peripherals::take() else {
        fail("core peripherals taken twice");
    };
    let _clock = cycles::Cycles::start(core.SYST, cycles::MICROBIT_CLOCK_HZ);
    node.set_step_counter(cycles::instructions);
    // KLD sampling's bin set would run this stack into `.bss`.
    node.refuse_kld();
    hprintln!(
        "hil node (cortex-m0, {}): {} particles, {} landmarks, {} plan entries, {} bytes",
        A::NAME,
        N,
        LANDMARKS,
        PLAN,
        core::mem::size_of::<Node<N, A>>()
    );
    // Building the node in its static took far more stack than serving it
    // does: measure from here (`Stats` reports the running node's peak).
    crate::stack::repaint();
    node.set_stack_probe(crate::stack::peak_bytes);
    let mut buf = [0u8; 8];
    loop {
        let n = match uart.read(&mut buf) {
            Ok(n) => n,
            Err(e) => {
                // The frame the lost byte was in fails its CRC and the node
                // answers with an error. Carry on.
                cortex_m_semihosting::heprintln!("UART read: {}", e);
                continue;
            }
        };
        if node.receive(&buf[..n], &mut uart).is_err() {
            fail("UART write failed");
        }
        if node.reboot_requested() {
            cortex_m::peripheral::SCB::sys_reset();
        }
    }
}

/// A node binary's `main`: its node of `$n` particles in the arithmetic
/// `$arith`, built once in a static (zeroed `.bss` until then: the node is
/// most of RAM, and RAM could not hold it twice), then [`serve`]d.
#[macro_export]
macro_rules! node_main {
    ($arith:ty, $n:expr) => {
        #[cortex_m_rt::entry]
        fn main() -> ! {
            $crate::node::serve(node())
        }

        /// The node's RAM (zeroed `.bss` until [`node`] builds it there).
        static mut NODE: core::mem::MaybeUninit<$crate::node::Node<{ $n }, $arith>> =
            core::mem::MaybeUninit::uninit();

        /// Builds the node in [`NODE`], once; a second call fails the run.
        #[inline(never)]
        fn node() -> &'static mut $crate::node::Node<{ $n }, $arith> {
            static TAKEN: critical_section::Mutex<core::cell::Cell<bool>> =
                critical_section::Mutex::new(core::cell::Cell::new(false));
            if critical_section::with(|cs| TAKEN.borrow(cs).replace(true)) {
                $crate::fail("node taken twice");
            }
            let slot = core::ptr::addr_of_mut!(NODE);
            #[allow(unsafe_code)]
            // SAFETY: the flag above lets this run once, so this is the only
            // reference to NODE there ever is; `write` initialises it before
            // the reference is made.
            unsafe {
                (*slot).write(firmware::hil::HilNode::new())
            }
        }
    };
}
