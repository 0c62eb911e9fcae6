//! Seeded faults on the link, as a [`Transport`] that wraps any transport.
//!
//! [`FaultInjector`] sits between the [`Client`](super::Client) and the
//! pipe to the firmware, like smoltcp's `phy/fault_injector.rs` sits
//! between an interface and a device: it drops a byte of a frame, flips
//! bits and sends a host frame twice, and neither the client nor the
//! protocol code knows. It never touches a frame's `0x00` delimiter, so
//! the lock-step count of answers still holds.
//!
//! The draws of one exchange come from a generator seeded by the run's
//! seed and a key the injector reads from the host's frame itself (a
//! step's `seq`; the n-th setup or statistics request): which frames are
//! hit never depends on the lengths of earlier frames, so two targets
//! whose firmware computes the same bits see the same faults. The `Hello`
//! (whose answer differs between targets) and particle snapshots
//! (diagnostics for the figures) go through clean.
//!
//! # Examples
//!
//! ```
//! use host_sim::link::{Client, FaultInjector, InProcess, LinkFaults};
//!
//! let faults = LinkFaults::parse("drop=0.2,dup=0.1").unwrap();
//! let injector = FaultInjector::new(InProcess::<64>::new(), faults, 7);
//! let log = injector.log();
//! let mut client = Client::over(Box::new(injector));
//! assert_eq!(client.hello().unwrap().particle_capacity, 64); // Hello: clean
//! for _ in 0..10 {
//!     client.firmware_stats().unwrap();
//! }
//! assert!(log.get().frames_corrupted_out > 0);
//! ```

use super::transport::{Sent, Transport};
use crate::world::stream_seed;
use firmware::sampling;
use hil_protocol::{decode_host, encode_host, HostMsg, MAX_FRAME_LEN};
use rand_core::SeedableRng;
use rand_xorshift::XorShiftRng;
use serde::Serialize;
use std::cell::Cell;
use std::fmt;
use std::io;
use std::rc::Rc;

/// Faults injected on the link, each with its probability.
///
/// - `drop`: per frame, one random byte of it (never the delimiter) is lost;
/// - `flip`: per byte (never the delimiter), one random bit of it flips;
/// - `dup`: per host frame, it is sent twice;
/// - `truncate`: per frame, its tail from a random byte on is lost (the
///   delimiter stays: the receiver sees a short frame);
/// - `reorder`: per step, its frame is held back and sent after the next
///   step's (the firmware runs the later one and refuses the stale one);
/// - `reset`: per step, the board is rebooted just before it
///   ([`HostMsg::Reboot`]): the host must notice (the firmware answers
///   "not ready", its `Hello` has a new `boot`), set it up again and carry on;
/// - `silence`: once, from a step drawn from the seed among the first 100,
///   the link carries nothing either way for this many seconds of run
///   time (`silence / dt` steps), then comes back.
///
/// Drops, flips and truncation hit both directions; duplication and
/// reordering only the host's frames (a duplicated `Step` is answered again
/// from the firmware's cache).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LinkFaults {
    /// Probability a frame loses a byte.
    pub drop: f64,
    /// Probability a byte has a bit flipped.
    pub flip: f64,
    /// Probability a host frame is sent twice.
    pub dup: f64,
    /// Probability a frame loses its tail.
    pub truncate: f64,
    /// Probability a step's frame is sent after the next step's.
    pub reorder: f64,
    /// Probability the board reboots before a step.
    pub reset: f64,
    /// Seconds of run time the link is silent, once (0: never).
    pub silence: f64,
}

/// A `--link-faults` specification that does not parse.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum LinkFaultsError {
    /// An item is not `key=probability`.
    NotKeyValue(String),
    /// A value is not a number.
    NotANumber(String),
    /// A value is outside `[0, 1]` (the item).
    NotAProbability(String),
    /// A key is not `drop`, `flip` or `dup`.
    UnknownFault(String),
}

