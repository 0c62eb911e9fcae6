//! A streaming frame parser: bytes in any chunks, frames and errors out.
//!
//! [`FrameParser::feed`] takes whatever a UART delivered and reports every
//! complete frame and every rejected candidate, in stream order, to a
//! callback. It keeps at most one partial frame ([`MAX_FRAME_LEN`] bytes)
//! between calls, so a frame may be split across any number of reads.
//!
//! Resynchronisation: bytes before a sync pair are skipped (counted as
//! garbage). A candidate whose length byte is invalid, whose CRC fails or
//! that is cut short is rejected and the search restarts **one byte after
//! its first sync byte**, so a real frame that began inside a corrupt one
//! is still found. A candidate still waiting for bytes is rejected the moment
//! a frame starting inside it completes with a good CRC, so a garbage length
//! byte (claiming up to [`MAX_FRAME_LEN`] bytes) never holds back the frames
//! behind it. (The price: a real frame whose payload happens to hold a whole
//! frame with a good CRC is cut by it. That takes a sync pair, a valid
//! length byte and a matching 16-bit CRC at once, a chance of about one in
//! 10^10 per byte position of random payload.) The work per byte is
//! bounded: one scan of the held bytes for sync pairs, and each start
//! position has its CRC checked at most twice (once when its last byte
//! arrives behind another candidate, once at the front), over at most one
//! frame length.
//!
//! Nothing it is fed makes it panic: every index is checked, and the
//! buffer cannot overflow (a candidate is resolved the moment its last byte
//! arrives).
//!
//! # Examples
//!
//! ```
//! use firmware::hal::Detection;
//! use firmware::map::Class;
//! use robot_drivers::sensor::frame::{encode_frame, MAX_FRAME_LEN};
//! use robot_drivers::sensor::parser::FrameParser;
//!
//! let mut buf = [0u8; MAX_FRAME_LEN];
//! let n = encode_frame(1, &[Detection::by_class(0.1, Class::Blue)], &mut buf).unwrap();
//! let mut stream = vec![0x00, 0xA5, 0x13]; // garbage first
//! stream.extend_from_slice(&buf[..n]);
//!
//! let mut parser = FrameParser::new();
//! let mut frames = Vec::new();
//! // Split across two reads.
//! parser.feed(&stream[..5], |r| frames.push(r));
//! parser.feed(&stream[5..], |r| frames.push(r));
//! assert_eq!(frames.len(), 1);
//! assert_eq!(frames[0].as_ref().unwrap().seq, 1);
//! assert_eq!(parser.stats().garbage_bytes, 3);
//! ```

use super::frame::{
    crc_ok, decode_body, frame_len, valid_body_len, Frame, FrameError, MAX_FRAME_LEN,
    MIN_FRAME_LEN, SYNC,
};

/// What a parser has counted since it was created (all wrap around).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ParserStats {
    /// Frames decoded.
    pub frames: u32,
    /// Bytes skipped while looking for a sync pair.
    pub garbage_bytes: u32,
    /// Sync pairs followed by an invalid length byte.
    pub bad_length: u32,
    /// Candidates whose CRC failed.
    pub crc_errors: u32,
    /// Candidates whose CRC failed with another frame's start inside them.
    pub truncated: u32,
    /// Frames with a good CRC but invalid content (count, bearing).
    pub invalid: u32,
    /// Detections skipped for an unknown class.
    pub unknown_class: u32,
    /// Frames missing by the camera's sequence numbers (gaps in `seq`).
    pub missed: u32,
}

impl ParserStats {
    /// Rejected candidates of every kind.
    pub fn rejected(&self) -> u32 {
        self.bad_length
            .wrapping_add(self.crc_errors)
            .wrapping_add(self.truncated)
            .wrapping_add(self.invalid)
    }
}

/// What the front of the buffer is.
enum Front {
    /// A prefix of a possible frame: wait for more bytes.
    NeedMore,
    /// `n` bytes of garbage before the next possible sync byte.
    Garbage(usize),
    /// A rejected candidate: drop this many bytes and report the error.
    Reject(usize, FrameError),
    /// A candidate of this many bytes whose CRC is good.
    Complete(usize),
}

/// The streaming parser (see the module docs).
#[derive(Clone, Debug)]
pub struct FrameParser {
    buf: [u8; MAX_FRAME_LEN],
    len: usize,
    /// Where a good frame starts that every candidate before it was cut
    /// short by (0: none found).
    cut: usize,
    stats: ParserStats,
    last_seq: Option<u8>,
}

impl Default for FrameParser {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameParser {
    /// An empty parser.
    pub const fn new() -> Self {
        FrameParser {
            buf: [0; MAX_FRAME_LEN],
            len: 0,
            cut: 0,
            stats: ParserStats {
                frames: 0,
                garbage_bytes: 0,
                bad_length: 0,
                crc_errors: 0,
                truncated: 0,
                invalid: 0,
                unknown_class: 0,
                missed: 0,
            },
            last_seq: None,
        }
    }

    /// The counters.
    pub fn stats(&self) -> ParserStats {
        self.stats
    }

    /// Bytes held of a frame not yet complete.
    pub fn pending(&self) -> usize {
        self.len
    }

    /// Forgets the partial frame (e.g. after a UART overrun lost bytes).
    pub fn clear(&mut self) {
        self.len = 0;
        self.cut = 0;
    }

