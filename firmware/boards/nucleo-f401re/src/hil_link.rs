//! HIL mode (feature `hil-link`): the host is the world. Every byte from
//! USART2 (the ST-LINK virtual COM port) goes to a
//! [`firmware::hil::HilNode`], every answer frame goes back out; the node
//! never speaks unprompted. The motors stay stopped: the robot can sit on
//! the bench.
//!
//! Once a second (TIM5 counts the time) the firmware logs at info the link
//! counters, the filter's estimate once the host has configured and reset
//! the node, and the real encoders' counts and camera parser's counters
//! (turn a wheel by hand, hold a landmark in front of the camera: a bench
//! check of the wiring while the host drives the filter).
//!
//! Each step is timed by the DWT cycle counter ([`tick::cycles`], 84 MHz):
//! the node reports it as the step output's `step_cycles`, so a host run's
//! summary states cycles per step and the share of the 84 MHz core at the
//! configured rate. A `HostMsg::Reboot` is acknowledged, then the board
//! resets itself ([`reboot`]: SCB system reset).
//!
//! The wheel-speed loop runs in TIM5's interrupt with stop targets (the
//! encoders are read there). The watchdog is fed by every turn of the main
//! loop (a HIL step is the host's to send, so an idle host is not a hang);
//! a host link silent for longer than `link_silence_ms` is logged and keeps
//! the motors stopped.

use crate::board::{Board, HIL_RX};
use crate::robot;
use crate::tick;
use crate::wheels::{self, SharedEncoders};
use firmware::hal::WheelEncoders as _;
use firmware::hil::HilNode;
use robot_drivers::safety::Supervisor;
use stm32f4xx_hal::prelude::*;

type Node = HilNode<{ robot::PARTICLES }, { robot::LANDMARKS_CAP }, { robot::PLAN_CAP }>;

/// Resets the board, as the host asked (`HostMsg::Reboot`, already
/// acknowledged): motors stopped, the acknowledgement's last byte out of
/// the shift register (`flush`), then an SCB system reset. The node comes
/// back unconfigured.
fn reboot(tx: &mut impl embedded_io::Write) -> ! {
    wheels::stop();
    let _ = tx.flush();
    defmt::warn!("hil: reboot requested by the host");
    cortex_m::peripheral::SCB::sys_reset()
}

/// Runs the node forever.
pub fn run(board: Board) -> ! {
    let Board {
        encoders,
        mut motors,
        #[cfg_attr(feature = "camera-i2c", allow(unused_mut))]
        mut camera,
        mut hil_tx,
        mut led,
        mut watchdog,
    } = board;
    let _ = motors.stop();
    match robot::speed_loop() {
        Ok(speed) => wheels::start(encoders, motors, speed),
        Err(e) => crate::halt(defmt::intern!("speed loop"), e),
    }
    let mut encoders = SharedEncoders;
    // In a static: the node is ~25 KiB.
    let Some(node) = cortex_m::singleton!(: Node = Node::new()) else {
        crate::halt(defmt::intern!("HIL node"), "taken twice")
    };
    node.set_step_counter(tick::cycles);
    defmt::info!(
        "hil-link: node of {} particles, {} landmarks, {} plan entries on USART2 at {} baud",
        robot::PARTICLES,
        robot::LANDMARKS_CAP,
        robot::PLAN_CAP,
        crate::board::HIL_BAUD
    );
    let mut buf = [0u8; 64];
    let mut last_report = tick::now();
    let mut last_frames = 0;
    let mut slowest_us = 0u32;
    watchdog.start(robot::WATCHDOG_MS.millis());
    let mut supervisor = Supervisor::new(robot::SAFETY, tick::now_ms());
    let mut seen_frames = 0;
    let mut silent = false;
    loop {
        watchdog.feed();
        let n = HIL_RX.pop_into(&mut buf);
        if n > 0 {
            let t0 = tick::cycles();
            // The writer is infallible; the node answers every frame.
            let Ok(()) = node.receive(&buf[..n], &mut hil_tx);
            // A chunk that completes a Step frame includes the whole filter
            // step (and the blocking transmission of the answer).
            slowest_us = slowest_us.max(tick::cycles().wrapping_sub(t0) / tick::CYCLES_PER_US);
            if node.reboot_requested() {
                reboot(&mut hil_tx);
            }
        } else {
            tick::sleep_unless(|| !HIL_RX.is_empty());
        }
        // Keep the camera's ring drained (its frames only feed the counters).
        #[cfg(not(feature = "camera-i2c"))]
        if camera.poll().is_err() {
            defmt::warn!("camera: receive error (bytes lost or line error)");
        }
        let frames = node.stats().frames_ok;
        if frames != seen_frames {
            seen_frames = frames;
            supervisor.link_frame(tick::now_ms());
        }
        let now_silent = supervisor.silence(tick::now_ms())
            == Some(robot_drivers::safety::StopReason::LinkSilent);
        if now_silent && !silent {
            wheels::stop();
            defmt::warn!(
                "hil: link silent for over {} ms; motors stopped",
                robot::SAFETY.link_silence_ms
            );
        }
        silent = now_silent;
        let now = tick::now();
        if now.wrapping_sub(last_report) >= tick::CONTROL_HZ {
            last_report = now;
            led.toggle();
            let Ok(c) = encoders.read_counts();
            #[cfg(feature = "camera-i2c")]
            {
                // Read the I2C camera once a second (its counters).
                let mut out = firmware::hal::Detections::new();
                let _ = firmware::hal::BearingSensor::read_detections(&mut camera, &mut out);
            }
            defmt::info!(
                "bench: encoders left={} right={} | camera {}",
                c.left,
                c.right,
                camera.stats()
            );
            let s = node.stats();
            let (full, overrun, line) = HIL_RX.losses();
            if s.frames_ok != last_frames || full + overrun + line > 0 {
                last_frames = s.frames_ok;
                defmt::info!(
                    "hil: frames ok={} crc={} decode={} overflow={} out_of_order={} | rx lost full={} overrun={} line={} | slowest chunk {}us",
                    s.frames_ok,
                    s.crc_errors,
                    s.decode_errors,
                    s.overflows,
                    s.out_of_order,
                    full,
                    overrun,
                    line,
                    slowest_us
                );
                slowest_us = 0;
                let app = node.app();
                if app.is_ready() {
                    let e = app.filter().estimate();
                    defmt::info!(
                        "hil: estimate x={} y={} th={} sxy={} n_eff={}",
                        e.pose.x,
                        e.pose.y,
                        e.pose.theta,
                        e.position_sigma(),
                        e.n_eff
                    );
                }
            }
        }
    }
}
