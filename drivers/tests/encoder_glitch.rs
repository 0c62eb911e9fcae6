//! The encoder input filter against motor noise: a model of one STM32
//! timer input stage (the `ICxF` sampled filter and the encoder-mode-3
//! counter, clock by clock) under the quadrature signals of a turning
//! wheel with PWM-synchronous spikes on one channel, read by the host
//! driver (`WheelCounter`) at the speed loop's 100 Hz.

use robot_drivers::encoder::filter::IcFilter;
use robot_drivers::encoder::{QuadratureCounter, WheelCounter};

const TIMER_HZ: u32 = 84_000_000;

/// One timer: the filters of TI1 and TI2 and the counter.
struct Timer {
    filter: IcFilter,
    clock: u64,
    raw: [bool; 2],
    out: [bool; 2],
    run: [u32; 2],
    count: u16,
}

impl Timer {
    fn new(filter: IcFilter) -> Self {
        Timer {
            filter,
            clock: 0,
            raw: [false; 2],
            out: [false; 2],
            run: [0; 2],
            count: 0,
        }
    }

    /// One timer clock with the input levels `a`, `b`.
    fn clock(&mut self, a: bool, b: bool) {
        self.raw = [a, b];
        let div = u64::from(self.filter.sample_divisor());
        if self.clock % div == 0 {
            for ch in 0..2 {
                if self.raw[ch] != self.out[ch] {
                    self.run[ch] += 1;
                    if self.run[ch] >= self.filter.samples() {
                        self.edge(ch, self.raw[ch]);
                        self.run[ch] = 0;
                    }
                } else {
                    self.run[ch] = 0;
                }
            }
        }
        self.clock += 1;
    }

    /// Encoder mode 3: each edge of one input counts up or down by the
    /// other's level (RM0368, "Counting direction versus encoder signals").
    fn edge(&mut self, ch: usize, rising: bool) {
        self.out[ch] = rising;
        let other = self.out[1 - ch];
        let up = if ch == 0 {
            rising != other
        } else {
            rising == other
        };
        self.count = if up {
            self.count.wrapping_add(1)
        } else {
            self.count.wrapping_sub(1)
        };
    }
}

impl QuadratureCounter for Timer {
    fn count(&mut self) -> u16 {
        self.count
    }
}

/// The wheel's A/B levels at tick position `p` (×4 Gray sequence).
fn levels(p: i64) -> (bool, bool) {
    match p.rem_euclid(4) {
        0 => (false, false),
        1 => (true, false),
        2 => (true, true),
        _ => (false, true),
    }
}

/// Runs `seconds` of a wheel at `ticks_per_s` with `glitch_clocks`-long
/// spikes on A at every 20 kHz PWM edge; returns, at each 100 Hz read, the
/// driver's count minus the true tick count.
fn run(filter: IcFilter, ticks_per_s: f64, glitch_clocks: u64, seconds: f64) -> Vec<i64> {
    let mut driver = WheelCounter::new(Timer::new(filter), false);
    let pwm_half = u64::from(TIMER_HZ / 40_000); // both edges of 20 kHz
    let read_every = u64::from(TIMER_HZ / 100);
    let clocks = (seconds * f64::from(TIMER_HZ)) as u64;
    let mut errors = Vec::new();
    for k in 0..clocks {
        let p = (k as f64 * ticks_per_s / f64::from(TIMER_HZ)).floor() as i64;
        let (mut a, b) = levels(p);
        if glitch_clocks > 0 && k % pwm_half < glitch_clocks {
            a = !a;
        }
        driver.counter_mut().clock(a, b);
        if k > 0 && k % read_every == 0 {
            let truth = p;
            errors.push(i64::from(driver.update()) - truth);
        }
    }
    errors
}

/// The NUCLEO robot at full speed: 0.6 m/s, 35 mm wheel, 1440 ticks.
const FULL_SPEED_TICKS: f64 = 0.6 / (2.0 * std::f64::consts::PI * 0.035) * 1440.0;

#[test]
fn without_the_filter_pwm_spikes_put_every_read_off_and_the_count_drifts() {
    // The speed loop (TIM5) and the PWM (TIM4) run off one clock, so the
    // reads lock to the PWM phase and land in a spike every time; and a
    // spike on A that straddles a real edge of B is counted as one edge up
    // and one down of the wrong sign: ticks are lost for good.
    let errors = run(IcFilter::NONE, FULL_SPEED_TICKS, 84, 0.05);
    assert!(errors.iter().all(|e| *e != 0), "{errors:?}");
    assert!(errors.last().is_some_and(|e| e.abs() > 4), "{errors:?}");
}

#[test]
fn the_chosen_filter_removes_spikes_and_keeps_every_tick() {
    let filter = IcFilter::longest_for(TIMER_HZ, FULL_SPEED_TICKS, 2.0);
    assert_eq!(filter, IcFilter::MAX);
    // Spikes shorter than 7 of its 8 samples (224 clocks, 2.7 µs) never
    // count; the filtered count lags by at most one tick (its 3 µs delay).
    for glitch in [0, 84, 220] {
        let errors = run(filter, FULL_SPEED_TICKS, glitch, 0.05);
        assert!(
            errors.iter().all(|e| (-1..=0).contains(e)),
            "{glitch}: {errors:?}"
        );
        assert_eq!(errors, run(filter, FULL_SPEED_TICKS, 0, 0.05));
    }
}

#[test]
fn a_filter_longer_than_the_pulses_loses_ticks() {
    // 400,000 ticks/s: a channel's level lasts 5 µs, the strongest filter
    // needs 3 µs of it; at 800,000 ticks/s (2.5 µs) pulses vanish.
    let fast = run(IcFilter::MAX, 800_000.0, 0, 0.002);
    assert!(fast.last().is_none_or(|e| e.abs() > 100), "{fast:?}");
    let errors = run(IcFilter::MAX, 800_000.0, 0, 0.02);
    assert!(errors.iter().any(|e| e.abs() > 100), "{errors:?}");
    // The choice for that rate is a shorter filter, and it counts exactly.
    let filter = IcFilter::longest_for(TIMER_HZ, 800_000.0, 2.0);
    assert!(filter.time_s(TIMER_HZ) <= 1.0 / 1.6e6);
    let errors = run(filter, 800_000.0, 0, 0.02);
    assert!(errors.iter().all(|e| e.abs() <= 1), "{errors:?}");
}
