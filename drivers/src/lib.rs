//! # robot-drivers: the firmware's hal traits on real peripherals
//!
//! The drivers a robot-controller board hands to [`firmware::app::App::step`],
//! written against embedded-hal 1.0 and embedded-io 0.7 rather than any one
//! chip, so every line of them runs in `cargo test` on the host before it
//! touches hardware. They promise:
//!
//! - **No std, no heap, no panics on wire data.** Buffers have their size in
//!   their type; a corrupt, truncated or garbled camera stream is counted and
//!   reported as an error value, and never makes a driver panic.
//! - **Nothing hidden.** No registers and no initialisation inside: the
//!   board configures its timers, pins and UARTs and hands them over.
//!
//! One module per device:
//!
//! - [`encoder`]: quadrature encoders on 16-bit up/down timer counters,
//!   extended to the core's cumulative counts ([`firmware::hal::WheelEncoders`]).
//! - [`motor`]: DIR+PWM H-bridges, speed set-point to duty
//!   ([`firmware::hal::Motors`]).
//! - [`speed`]: closed-loop wheel speeds, a PI controller per wheel on the
//!   encoder rate, run at a fixed rate ([`speed::SpeedLoop`]).
//! - [`safety`]: when to stop the motors and feed the watchdog
//!   ([`safety::Supervisor`]).
//! - [`sensor`]: the bearing camera's binary frame, a resynchronising
//!   streaming parser, and the camera on a UART or on I2C
//!   ([`firmware::hal::BearingSensor`]).
//!
//! ```
//! use firmware::hal::{BearingSensor, Detection, Detections, WheelEncoders};
//! use firmware::map::Class;
//! use robot_drivers::encoder::{EncoderConfig, QuadratureCounter, QuadratureEncoders};
//! use robot_drivers::sensor::{frame, uart::UartCamera};
//!
//! struct Counter(u16);
//! impl QuadratureCounter for Counter {
//!     fn count(&mut self) -> u16 { self.0 }
//! }
//! let mut enc = QuadratureEncoders::new(Counter(0), Counter(0), EncoderConfig::default());
//! enc.left_mut().0 = 65_535; // one tick backward
//! assert_eq!(enc.read_counts().unwrap().left, -1);
//!
//! let mut bytes = [0u8; frame::MAX_FRAME_LEN];
//! let n = frame::encode_frame(0, &[Detection::by_class(0.1, Class::Red)], &mut bytes).unwrap();
//! let mut camera = UartCamera::new(&bytes[..n]);
//! let mut out = Detections::new();
//! camera.read_detections(&mut out).unwrap();
//! assert_eq!(out.len(), 1);
//! ```
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod encoder;
pub mod motor;
pub mod safety;
pub mod sensor;
pub mod speed;
