//! The refinement's Gauss–Newton normal equations in integers
//! ([`Arith::normal_terms`](super::super::Arith::normal_terms) for
//! [`Fixed`](super::Fixed)): one bearing's information, gradient and
//! squared innovation from the pose and the target in the lanes' own
//! formats (I16F16 positions, binary-angle headings and bearings), in Q32
//! of the bearing's weight `w`, summed in `i64` and converted to `f32` once
//! an iteration (the refinement multiplies by `1/σ²` there). On the
//! Cortex-M0 a soft-float operation costs ~75 instructions, and a bearing's
//! ~28 of them (two divisions among them) and its `atan2` were ~3 900
//! instructions; these integers are about a quarter of that.
//!
//! With `d` the offset to the landmark (`r = |d|`, `u = d / r`) and `e` the
//! wrapped innovation, the bearing's Jacobian is `h = (u_y / r, −u_x / r,
//! −1)`, and the terms are
//!
//! | | term | bound (Q32, `w ≤ 1`) |
//! |---|---|---|
//! | `info[0], info[1], info[3]` | `w u_y² / r²`, `−w u_x u_y / r²`, `w u_x² / r²` | `2²² · 2³²` (`r ≥ 2⁻¹¹ m`) |
//! | `info[2], info[4]` | `−w u_y / r`, `w u_x / r` | `2¹¹ · 2³²` |
//! | `info[5]` | `w` | `2³²` |
//! | `g[0], g[1]` | `w e u_y / r`, `−w e u_x / r` | `π · 2¹¹ · 2³²` |
//! | `g[2]`, `sq` | `−w e`, `w e²` | `π · 2³²`, `π² · 2³²` |
//!
//! so the 3 · 64 targets a step can hold at most sum to under 2⁶² in an
//! `i64`: nothing can wrap. What is outside the ranges, the kernel refuses
//! and the `f32` code adds instead (`None`): a landmark within
//! [`NEAR_BITS`] of the pose in both axes (half a millimetre, where `1/r²`
//! would outgrow the sum; the `f32` code also skips one at the pose), a
//! weight outside `[0, 1]` or not finite, a pose or landmark the lanes
//! cannot hold. The map's extent is the lanes' ±[`RANGE_M`](super::RANGE_M)
//! (a difference under 2²⁹ bits).
//!
//! Precision: the bearing is a 22-step CORDIC on the offset normalised to
//! 27 bits (0.5 µrad, and the I16F16 position's 15 µm, 0.8 µrad at 20 m),
//! `r` its gain-corrected length (~2·10⁻⁷ relative), `1/r` by a table and
//! two Newton steps (2⁻³⁰), every product rounded down at 2⁻³⁰ or finer: a
//! term within about 10⁻⁶ relative of `f32`'s, plus 2⁻³² absolute (in
//! weight units; 2·10⁻⁷ m⁻² at the default 2° σ, against a prior
//! information of at least ~1 m⁻² for a track of σ under the
//! refinement's half metre).

use super::{top_bit, vectoring, Fixed, FINE_STEPS};
use crate::filter::Arith;
use crate::model::Pose;

// The shifts below are for Q32.
const _: () = assert!(super::super::NORMAL_FRAC == 32);

/// A landmark within `2^NEAR_BITS` I16F16 steps of the pose in both axes
/// (2⁻¹¹ m) is left to the `f32` code (see the module docs' bounds).
const NEAR_BITS: u32 = 5;

/// The bearing target in the lanes' formats: landmark (I16F16 bits),
/// bearing (binary angle) and weight (Q30); `ok` false where the lanes
/// cannot hold it (the `f32` code adds it).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FixedTarget {
    lx: i32,
    ly: i32,
    z: u32,
    w: u32,
    ok: bool,
}

/// The refinement's pose in the lanes' formats; `ok` as [`FixedTarget`]'s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FixedAt {
    x: i32,
    y: i32,
    t: u32,
    ok: bool,
}

/// `lx`, `ly`, `z`, `w` in the lanes' formats (see [`FixedTarget`]).
pub fn target(lx: f32, ly: f32, z: f32, w: f32) -> FixedTarget {
    let ok =
        Fixed::pos_fits(lx) && Fixed::pos_fits(ly) && z.is_finite() && (0.0..=1.0).contains(&w);
    if !ok {
        return FixedTarget::default();
    }
    FixedTarget {
        lx: q_bits(lx, 16),
        ly: q_bits(ly, 16),
        z: turn_bits(z),
        // `w ≤ 1`: at most 2³⁰.
        w: q_bits(w, 30) as u32,
        ok,
    }
}

