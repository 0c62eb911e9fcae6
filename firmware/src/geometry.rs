//! Plane geometry of a bearing-only robot, in one place for everyone who
//! needs it: the simulated world (which makes the bearings), the
//! Cramér–Rao bound (which measures what they can tell), the benchmark
//! scenario and the filter (which reads them).
//!
//! Angles are radians, counter-clockwise from the x axis. **Wrapping**
//! ([`wrap`]) puts an angle into the closed interval `[-π, π]`: an angle
//! already inside is returned unchanged (so `π` stays `π` and `-π` stays
//! `-π`), one outside by whole turns, exactly (for `|a| ≤ 3π` by one
//! subtraction of `2π`, which is exact there; beyond, by IEEE `remainder`,
//! also exact; an odd multiple of π lands on the sign `remainder` gives).
//! A **bearing** ([`bearing`]) is the direction to a point relative to a
//! heading, wrapped. A point is **in view** ([`in_view`]) of a sensor of
//! half-angle `h` when its bearing's magnitude is at most `h`.
//!
//! Each function is generic over [`Real`], so the world and the bound (in
//! `f64`) and the core (in `f32`) run the same definition. Every function
//! of `Real` is `libm`'s (`f32` through [`crate::math`]), so neither
//! depends on the host's C library: a seed fixes a run on every host.
//!
//! # Examples
//!
//! ```
//! use firmware::geometry::{bearing, in_view, wrap};
//! use core::f64::consts::PI;
//!
//! assert_eq!(wrap(PI), PI);
//! assert_eq!(wrap(-PI), -PI);
//! assert_eq!(wrap(1.5 * PI), -0.5 * PI);
//! // A robot at the origin facing +y sees (1, 1) 45° to its right.
//! let b = bearing([0.0, 0.0, 0.5 * PI], [1.0, 1.0]);
//! assert!((b + 0.25 * PI).abs() < 1e-12);
//! assert!(in_view(b, 0.25 * PI + 1e-9) && !in_view(b, 0.2 * PI));
//! ```

use crate::math;
use core::ops::{Add, Mul, Neg, Sub};

/// The floating-point types the geometry runs on (`f32` in the core, `f64`
/// in the host's world and bound), with `libm`'s functions.
pub trait Real:
    Copy
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Neg<Output = Self>
{
    /// π.
    const PI: Self;
    /// 2π.
    const TAU: Self;
    /// 3π.
    const THREE_PI: Self;
    /// Four-quadrant arctangent of `y / x`, in `[-π, π]`.
    fn atan2(y: Self, x: Self) -> Self;
    /// The absolute value.
    fn abs(self) -> Self;
    /// IEEE remainder of `self / d` (exact).
    fn remainder(self, d: Self) -> Self;
}

impl Real for f32 {
    const PI: f32 = core::f32::consts::PI;
    const TAU: f32 = core::f32::consts::TAU;
    const THREE_PI: f32 = 3.0 * core::f32::consts::PI;
    /// [`math::atan2`]: `libm`'s, or `micromath`'s behind that feature.
    #[inline]
    fn atan2(y: f32, x: f32) -> f32 {
        math::atan2(y, x)
    }
    #[inline]
    fn abs(self) -> f32 {
        math::abs(self)
    }
    #[inline]
    fn remainder(self, d: f32) -> f32 {
        libm::remainderf(self, d)
    }
}

impl Real for f64 {
    const PI: f64 = core::f64::consts::PI;
    const TAU: f64 = core::f64::consts::TAU;
    const THREE_PI: f64 = 3.0 * core::f64::consts::PI;
    #[inline]
    fn atan2(y: f64, x: f64) -> f64 {
        libm::atan2(y, x)
    }
    #[inline]
    fn abs(self) -> f64 {
        libm::fabs(self)
    }
    #[inline]
    fn remainder(self, d: f64) -> f64 {
        libm::remainder(self, d)
    }
}

/// `a` wrapped to `[-π, π]` (see the module docs for the convention).
#[inline]
pub fn wrap<T: Real>(a: T) -> T {
    if a >= -T::PI && a <= T::PI {
        a
    } else if a > T::PI && a <= T::THREE_PI {
        // (π, 3π]: one turn down.
        a - T::TAU
    } else if a >= -T::THREE_PI && a < -T::PI {
        a + T::TAU
    } else {
        a.remainder(T::TAU)
    }
}

/// The bearing of `point` `[x, y]` seen from `pose` `[x, y, θ]`: the
/// direction to it relative to the heading, wrapped to `[-π, π]`.
#[inline]
pub fn bearing<T: Real>(pose: [T; 3], point: [T; 2]) -> T {
    let [x, y, heading] = pose;
    wrap(T::atan2(point[1] - y, point[0] - x) - heading)
}

/// Whether a point at `bearing` is in view of a sensor of half-angle
/// `half`: `|bearing| ≤ half` (every bearing for `half ≥ π`).
#[inline]
pub fn in_view<T: Real>(bearing: T, half: T) -> bool {
    bearing.abs() <= half
}