impl fmt::Display for LinkFaultsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinkFaultsError::NotKeyValue(item) => {
                write!(f, "--link-faults: `{item}` should be key=probability")
            }
            LinkFaultsError::NotANumber(v) => write!(f, "--link-faults: `{v}` is not a number"),
            LinkFaultsError::NotAProbability(item) => {
                write!(f, "--link-faults: {item} is not a probability in [0, 1]")
            }
            LinkFaultsError::UnknownFault(k) => write!(
                f,
                "--link-faults: unknown fault `{k}` (expected drop, flip, dup, truncate, reorder, reset, silence)"
            ),
        }
    }
}

impl std::error::Error for LinkFaultsError {}

impl LinkFaults {
    /// No faults.
    pub const NONE: LinkFaults = LinkFaults {
        drop: 0.0,
        flip: 0.0,
        dup: 0.0,
        truncate: 0.0,
        reorder: 0.0,
        reset: 0.0,
        silence: 0.0,
    };

    /// Parses `drop=P,flip=P,dup=P,truncate=P,reorder=P,reset=P,silence=S`
    /// (any subset, any order; `silence` in seconds, at most 3600).
    pub fn parse(text: &str) -> Result<Self, LinkFaultsError> {
        let mut f = LinkFaults::default();
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (key, value) = item
                .split_once('=')
                .ok_or_else(|| LinkFaultsError::NotKeyValue(item.to_string()))?;
            let p: f64 = value
                .trim()
                .parse()
                .map_err(|_| LinkFaultsError::NotANumber(value.to_string()))?;
            let key = key.trim();
            if key == "silence" {
                if !(0.0..=3600.0).contains(&p) {
                    return Err(LinkFaultsError::NotAProbability(format!("{key}={value}")));
                }
                f.silence = p;
                continue;
            }
            if !(0.0..=1.0).contains(&p) {
                return Err(LinkFaultsError::NotAProbability(format!("{key}={value}")));
            }
            match key {
                "drop" => f.drop = p,
                "flip" => f.flip = p,
                "dup" => f.dup = p,
                "truncate" => f.truncate = p,
                "reorder" => f.reorder = p,
                "reset" => f.reset = p,
                other => return Err(LinkFaultsError::UnknownFault(other.to_string())),
            }
        }
        Ok(f)
    }

    /// Whether any fault has a non-zero probability.
    pub fn any(&self) -> bool {
        self.drop > 0.0
            || self.flip > 0.0
            || self.dup > 0.0
            || self.truncate > 0.0
            || self.reorder > 0.0
            || self.reset > 0.0
            || self.silence > 0.0
    }

    /// The specification [`LinkFaults::parse`] reads back, the kinds that
    /// are set only.
    pub fn spec(&self) -> String {
        [
            ("drop", self.drop),
            ("flip", self.flip),
            ("dup", self.dup),
            ("truncate", self.truncate),
            ("reorder", self.reorder),
            ("reset", self.reset),
            ("silence", self.silence),
        ]
        .iter()
        .filter(|(_, v)| *v > 0.0)
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(",")
    }
}

/// What the injector did to the traffic.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FaultCounts {
    /// Host frames corrupted (a byte dropped or a bit flipped).
    pub frames_corrupted_out: u32,
    /// Host frames duplicated.
    pub frames_duplicated: u32,
    /// Answer frames corrupted on the way back.
    pub answers_corrupted_in: u32,
    /// Frames truncated (either way).
    pub frames_truncated: u32,
    /// Step frames sent after the next one.
    pub frames_reordered: u32,
    /// Reboots injected.
    pub resets: u32,
    /// Frames lost to the silence (either way).
    pub frames_silenced: u32,
}

/// A handle on an injector's [`FaultCounts`] that outlives lending the
/// injector to a client.
#[derive(Clone, Debug, Default)]
pub struct FaultLog(Rc<Cell<FaultCounts>>);

impl FaultLog {
    /// The counts so far.
    pub fn get(&self) -> FaultCounts {
        self.0.get()
    }

    fn update(&self, f: impl FnOnce(&mut FaultCounts)) {
        let mut c = self.0.get();
        f(&mut c);
        self.0.set(c);
    }
}

/// Key spaces of the exchanges that go through the faults.
const STEP_KEYS: u64 = 1 << 40;
const SETUP_KEYS: u64 = 2 << 40;
const STATS_KEYS: u64 = 3 << 40;
const SILENCE_KEY: u64 = 4 << 40;