/// The pose in the lanes' formats.
pub fn at(p: Pose) -> FixedAt {
    let ok = Fixed::pos_fits(p.x) && Fixed::pos_fits(p.y) && p.theta.is_finite();
    if !ok {
        return FixedAt::default();
    }
    FixedAt {
        x: q_bits(p.x, 16),
        y: q_bits(p.y, 16),
        t: turn_bits(p.theta),
        ok,
    }
}

/// `round(v · 2^frac)`, halves away from zero, from `v`'s bits: the
/// lanes' `pos_bits` (`roundf(v · 2¹⁶)`) without the soft float, for a
/// finite `v` with `|v| · 2^frac < 2³¹` (the callers' range checks); a
/// subnormal `v` gives 0.
fn q_bits(v: f32, frac: u32) -> i32 {
    let b = v.to_bits();
    let e = ((b >> 23) & 0xFF) as i32;
    if e == 0 {
        return 0;
    }
    let m = (b & 0x7F_FFFF) | 0x80_0000;
    // `v = ±m · 2^(e − 150)`.
    let s = e - 150 + frac as i32;
    let mag = if s >= 0 {
        m << s.min(7)
    } else if s >= -24 {
        (m + (1 << (-s - 1))) >> -s
    } else {
        0
    };
    if b >> 31 != 0 {
        -(mag as i32)
    } else {
        mag as i32
    }
}

/// `2³⁴ / 2π`, rounded (`turn_bits`: radians to binary-angle turns, Q2).
const TURNS_Q2: u64 = (17_179_869_184.0 / core::f64::consts::TAU + 0.5) as u64;

/// `v` radians as a binary angle (`round(v · 2³² / 2π)`, wrapped), from
/// `v`'s bits: one integer product where the lanes' `turns` takes a
/// soft-float wrap, product and `roundf`; within `turns`' own rounding of
/// its `f32` constant and product for `|v| ≤ π` (up to ~200 units at π;
/// this one is within a unit), and wrapping for any finite `v` (a subnormal gives 0).
fn turn_bits(v: f32) -> u32 {
    let b = v.to_bits();
    let e = ((b >> 23) & 0xFF) as i32;
    if e == 0 {
        return 0;
    }
    let m = u64::from((b & 0x7F_FFFF) | 0x80_0000);
    // `|v| · 2³² / 2π = m · TURNS_Q2 · 2^(e − 152)`, the product < 2⁵⁶.
    let p = m * TURNS_Q2;
    let s = e - 152;
    let mag = if s >= 32 {
        0
    } else if s >= 0 {
        // The bits past 2³² are whole turns.
        (p << s) as u32
    } else if s > -57 {
        ((p + (1 << (-s - 1))) >> -s) as u32
    } else {
        0
    };
    if b >> 31 != 0 {
        mag.wrapping_neg()
    } else {
        mag
    }
}

/// `a · b` for `|a|, |b| < 2³²` (and a product under 2⁶³), exactly, as
/// the M0 wants it: four 16-bit products by its `MULS` (32 × 32 → 32),
/// where an `i64` product is a call of `__aeabi_lmul`.
#[inline(always)]
fn mul(a: i64, b: i64) -> i64 {
    let neg = (a < 0) != (b < 0);
    let (x, y) = (a.unsigned_abs() as u32, b.unsigned_abs() as u32);
    let (x0, x1) = (x & 0xFFFF, x >> 16);
    let (y0, y1) = (y & 0xFFFF, y >> 16);
    let mid = u64::from(x0 * y1) + u64::from(x1 * y0);
    let p = ((u64::from(x1 * y1) << 32) + (mid << 16) + u64::from(x0 * y0)) as i64;
    if neg {
        -p
    } else {
        p
    }
}

