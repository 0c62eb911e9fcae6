//! The Cortex-M's form of the per-particle loops (a scalar FPU with 32
//! registers and no float select): branches where the host masks, and the
//! moments summed lane by lane with their sums in registers.

use super::{BLOCK, LANES, MOMENTS};
use crate::filter::measurement::finite_only;
use crate::filter::moments::{moment_offsets, moment_weight, BlockParticles, MomentLanes};
use crate::math::kernel;
use crate::model::Pose;

/// Whether the known sweep takes own-class pairs in its slots: not on the
/// Cortex-M, where the instantiations would cost flash for little (a
/// scalar loop gains less from whole groups); a pair there is the class
/// path's own two-candidate sweep, the same bits.
// (The host's tests compile this form for its loops, not for this switch:
// the QEMU golden traces hold the Cortex-M's pairs to the host's.)
#[cfg_attr(test, allow(dead_code))]
pub const PAIRED_SLOTS: bool = false;

/// The trip count of a sweep over `n ≤ BLOCK` particles (a scalar FPU
/// gains nothing from a constant-trip copy of the loop).
#[inline(always)]
pub fn sweep_len(n: usize) -> usize {
    n.min(BLOCK)
}

/// The scaled penalty `min(cross² / r², −floor)` ahead, `−floor` behind, by
/// a branch: a tracking cloud sees its landmarks ahead, so it is well
/// predicted, and behind skips the division.
#[inline(always)]
pub fn scaled_penalty(ahead: bool, cross: f32, r2: f32, neg_floor: f32) -> f32 {
    if ahead {
        kernel::min(cross * cross / r2, neg_floor)
    } else {
        neg_floor
    }
}

/// The weighing pass's updated log-weights `v = w + ll` for the
/// particles at `xs`, `ys` ([`finite_only`]'s `ll`, into `out` as bits)
/// and their largest, in one loop: the maximum's compares ride along the
/// loop that computes `v` (a scalar FPU gains nothing from a pass of its
/// own, and its loads go). Four particles a trip, one to a lane, as
/// [`super::max_of`] takes them: the same bits.
#[inline(always)]
pub fn updated_log_weights(
    (xs, ys): (&[f32], &[f32]),
    lls: &[f32],
    ws: &[f32],
    out: &mut [u32],
    v: &mut [f32],
) -> f32 {
    let one = |x: &f32, y: &f32, ll: &f32, w: &f32, o: &mut u32, v: &mut f32| {
        let ll = finite_only(*x, *y, *ll);
        *o = ll.to_bits();
        *v = *w + ll;
        *v
    };
    let mut m = [f32::NEG_INFINITY; LANES];
    let (mut xc, mut yc) = (xs.chunks_exact(LANES), ys.chunks_exact(LANES));
    let (mut lc, mut wc) = (lls.chunks_exact(LANES), ws.chunks_exact(LANES));
    let (mut oc, mut vc) = (out.chunks_exact_mut(LANES), v.chunks_exact_mut(LANES));
    for (((((x, y), ll), w), o), v) in (&mut xc)
        .zip(&mut yc)
        .zip(&mut lc)
        .zip(&mut wc)
        .zip(&mut oc)
        .zip(&mut vc)
    {
        for l in 0..LANES {
            m[l] = kernel::max(one(&x[l], &y[l], &ll[l], &w[l], &mut o[l], &mut v[l]), m[l]);
        }
    }
    let tail = xc
        .remainder()
        .iter()
        .zip(yc.remainder())
        .zip(lc.remainder());
    let tail = tail
        .zip(wc.remainder())
        .zip(oc.into_remainder())
        .zip(vc.into_remainder());
    for (l, (((((x, y), ll), w), o), v)) in tail.enumerate() {
        m[l] = kernel::max(one(x, y, ll, w, o, v), m[l]);
    }
    kernel::max(kernel::max(m[0], m[1]), kernel::max(m[2], m[3]))
}

/// Particle `k`'s weight and offsets, one branch for all three offsets
/// (weightless particles are rare).
#[inline(always)]
fn terms(p: &BlockParticles, k: usize, vmax: f32, origin: Pose) -> (f32, f32, f32, f32) {
    let w = moment_weight(p, k, vmax);
    let live = w > 0.0;
    if !live {
        return (w, 0.0, 0.0, 0.0);
    }
    let (dx, dy, dt) = moment_offsets(p, k, live, origin);
    (w, dx, dy, dt)
}

/// The moments' lane sums lane by lane: one pass a lane with the 13 sums in
/// registers (what a scalar FPU with 32 registers runs best).
#[inline(always)]
pub fn moment_lanes(p: &BlockParticles, vmax: f32, origin: Pose) -> MomentLanes {
    let len = p.v.len();
    let mut out = [[0.0f32; LANES]; MOMENTS];
    for l in 0..LANES {
        let mut a = [0.0f32; MOMENTS];
        let mut k = l;
        while k < len {
            let (w, dx, dy, dt) = terms(p, k, vmax, origin);
            let (wx, wy, wt) = (w * dx, w * dy, w * dt);
            a[0] += w;
            a[1] += w * w;
            a[2] += wx;
            a[3] += wy;
            a[4] += wt;
            a[5] += wx * dx;
            a[6] += wx * dy;
            a[7] += wx * dt;
            a[8] += wy * dy;
            a[9] += wy * dt;
            a[10] += wt * dt;
            a[11] += w * p.c[k];
            a[12] += w * p.s[k];
            k += LANES;
        }
        for (o, v) in out.iter_mut().zip(a) {
            o[l] = v;
        }
    }
    out
}

/// `(Σw, Σw²)` over the non-negative weights `weight(xᵢ, yᵢ)` of the
/// pairs of `xs` and `ys`: weight `i` goes to lane `i mod LANES`, the
/// lanes are added in order. In one loop, four weights a trip with the
/// eight sums in registers (a scalar FPU gains nothing from a pass of its
/// own), then the remainder.
#[inline(always)]
pub fn lane_sums2_zip<X: Copy, Y: Copy>(
    xs: &[X],
    ys: &[Y],
    weight: impl Fn(X, Y) -> f32,
) -> (f32, f32) {
    let (mut a, mut b) = ([0.0f32; LANES], [0.0f32; LANES]);
    let n = xs.len().min(ys.len());
    let (xc, yc) = (xs[..n].chunks_exact(LANES), ys[..n].chunks_exact(LANES));
    let (xt, yt) = (xc.remainder(), yc.remainder());
    for (x, y) in xc.zip(yc) {
        for l in 0..LANES {
            let w = weight(x[l], y[l]);
            a[l] += w;
            b[l] += w * w;
        }
    }
    for (l, (x, y)) in xt.iter().zip(yt).enumerate() {
        let w = weight(*x, *y);
        a[l] += w;
        b[l] += w * w;
    }
    (a.iter().sum(), b.iter().sum())
}
