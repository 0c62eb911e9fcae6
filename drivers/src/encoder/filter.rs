//! The timer's digital input filter for encoder signals (STM32 `TIMx_CCMR1`
//! `IC1F`/`IC2F`), and how to choose it.
//!
//! Each timer input passes through a filter that samples it at `f_SAMPLING`
//! and accepts a new level only after `N` equal samples in a row, so a
//! spike shorter than `(N − 1) / f_SAMPLING` never reaches the encoder
//! counter, and every real edge is delayed by about `N / f_SAMPLING`. Motor leads next to
//! encoder wires, and the PWM's 20 kHz switching edges, put sub-microsecond
//! spikes on the lines; a counter without a filter counts them: up and
//! back down, so a read in between is off by a tick (and the 100 Hz speed
//! loop, locked to the PWM's phase by the common clock, can read inside a
//! spike every time), and a spike on one channel that straddles a real
//! edge of the other counts with the wrong sign, so ticks are lost for
//! good (`tests/encoder_glitch.rs` shows both).
//!
//! The filter must stay shorter than the shortest real pulse: in ×4
//! quadrature one channel's level lasts two tick intervals, and an encoder
//! whose phases are not exactly 90° apart shortens that towards one.
//! [`IcFilter::longest_for`] picks the strongest filter whose time is at
//! most `1 / (margin · max_tick_rate)`.
//!
//! The sixteen codes (RM0368 §13.4.7, `TIMx_CCMR1`, with `CKD = 0` so
//! `f_DTS = f_CK_INT`):
//!
//! | code | f_SAMPLING | N | | code | f_SAMPLING | N |
//! |---|---|---|---|---|---|---|
//! | 0 | f_DTS (no filter) | 1 | | 8 | f_DTS/8 | 6 |
//! | 1 | f_CK_INT | 2 | | 9 | f_DTS/8 | 8 |
//! | 2 | f_CK_INT | 4 | | 10 | f_DTS/16 | 5 |
//! | 3 | f_CK_INT | 8 | | 11 | f_DTS/16 | 6 |
//! | 4 | f_DTS/2 | 6 | | 12 | f_DTS/16 | 8 |
//! | 5 | f_DTS/2 | 8 | | 13 | f_DTS/32 | 5 |
//! | 6 | f_DTS/4 | 6 | | 14 | f_DTS/32 | 6 |
//! | 7 | f_DTS/4 | 8 | | 15 | f_DTS/32 | 8 |
//!
//! # Examples
//!
//! ```
//! use robot_drivers::encoder::filter::IcFilter;
//!
//! // An 84 MHz timer and the NUCLEO robot's 3,930 ticks/s at full speed:
//! // even the strongest filter (3.0 µs) is 85 times shorter than a tick.
//! let f = IcFilter::longest_for(84_000_000, 3_930.0, 2.0);
//! assert_eq!(f.code(), 15);
//! assert!((f.time_s(84_000_000) - 8.0 * 32.0 / 84e6).abs() < 1e-12);
//! ```

/// An `ICxF` filter code, `0..=15`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct IcFilter(u8);

/// `(divisor of f_CK_INT, N)` per code.
const TABLE: [(u32, u32); 16] = [
    (1, 1),
    (1, 2),
    (1, 4),
    (1, 8),
    (2, 6),
    (2, 8),
    (4, 6),
    (4, 8),
    (8, 6),
    (8, 8),
    (16, 5),
    (16, 6),
    (16, 8),
    (32, 5),
    (32, 6),
    (32, 8),
];

impl IcFilter {
    /// No filter.
    pub const NONE: IcFilter = IcFilter(0);
    /// The strongest filter.
    pub const MAX: IcFilter = IcFilter(15);

    /// The filter of a code (the low four bits).
    pub const fn from_code(code: u8) -> Self {
        IcFilter(code & 0x0f)
    }

    /// The 4-bit code for `ICxF`.
    pub const fn code(self) -> u8 {
        self.0
    }

    /// How many timer clocks apart the filter samples.
    pub const fn sample_divisor(self) -> u32 {
        TABLE[self.0 as usize].0
    }

    /// Equal samples needed to accept a level.
    pub const fn samples(self) -> u32 {
        TABLE[self.0 as usize].1
    }

    /// Timer clocks a level must hold to pass (and the delay of an edge).
    pub const fn clocks(self) -> u32 {
        self.sample_divisor() * self.samples()
    }

    /// Seconds a level must hold to pass, at a timer clock of `timer_hz`.
    pub fn time_s(self, timer_hz: u32) -> f64 {
        f64::from(self.clocks()) / f64::from(timer_hz.max(1))
    }

    /// The strongest filter (longest time, then the higher code) whose time
    /// is at most `1 / (margin · max_tick_rate_hz)`; [`Self::NONE`] if none
    /// fits.
    pub fn longest_for(timer_hz: u32, max_tick_rate_hz: f64, margin: f64) -> Self {
        let limit = 1.0 / (margin.max(1.0) * max_tick_rate_hz.max(f64::MIN_POSITIVE));
        let mut best = IcFilter::NONE;
        for code in 0..16u8 {
            let f = IcFilter(code);
            if f.time_s(timer_hz) <= limit && f.clocks() >= best.clocks() {
                best = f;
            }
        }
        best
    }
}