/// `v · 2⁻³²` as an `f32` (truncated to 24 bits, 2⁻²⁴ relative: the
/// refinement's `f32` sums round alike), without `__aeabi_l2f`.
pub fn q32_f32(v: i64) -> f32 {
    if v == 0 {
        return 0.0;
    }
    let m = v.unsigned_abs();
    let hi = (m >> 32) as u32;
    // `m ∈ [2^(bits − 1), 2^bits)`, `bits ≤ 64`.
    let bits = if hi != 0 {
        32 + top_bit(hi)
    } else {
        top_bit(m as u32)
    };
    let mant = if bits > 24 {
        (m >> (bits - 24)) as u32
    } else {
        (m as u32) << (24 - bits)
    };
    // `2^(bits − 1 − 32)`: a biased exponent in 95..=158.
    let exp = bits + 127 - 33;
    f32::from_bits(u32::from(v < 0) << 31 | exp << 23 | (mant & 0x7F_FFFF))
}

/// The CORDIC gain of [`FINE_STEPS`] vectoring steps, `Π √(1 + 2⁻²ᵏ)`, in
/// Q31 (about 1.6468 · 2³¹, under 2³²), computed at compile time.
const GAIN_Q31: u32 = {
    let mut g = 1.0f64;
    let mut k = 0;
    while k < FINE_STEPS {
        let v = 1.0 + 1.0 / (1u64 << (2 * k)) as f64;
        // √ by Newton's iteration (compile time only).
        let mut r = v;
        let mut n = 0;
        while n < 40 {
            r = 0.5 * (r + v / r);
            n += 1;
        }
        g *= r;
        k += 1;
    }
    (g * 2_147_483_648.0 + 0.5) as u32
};

/// `2π` in Q28.
const TAU_Q28: i64 = (core::f64::consts::TAU * 268_435_456.0 + 0.5) as i64;

/// `2⁶³ / m` at the middle of each of 256 steps of `m ∈ [2³¹, 2³²)`.
static RECIP: [u32; 256] = {
    let mut t = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let m = 2_147_483_648.0 + (i as f64 + 0.5) * 8_388_608.0;
        t[i] = (9_223_372_036_854_775_808.0 / m) as u32;
        i += 1;
    }
    t
};

/// `2⁶³ / m` for `m ∈ [2³¹, 2³²)`, within a few units (a table and two
/// Newton steps: 2⁻⁹, 2⁻¹⁸, under 2⁻³² relative).
#[inline(always)]
fn recip(m: u32) -> u64 {
    let mut y = u64::from(RECIP[((m >> 23) & 0xFF) as usize]);
    for _ in 0..2 {
        // `m · y` is within 2⁻⁸ of 2⁶³: `e` under 2²³ in magnitude.
        let t = u64::from(m) * y;
        let e = ((1u64 << 63).wrapping_sub(t) as i64) >> 32;
        y = (y as i64 + ((y as i64 * e) >> 31)) as u64;
    }
    y
}

/// The offset from `p` to `t`'s landmark normalised (its larger side in
/// [2²⁶, 2²⁷): `(sh, nx, ny)`, `n = d · 2^sh`) and its CORDIC vectoring
/// (the direction `b` and the gain times `|n|`); none if either is out of
/// the lanes' range or the larger side is under `near` I16F16 steps.
#[inline(always)]
fn direction(p: &FixedAt, t: &FixedTarget, near: u32) -> Option<(i32, i32, i32, u32, i32)> {
    if !(p.ok && t.ok) {
        return None;
    }
    // Both within ±2²⁷ (±2 048 m): the differences within ±2²⁸.
    let (dx, dy) = (t.lx - p.x, t.ly - p.y);
    let m = dx.unsigned_abs().max(dy.unsigned_abs());
    if m < near.max(1) {
        return None;
    }
    // `top_bit(m) ∈ 1..=29`, so `sh ∈ −2..=26`, `|n| ∈ [2²⁶, 2²⁷·√2)`.
    let sh = 27 - top_bit(m) as i32;
    let (nx, ny) = if sh >= 0 {
        (dx << sh, dy << sh)
    } else {
        (dx >> -sh, dy >> -sh)
    };
    let (b, xr) = vectoring::<FINE_STEPS>(ny, nx);
    Some((sh, nx, ny, b, xr))
}