/// A transport that injects [`LinkFaults`] into another (see the module
/// docs).
pub struct FaultInjector<T> {
    inner: T,
    faults: LinkFaults,
    seed: u64,
    /// The generator of the exchange under way.
    rng: XorShiftRng,
    /// Whether the exchange under way goes through the faults.
    faulty: bool,
    /// Setup and statistics requests so far (keys their faults).
    setups: u64,
    /// Step frames so far (keys their faults: the firmware's `seq`
    /// restarts after a reboot, this does not).
    steps: u64,
    /// A step frame held back, to go after the next one.
    held: Option<Vec<u8>>,
    /// The silent steps, `[start, end)` in step frames, once drawn.
    silent: Option<(u64, u64)>,
    log: FaultLog,
}

impl<T: Transport> FaultInjector<T> {
    /// Wraps `inner` with `faults`, seeded from the run's `seed`.
    pub fn new(inner: T, faults: LinkFaults, seed: u64) -> Self {
        FaultInjector {
            inner,
            faults,
            seed: stream_seed(seed, 0x6c69_6e6b),
            rng: XorShiftRng::seed_from_u64(0),
            faulty: false,
            setups: 0,
            steps: 0,
            held: None,
            silent: None,
            log: FaultLog::default(),
        }
    }

    /// A handle on what the injector has done.
    pub fn log(&self) -> FaultLog {
        self.log.clone()
    }

    /// The key of the exchange a host frame opens, `None` for the clean
    /// ones.
    fn key(&mut self, frame: &[u8]) -> Option<u64> {
        match decode_host(&mut frame.to_vec()).ok()? {
            HostMsg::Hello { .. } | HostMsg::RequestParticles { .. } => None,
            HostMsg::Step(input) => {
                self.steps += 1;
                if self.silent.is_none() && self.faults.silence > 0.0 {
                    let mut rng = XorShiftRng::seed_from_u64(stream_seed(self.seed, SILENCE_KEY));
                    let start = 1 + sampling::index(&mut rng, 100) as u64;
                    let dt = f64::from(input.dt_s).max(1e-3);
                    let len = (self.faults.silence / dt).ceil() as u64;
                    self.silent = Some((start, start + len));
                }
                Some(STEP_KEYS | self.steps)
            }
            HostMsg::GetStats => {
                self.setups += 1;
                Some(STATS_KEYS | self.setups)
            }
            _ => {
                self.setups += 1;
                Some(SETUP_KEYS | self.setups)
            }
        }
    }

    fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && f64::from(sampling::uniform(&mut self.rng)) < p
    }

    /// Applies drop and flip faults to one frame (delimiter last, kept).
    /// Returns whether it changed.
    fn corrupt(&mut self, frame: &mut Vec<u8>) -> bool {
        let body = frame.len().saturating_sub(1);
        let mut changed = false;
        if body > 0 && self.faults.flip > 0.0 {
            let p = self.faults.flip;
            for byte in &mut frame[..body] {
                if f64::from(sampling::uniform(&mut self.rng)) < p {
                    *byte ^= 1 << sampling::index(&mut self.rng, 8);
                    changed = true;
                }
            }
        }
        if body > 0 && self.chance(self.faults.drop) {
            let i = sampling::index(&mut self.rng, body);
            frame.remove(i);
            changed = true;
        }
        let body = frame.len().saturating_sub(1);
        if body > 0 && self.chance(self.faults.truncate) {
            let i = sampling::index(&mut self.rng, body);
            frame.drain(i..body);
            self.log.update(|c| c.frames_truncated += 1);
            changed = true;
        }
        changed
    }

    /// Whether step frame number `self.steps` falls in the silence.
    fn in_silence(&self) -> bool {
        self.silent
            .is_some_and(|(a, b)| (a..b).contains(&self.steps))
    }

    /// Reboots the board through the link (`HostMsg::Reboot`), reads its
    /// acknowledgement, and gives a real board time to come back.
    fn reboot(&mut self) -> io::Result<()> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode_host(&HostMsg::Reboot, &mut buf)
            .map_err(|e| io::Error::other(format!("cannot encode Reboot: {e}")))?;
        let sent = self.inner.send(&buf[..n])?;
        for _ in 0..sent.answers_due {
            self.inner.recv_frame()?;
        }
        self.log.update(|c| c.resets += 1);
        std::thread::sleep(self.inner.reboot_settle());
        Ok(())
    }
}

