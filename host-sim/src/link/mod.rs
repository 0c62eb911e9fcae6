//! The host end of the HIL link: `hil-protocol` frames to a firmware node,
//! in-process (`sil`), in QEMU (`qemu`) or on a serial port (`serial`), through an optional seeded fault
//! injector.
//!
//! The exchange is lock-step and every non-empty frame the firmware receives
//! gets exactly one answer (SPEC.md §8), so the host always knows how many
//! answer frames to read: it needs no timeout to stay in step, and a run
//! with faults is as reproducible as one without.
//!
//! The layers, one file each:
//!
//! - [`transport`]: the [`Transport`] trait, frames in and out, and its
//!   two pipes, [`InProcess`] and [`QemuTransport`];
//! - [`serial`]: [`SerialTransport`], a board (or a QEMU board on a
//!   pseudo-terminal) on a serial port, with timeouts;
//! - [`faults`]: [`FaultInjector`], a transport that wraps any transport
//!   with seeded drops, bit flips and duplicates (as smoltcp's
//!   `phy/fault_injector.rs` wraps a device): the client and the protocol
//!   code never know it is there;
//! - [`stats`]: what both ends counted, for `summary.json`;
//! - [`client`]: [`Client`], the host's side of the protocol (hello, setup
//!   with retries, steps, particle snapshots, statistics).
//!
//! # Examples
//!
//! ```
//! use host_sim::link::{Client, InProcess};
//! let mut client = Client::new(Box::new(InProcess::<64>::new()), None);
//! let hello = client.hello().unwrap();
//! assert_eq!(hello.particle_capacity, 64);
//! ```

pub mod client;
pub mod faults;
pub mod serial;
pub mod stats;
pub mod transport;

pub use client::{Client, DeviceHello, LinkError, SetupItem, StepResult, STEP_TRIES};
pub use faults::{FaultCounts, FaultInjector, FaultLog, LinkFaults, LinkFaultsError};
pub use serial::{SerialError, SerialOptions, SerialTransport};
pub use stats::{FirmwareLinkStats, HostLinkStats, LinkReport};
pub use transport::{InProcess, QemuTransport, Sent, Transport, SIL_LANDMARKS, SIL_PLAN};