/// The wrapped innovation `z − (atan2(d) − θ)` of `t`'s bearing at `p`,
/// radians, by the same CORDIC as [`terms`] (0.5 µrad; the `f32` code's
/// `atan2`, `wrap` and subtractions are ~1 000 instructions on the M0):
/// the refinement's gate tests and match weights. None where the lanes
/// cannot hold either or the landmark is at the pose.
pub fn innovation(p: &FixedAt, t: &FixedTarget) -> Option<f32> {
    let (_, _, _, b, _) = direction(p, t, 1)?;
    let e_turns = t.z.wrapping_add(p.t).wrapping_sub(b) as i32;
    Some(e_turns as f32 * (core::f32::consts::PI / 2_147_483_648.0))
}

/// One bearing's terms of the normal equations at `p`, in Q32 of its
/// weight: `[info (upper triangle, 6), g (3), w e²]` (module docs); `None`
/// where the `f32` code is to add it.
pub fn terms(p: &FixedAt, t: &FixedTarget) -> Option<[i64; 10]> {
    let (sh, nx, ny, b, xr) = direction(p, t, 1 << NEAR_BITS)?;
    // The innovation `z − (b − θ)`, wrapped by the turns' wrap-around, in
    // radians Q29 (|e| ≤ π: under 2³¹).
    let e_turns = t.z.wrapping_add(p.t).wrapping_sub(b) as i32;
    let e = (mul(i64::from(e_turns), TAU_Q28) >> 31) as i32;
    // `P = 2⁵⁷ / |n| = 2⁵⁷ · gain / xr`, in (2²⁹·⁵, 2³¹]: `xr` normalised
    // to [2³¹, 2³²) (`xr < 2²⁹`, `tb ∈ 27..=29`).
    let xr = xr.max(1) as u32;
    let tb = top_bit(xr);
    let y = recip(xr << (32 - tb));
    // `2⁶³ / (xr · 2^(32 − tb)) · gain · 2³¹ >> (tb + 5)` = `2⁵⁷ gain / xr`.
    let pq = ((y * u64::from(GAIN_Q31)) >> (tb + 5)) as i64;
    // The unit vector, Q30.
    let ux = mul(i64::from(nx), pq) >> 27;
    let uy = mul(i64::from(ny), pq) >> 27;
    // `1/r = P · 2^(sh − 41)`, so `h_y = u_y / r = hy · 2^(sh − 40)`
    // (`hy`, `hx` under 2³⁰ in magnitude, at full precision; the weight,
    // which may be small, multiplies last).
    let hy = mul(uy, pq) >> 31;
    let hx = mul(ux, pq) >> 31;
    let (hxx, hxy, hyy) = (mul(hx, hx) >> 30, mul(hx, hy) >> 30, mul(hy, hy) >> 30);
    let e = i64::from(e);
    // `e h` (Q29 of `e_rad · hx`, under 2³² in magnitude) and `e²` (Q28,
    // under 2³²).
    let (ex, ey, e2) = (mul(e, hx) >> 29, mul(e, hy) >> 29, mul(e, e) >> 30);
    let w = i64::from(t.w);
    // `w / r² · u u` terms: `w · hyy · 2^(2 sh − 48)`; `w / r · u`:
    // `w · hy · 2^(sh − 38)` (Q32 weight units).
    let (s2, s1) = ((48 - 2 * sh) as u32, (38 - sh) as u32);
    Some([
        mul(w, hyy) >> s2,
        -(mul(w, hxy) >> s2),
        -(mul(w, hy) >> s1),
        mul(w, hxx) >> s2,
        mul(w, hx) >> s1,
        w << 2,
        mul(w, ey) >> s1,
        -(mul(w, ex) >> s1),
        -(mul(w, e) >> 27),
        mul(w, e2) >> 26,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    use rand_core::{Rng, SeedableRng};

    /// The terms in `f64` from the same integer inputs, Q32 of the weight.
    fn reference(p: &FixedAt, t: &FixedTarget) -> [f64; 10] {
        let (dx, dy) = (
            f64::from(t.lx - p.x) / 65_536.0,
            f64::from(t.ly - p.y) / 65_536.0,
        );
        let r2 = dx * dx + dy * dy;
        let (h0, h1) = (dy / r2, -dx / r2);
        let turn = |a: u32| f64::from(a as i32) * core::f64::consts::PI / 2_147_483_648.0;
        let b = dy.atan2(dx);
        let mut e = turn(t.z) + turn(p.t) - b;
        e = (e + core::f64::consts::PI).rem_euclid(core::f64::consts::TAU) - core::f64::consts::PI;
        let w = f64::from(t.w) / (1u32 << 30) as f64;
        let q = 4_294_967_296.0 * w;
        [
            q * h0 * h0,
            q * h0 * h1,
            -q * h0,
            q * h1 * h1,
            -q * h1,
            q,
            q * h0 * e,
            q * h1 * e,
            -q * e,
            q * e * e,
        ]
    }

    /// The terms against `f64` at random poses, landmarks and weights,
    /// from half a millimetre to the map's opposite corners: within 10⁻⁶
    /// of the largest term of their kind (information, gradient) plus a few
    /// units of Q32, and never past the bounds the sums rely on.
    #[test]
    fn the_integer_terms_are_the_bearings_to_a_millionth() {
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(17);
        let mut u = |a: f64| (f64::from(rng.next_u32()) / f64::from(u32::MAX) - 0.5) * 2.0 * a;
        let mut worst = [0.0f64; 2];
        for k in 0..200_000 {
            // Ranges from 2⁻¹⁰ m to the whole map, log-uniform.
            let scale = 2f64.powf(u(0.5) * 23.0 + 0.5);
            let px = u(2_000.0).clamp(-2_047.0, 2_047.0);
            let py = u(2_000.0).clamp(-2_047.0, 2_047.0);
            let (lx, ly) = if k % 4 == 0 {
                // Opposite corners and edges.
                (-px.signum() * 2_048.0, -py.signum() * u(2_048.0))
            } else {
                (
                    (px + u(scale)).clamp(-2_048.0, 2_048.0),
                    (py + u(scale)).clamp(-2_048.0, 2_048.0),
                )
            };
            let w = if k % 7 == 0 { 1.0 } else { u(0.5) + 0.5 };
            let p = at(Pose::new(px as f32, py as f32, u(3.2) as f32));
            let t = target(lx as f32, ly as f32, u(3.2) as f32, w as f32);
            let Some(got) = terms(&p, &t) else {
                let (dx, dy) = (t.lx - p.x, t.ly - p.y);
                assert!(dx.abs().max(dy.abs()) < 1 << NEAR_BITS, "{p:?} {t:?}");
                continue;
            };
            let want = reference(&p, &t);
            // The gradient and `w e²` also carry the CORDIC's 0.5 µrad:
            // `q |h| δe` and `2 q |e| δe`.
            let (q, e) = (want[5], want[8].abs() / want[5].max(1.0));
            let h = want[2].abs() + want[4].abs() + q;
            for (kind, range, de) in [(0usize, 0..6, 0.0), (1, 6..10, h * (1.0 + 2.0 * e))] {
                let big = want[range.clone()]
                    .iter()
                    .fold(0.0f64, |m, v| m.max(v.abs()));
                for i in range {
                    let err = (got[i] as f64 - want[i]).abs();
                    let tol = 1e-6 * big + 6e-7 * de + 16.0;
                    assert!(err <= tol, "{i}: {got:?} {want:?} {p:?} {t:?}");
                    worst[kind] = worst[kind].max(err / tol);
                }
            }
            // The bounds of the module docs (192 of them fit an i64).
            assert!(got.iter().all(|v| v.unsigned_abs() < 1 << 55), "{got:?}");
        }
        // How close to the tolerance the worst came (printed with
        // `--nocapture`).
        std::println!("worst error / tolerance: {worst:?}");
    }

    /// Half a millimetre or nearer in both axes, a weight outside `[0, 1]`,
    /// a pose or landmark the lanes cannot hold, a bearing not finite: the
    /// `f32` code adds it.
    #[test]
    fn what_the_integers_cannot_hold_goes_to_the_f32_code() {
        let p = at(Pose::new(1.0, 2.0, 0.3));
        assert!(terms(&p, &target(1.0 + 4e-4, 2.0 - 4e-4, 0.0, 1.0)).is_none());
        assert!(terms(&p, &target(1.0 + 6e-4, 2.0, 0.0, 1.0)).is_some());
        assert!(terms(&p, &target(1.0, 2.0, 0.0, 1.0)).is_none());
        for bad in [
            target(5.0, 2.0, 0.0, 1.5),
            target(5.0, 2.0, 0.0, -0.1),
            target(5.0, 2.0, 0.0, f32::NAN),
            target(5.0, 2.0, f32::INFINITY, 1.0),
            target(3_000.0, 2.0, 0.0, 1.0),
            target(f32::NAN, 2.0, 0.0, 1.0),
        ] {
            assert!(terms(&p, &bad).is_none(), "{bad:?}");
        }
        let t = target(5.0, 2.0, 0.0, 1.0);
        for bad in [
            Pose::new(f32::NAN, 0.0, 0.0),
            Pose::new(0.0, 2_049.0, 0.0),
            Pose::new(0.0, 0.0, f32::INFINITY),
        ] {
            assert!(terms(&at(bad), &t).is_none(), "{bad:?}");
        }
        // The extremes the lanes hold: opposite corners, full weight.
        let corner = at(Pose::new(-2_048.0, -2_048.0, 0.0));
        assert!(terms(&corner, &target(2_048.0, 2_048.0, 3.0, 1.0)).is_some());
    }

    /// The bit conversions are the lanes' own (`pos_bits`, `turns`): the
    /// same I16F16 bits, and the turns within `turns`' `f32` rounding for
    /// a wrapped angle (and wrapping for any other).
    #[test]
    fn the_bit_conversions_are_the_lanes() {
        use super::super::{pos_bits, turns};
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(23);
        for k in 0..200_000u32 {
            let r = f32::from_bits(rng.next_u32());
            let v = if k % 2 == 0 {
                (r.fract() * 2_048.0).clamp(-2_048.0, 2_048.0)
            } else {
                (rng.next_u32() as f32 / u32::MAX as f32 - 0.5) * 2e-3
            };
            if v.is_finite() {
                assert_eq!(q_bits(v, 16), pos_bits(v), "{v}");
            }
            let a = (rng.next_u32() as f32 / u32::MAX as f32 - 0.5) * 2.0 * core::f32::consts::PI;
            // `turns` rounds its `f32` constant and product to 24 bits:
            // up to ~200 units at π.
            let d = turn_bits(a).wrapping_sub(turns(a)) as i32;
            assert!(d.abs() <= 256, "{a}: {d}");
            // Off the circle: the same direction, to the rounding of
            // `turns`' `f32` wrap (an ulp of 40 rad, ~2 600 units).
            let big = a + 6.0 * core::f32::consts::TAU;
            let d = turn_bits(big).wrapping_sub(turns(big)) as i32;
            assert!(d.abs() <= 4_096 + 256, "{big}: {d}");
        }
        assert_eq!(q_bits(0.5, 30), 1 << 29);
        assert_eq!(q_bits(1.0, 30), 1 << 30);
        assert_eq!(q_bits(-1.5 / 65_536.0, 16), -2);
        assert_eq!(q_bits(1e-40, 16), 0);
        // `f32`'s π is 8.7·10⁻⁸ rad over π: 60 units.
        assert_eq!(turn_bits(core::f32::consts::PI), (1 << 31) + 60);
        assert_eq!(turn_bits(-0.5 * core::f32::consts::PI), (3 << 30) - 30);
        assert_eq!(turn_bits(3e38), turn_bits(3e38)); // finite, no panic
    }

    #[test]
    fn the_q32_conversion_is_the_f32_to_its_24_bits() {
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(29);
        for k in 0..100_000u32 {
            let v =
                (u64::from(rng.next_u32()) << 32 | u64::from(rng.next_u32())) as i64 >> (k % 63);
            let want = v as f64 / 4_294_967_296.0;
            let got = f64::from(q32_f32(v));
            assert!(
                (got - want).abs() <= want.abs() * 1.2e-7,
                "{v}: {got} {want}"
            );
        }
        assert_eq!(q32_f32(0), 0.0);
        assert_eq!(q32_f32(1 << 32), 1.0);
        assert_eq!(q32_f32(-3 << 31), -1.5);
        assert_eq!(q32_f32(i64::MIN + 1), -2_147_483_520.0);
        assert_eq!(q32_f32(1), 1.0 / 4_294_967_296.0);
    }

    #[test]
    fn the_reciprocal_is_within_a_few_units() {
        let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(3);
        for k in 0..100_000u32 {
            let m = if k < 2 {
                [1u32 << 31, u32::MAX][k as usize]
            } else {
                rng.next_u32() | 1 << 31
            };
            let want = 9_223_372_036_854_775_808.0 / f64::from(m);
            let got = recip(m) as f64;
            assert!((got - want).abs() <= 4.0, "{m}: {got} {want}");
        }
    }
}