    /// Feeds bytes; calls `on` with every frame decoded and every candidate
    /// rejected among them, in order. Garbage is only counted.
    pub fn feed<F: FnMut(Result<Frame, FrameError>)>(&mut self, bytes: &[u8], mut on: F) {
        for &b in bytes {
            // Cannot overflow: after `resolve` the buffer holds a proper
            // prefix of a frame, shorter than MAX_FRAME_LEN.
            if let Some(slot) = self.buf.get_mut(self.len) {
                *slot = b;
                self.len += 1;
            } else {
                self.clear();
                continue;
            }
            self.resolve(&mut on);
        }
    }

    /// Resolves every complete frame, rejection and garbage run at the
    /// front of the buffer.
    fn resolve<F: FnMut(Result<Frame, FrameError>)>(&mut self, on: &mut F) {
        loop {
            match self.front() {
                Front::NeedMore => return,
                Front::Garbage(n) => {
                    self.stats.garbage_bytes = self.stats.garbage_bytes.wrapping_add(n as u32);
                    self.drop_front(n);
                }
                Front::Reject(n, e) => {
                    let s = &mut self.stats;
                    let counter = match e {
                        FrameError::Length(_) => &mut s.bad_length,
                        FrameError::Crc => &mut s.crc_errors,
                        FrameError::Truncated => &mut s.truncated,
                        _ => &mut s.invalid,
                    };
                    *counter = counter.wrapping_add(1);
                    self.drop_front(n);
                    on(Err(e));
                }
                Front::Complete(n) => {
                    let frame = match decode_body(&self.buf[..n]) {
                        Ok(frame) => frame,
                        Err(e) => {
                            // The CRC vouches for the bytes: drop the whole frame.
                            self.stats.invalid = self.stats.invalid.wrapping_add(1);
                            self.drop_front(n);
                            on(Err(e));
                            continue;
                        }
                    };
                    let s = &mut self.stats;
                    s.frames = s.frames.wrapping_add(1);
                    s.unknown_class = s.unknown_class.wrapping_add(u32::from(frame.unknown_class));
                    if let Some(last) = self.last_seq {
                        let gap = frame.seq.wrapping_sub(last).wrapping_sub(1);
                        s.missed = s.missed.wrapping_add(u32::from(gap));
                    }
                    self.last_seq = Some(frame.seq);
                    self.drop_front(n);
                    on(Ok(frame));
                }
            }
        }
    }

    fn front(&mut self) -> Front {
        let b = &self.buf[..self.len];
        let Some(&first) = b.first() else {
            return Front::NeedMore;
        };
        if first != SYNC[0] {
            let n = b.iter().position(|&x| x == SYNC[0]).unwrap_or(b.len());
            return Front::Garbage(n);
        }
        let Some(&second) = b.get(1) else {
            return Front::NeedMore;
        };
        if second != SYNC[1] {
            return Front::Garbage(1);
        }
        let Some(&len) = b.get(2) else {
            return Front::NeedMore;
        };
        if !valid_body_len(len) {
            return Front::Reject(1, FrameError::Length(len));
        }
        let total = frame_len(len);
        let Some(candidate) = b.get(..total) else {
            // Still incomplete: if a frame that starts inside it has just
            // been completed by the newest byte with a good CRC, this
            // candidate was cut short by it (its length byte was garbage,
            // or its tail was lost). Rejecting it now delivers that frame
            // the moment its last byte arrives instead of after the bytes
            // a garbage length byte claims, which may never come.
            if self.cut == 0 {
                self.cut = self.inner_frame_ending_now();
            }
            if self.cut > 0 {
                return Front::Reject(1, FrameError::Truncated);
            }
            return Front::NeedMore;
        };
        if !crc_ok(candidate) {
            // Another sync pair inside: this one was cut short by it.
            let inner = candidate
                .get(1..)
                .unwrap_or(&[])
                .windows(2)
                .any(|w| w == SYNC);
            let e = if inner {
                FrameError::Truncated
            } else {
                FrameError::Crc
            };
            return Front::Reject(1, e);
        }
        Front::Complete(total)
    }

    /// Where a candidate starting after the front (at a sync pair with a
    /// valid length byte) ends exactly at the newest byte with a good CRC;
    /// 0 if none does. Only candidates ending at the newest byte need
    /// checking: one that ended earlier was checked when its last byte
    /// arrived, and had it been good the front would have been cut then.
    fn inner_frame_ending_now(&self) -> usize {
        let b = &self.buf[..self.len];
        let mut p = 1;
        while let Some(rest) = b.get(p..) {
            if rest.len() < MIN_FRAME_LEN {
                return 0;
            }
            let Some(i) = rest.iter().position(|&x| x == SYNC[0]) else {
                return 0;
            };
            let at = p + i;
            p = at + 1;
            if let (Some(&second), Some(&len)) = (b.get(at + 1), b.get(at + 2)) {
                if second == SYNC[1]
                    && valid_body_len(len)
                    && at + frame_len(len) == b.len()
                    && b.get(at..).is_some_and(crc_ok)
                {
                    return at;
                }
            }
        }
        0
    }

    fn drop_front(&mut self, n: usize) {
        let n = n.min(self.len);
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
        self.cut = self.cut.saturating_sub(n);
    }
}