impl<T: Transport> Transport for FaultInjector<T> {
    fn filter_ns(&self) -> Option<u64> {
        self.inner.filter_ns()
    }

    fn send(&mut self, bytes: &[u8]) -> io::Result<Sent> {
        let key = self.key(bytes);
        self.faulty = key.is_some() && self.faults.any();
        let Some(key) = key.filter(|_| self.faulty) else {
            return self.inner.send(bytes);
        };
        let is_step = key & !((1 << 40) - 1) == STEP_KEYS;
        if is_step && self.in_silence() {
            // Gone, and so is anything held back.
            let lost = 1 + u32::from(self.held.take().is_some());
            self.log.update(|c| c.frames_silenced += lost);
            self.faulty = false;
            return Ok(Sent {
                frames: 0,
                answers_due: 0,
                intact: false,
            });
        }
        self.rng = XorShiftRng::seed_from_u64(stream_seed(self.seed, key));
        if is_step && self.chance(self.faults.reset) {
            self.reboot()?;
        }
        if is_step && self.held.is_none() && self.chance(self.faults.reorder) {
            self.held = Some(bytes.to_vec());
            self.log.update(|c| c.frames_reordered += 1);
            return Ok(Sent {
                frames: 0,
                answers_due: 0,
                intact: false,
            });
        }
        let copies = if self.chance(self.faults.dup) {
            self.log.update(|c| c.frames_duplicated += 1);
            2
        } else {
            1
        };
        let mut intact = false;
        let mut wire = Vec::with_capacity(copies * bytes.len());
        for _ in 0..copies {
            let mut frame = bytes.to_vec();
            if self.corrupt(&mut frame) {
                self.log.update(|c| c.frames_corrupted_out += 1);
            } else {
                intact = true;
            }
            wire.extend_from_slice(&frame);
        }
        // A held step goes out after this frame, late.
        if let Some(late) = self.held.take() {
            wire.extend_from_slice(&late);
        }
        let sent = self.inner.send(&wire)?;
        Ok(Sent {
            frames: copies as u32,
            answers_due: sent.answers_due,
            intact: intact && sent.intact,
        })
    }

    fn recv_frame(&mut self) -> io::Result<Vec<u8>> {
        let mut frame = self.inner.recv_frame()?;
        if self.faulty && self.corrupt(&mut frame) {
            self.log.update(|c| c.answers_corrupted_in += 1);
        }
        Ok(frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::InProcess;

    #[test]
    fn faults_parse_and_bad_ones_are_named() {
        let f = LinkFaults::parse("drop=0.02,flip=0.001,dup=0.01").unwrap();
        assert_eq!((f.drop, f.flip, f.dup), (0.02, 0.001, 0.01));
        assert!(LinkFaults::parse("").unwrap() == LinkFaults::default());
        for (bad, err) in [
            ("drop", LinkFaultsError::NotKeyValue("drop".into())),
            ("drop=x", LinkFaultsError::NotANumber("x".into())),
            ("drop=2", LinkFaultsError::NotAProbability("drop=2".into())),
            ("lose=0.1", LinkFaultsError::UnknownFault("lose".into())),
            (
                "flip=-0.5",
                LinkFaultsError::NotAProbability("flip=-0.5".into()),
            ),
        ] {
            assert_eq!(LinkFaults::parse(bad), Err(err), "{bad}");
        }
    }

    #[test]
    fn the_injector_never_touches_the_delimiter() {
        let faults = LinkFaults {
            drop: 1.0,
            flip: 0.5,
            dup: 0.0,
            ..LinkFaults::NONE
        };
        let mut inj = FaultInjector::new(InProcess::<8>::new(), faults, 3);
        for _ in 0..200 {
            let mut f = vec![1u8, 2, 3, 4, 5, 6, 0];
            inj.corrupt(&mut f);
            assert_eq!(f.last(), Some(&0));
            assert_eq!(f.len(), 6);
        }
    }
}