/// A field of view of half-angle `half` (radians, in `(0, π]`), with the
/// filter's fast form of [`in_view`]: for a direction given by its
/// component `along` the heading and its squared length `r2`,
/// `cos(bearing) ≥ cos(half)` without an `atan2` or a square root.
///
/// The two forms agree except where rounding puts a direction within a few
/// ulps of the edge on different sides (the tests hold them equal away
/// from it); the filter uses the fast one for every particle and landmark,
/// the world and the bound the general one.
///
/// ```
/// use firmware::geometry::FieldOfView;
/// let fov = FieldOfView::new(0.5); // ±0.5 rad
/// let b: f32 = 0.4;
/// assert!(fov.contains(b) && fov.contains_direction(2.0 * b.cos(), 4.0));
/// assert!(!fov.contains(0.6) && !fov.contains_direction(2.0 * 0.6f32.cos(), 4.0));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldOfView {
    half: f32,
    all_round: bool,
    cos_half: f32,
}

impl FieldOfView {
    /// The field of view of half-angle `half` (all round from `π` on).
    pub fn new(half: f32) -> Self {
        let all_round = half >= math::PI;
        FieldOfView {
            half,
            all_round,
            // All round, the cosine is never read ([`Self::contains_direction`]
            // answers first): `cos π`, without libm's `cos` (~1,250
            // instructions on the Cortex-M4F, once an update).
            cos_half: if all_round { -1.0 } else { math::cos(half) },
        }
    }

    /// Whether the view is all round (every direction is in view).
    #[inline]
    pub fn is_all_round(&self) -> bool {
        self.all_round
    }

    /// The half-angle, radians.
    #[inline]
    pub fn half(&self) -> f32 {
        self.half
    }

    /// Whether a bearing is in view ([`in_view`]).
    #[inline]
    pub fn contains(&self, bearing: f32) -> bool {
        in_view(bearing, self.half)
    }

    /// Whether a direction is in view, from its component `along` the
    /// heading and its squared length `r2` (see the type's docs).
    #[inline(always)]
    pub fn contains_direction(&self, along: f32, r2: f32) -> bool {
        let c = self.cos_half;
        let sq = along * along;
        self.all_round
            || if c >= 0.0 {
                along >= 0.0 && sq >= c * c * r2
            } else {
                along >= 0.0 || sq <= c * c * r2
            }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The world's wrap before this module (host-sim `world.rs`).
    fn fmod_wrap(a: f64) -> f64 {
        let mut a = a % (2.0 * core::f64::consts::PI);
        if a > core::f64::consts::PI {
            a -= 2.0 * core::f64::consts::PI;
        } else if a < -core::f64::consts::PI {
            a += 2.0 * core::f64::consts::PI;
        }
        a
    }

    #[test]
    fn wrap_keeps_both_ends_and_moves_by_whole_turns() {
        use core::f64::consts::PI;
        assert_eq!(wrap(PI), PI);
        assert_eq!(wrap(-PI), -PI);
        assert_eq!(wrap(core::f32::consts::PI), core::f32::consts::PI);
        assert_eq!(wrap(-core::f32::consts::PI), -core::f32::consts::PI);
        assert_eq!(wrap(0.25), 0.25);
        assert_eq!(wrap(2.0 * PI), 0.0);
        assert_eq!(wrap(-2.5 * PI), -2.5 * PI + 2.0 * PI);
        assert!((wrap(101.0 * PI + 0.5) - (PI + 0.5 - 2.0 * PI)).abs() < 1e-12);
    }

    #[test]
    fn wrap_matches_the_worlds_former_fmod_wrap_bit_for_bit() {
        // Within three half-turns of zero both are exact and equal; beyond
        // they differ only on exact odd multiples of π (which sign).
        let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
        for i in 0..200_000 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let scale = if i % 2 == 0 { 3.0 } else { 200.0 };
            let a = ((s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * scale * 3.2;
            assert_eq!(wrap(a).to_bits(), fmod_wrap(a).to_bits(), "{a}");
        }
    }

    #[test]
    fn the_fast_view_test_agrees_with_the_general_one() {
        for half in [0.1f32, 0.5, 1.0, 1.5, 1.6, 2.0, 3.0, math::PI] {
            let fov = FieldOfView::new(half);
            for i in 0..=3600 {
                let b = -math::PI + math::TAU * i as f32 / 3600.0;
                if (math::abs(b) - half).abs() < 1e-4 {
                    continue; // within rounding of the edge
                }
                for r in [0.5f32, 3.0, 40.0] {
                    let (s, c) = (math::sin(b), math::cos(b));
                    let (along, r2) = (r * c, (r * c) * (r * c) + (r * s) * (r * s));
                    assert_eq!(
                        fov.contains_direction(along, r2),
                        fov.contains(b),
                        "half {half}, bearing {b}, r {r}"
                    );
                }
            }
        }
    }

    #[test]
    fn bearing_is_relative_to_the_heading_and_wrapped() {
        let b = bearing([1.0f32, 1.0, 3.0], [0.0, 1.0]); // behind-left: π − 3
        assert!((b - (core::f32::consts::PI - 3.0)).abs() < 1e-6);
        let b = bearing([0.0f64, 0.0, -3.0], [-1.0, 0.1]);
        assert!((-core::f64::consts::PI..=core::f64::consts::PI).contains(&b));
    }
}
