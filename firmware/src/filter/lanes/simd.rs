//! The host's form of the per-particle loops (x86 and other SIMD targets):
//! masks instead of branches and fixed trip counts, so the compiler
//! vectorises them.

use super::{BLOCK, LANES};
use crate::filter::measurement::finite_only;
use crate::filter::moments::{moment_offsets, moment_weight, BlockParticles, MomentLanes};
use crate::math::kernel;
use crate::model::Pose;

/// Whether the known sweep takes own-class pairs in its slots (one instantiation a
/// pattern of pairs in a group of four): on the host, where a sweep costs its
/// loads and stores, keeping the groups whole pays for the code.
pub const PAIRED_SLOTS: bool = true;

/// The trip count of a sweep over `n ≤ BLOCK` particles: a full block's is
/// the constant [`BLOCK`], so the compiler vectorises it without a
/// remainder.
#[inline(always)]
pub fn sweep_len(n: usize) -> usize {
    if n == BLOCK {
        BLOCK
    } else {
        n.min(BLOCK)
    }
}

/// The scaled penalty `min(cross² / r², −floor)` ahead, `−floor` behind,
/// with a mask: branch-free. Behind, `r²` is masked to `+0`, so the
/// quotient is `+inf` (or NaN for `cross = 0`) and the minimum is `−floor`.
#[inline(always)]
pub fn scaled_penalty(ahead: bool, cross: f32, r2: f32, neg_floor: f32) -> f32 {
    kernel::min(cross * cross / kernel::keep_if(ahead, r2), neg_floor)
}

/// The weighing pass's updated log-weights `v = w + ll` for the
/// particles at `xs`, `ys` ([`finite_only`]'s `ll`, into `out` as bits)
/// and their largest: a loop, then the maximum in a pass of its own
/// (both vectorise).
#[inline(always)]
pub fn updated_log_weights(
    (xs, ys): (&[f32], &[f32]),
    lls: &[f32],
    ws: &[f32],
    out: &mut [u32],
    v: &mut [f32],
) -> f32 {
    let len = out.len().min(v.len()).min(BLOCK);
    let (xs, ys, lls, ws, out, v) = (
        &xs[..len],
        &ys[..len],
        &lls[..len],
        &ws[..len],
        &mut out[..len],
        &mut v[..len],
    );
    for k in 0..len {
        let ll = finite_only(xs[k], ys[k], lls[k]);
        out[k] = ll.to_bits();
        v[k] = ws[k] + ll;
    }
    super::max_of(v)
}

/// Particle `k`'s weight and offsets, masked (branch-free).
#[inline(always)]
fn terms(p: &BlockParticles, k: usize, vmax: f32, origin: Pose) -> (f32, f32, f32, f32) {
    let w = moment_weight(p, k, vmax);
    let (dx, dy, dt) = moment_offsets(p, k, w > 0.0, origin);
    (w, dx, dy, dt)
}

/// The moments' lane sums moment by moment: 13 short reductions, each a
/// few vector registers (what SSE2 runs best). Past the block's end it adds
/// zeros, which change no sum.
#[inline(always)]
pub fn moment_lanes(p: &BlockParticles, vmax: f32, origin: Pose) -> MomentLanes {
    let len = p.v.len().min(BLOCK);
    // The terms first (a vectorised loop), zero past the end up to a whole
    // number of lanes.
    let (mut w, mut dx, mut dy, mut dt) = (
        [0.0f32; BLOCK],
        [0.0f32; BLOCK],
        [0.0f32; BLOCK],
        [0.0f32; BLOCK],
    );
    for k in 0..len {
        (w[k], dx[k], dy[k], dt[k]) = terms(p, k, vmax, origin);
    }
    let n = len.next_multiple_of(LANES);
    let (mut wx, mut wy, mut wt) = ([0.0f32; BLOCK], [0.0f32; BLOCK], [0.0f32; BLOCK]);
    for k in 0..n {
        wx[k] = w[k] * dx[k];
        wy[k] = w[k] * dy[k];
        wt[k] = w[k] * dt[k];
    }
    let sum = |a: &[f32; BLOCK]| {
        let mut acc = [0.0f32; LANES];
        for ch in a[..n].chunks_exact(LANES) {
            for l in 0..LANES {
                acc[l] += ch[l];
            }
        }
        acc
    };
    let dot = |a: &[f32; BLOCK], b: &[f32; BLOCK]| {
        let mut acc = [0.0f32; LANES];
        for (ca, cb) in a[..n].chunks_exact(LANES).zip(b[..n].chunks_exact(LANES)) {
            for l in 0..LANES {
                acc[l] += ca[l] * cb[l];
            }
        }
        acc
    };
    [
        sum(&w),
        dot(&w, &w),
        sum(&wx),
        sum(&wy),
        sum(&wt),
        dot(&wx, &dx),
        dot(&wx, &dy),
        dot(&wx, &dt),
        dot(&wy, &dy),
        dot(&wy, &dt),
        dot(&wt, &dt),
        dot(&w, p.c),
        dot(&w, p.s),
    ]
}

/// `(Σw, Σw²)` over the non-negative weights `weight(xᵢ, yᵢ)` of the
/// pairs of `xs` and `ys`: weight `i` goes to lane `i mod LANES`, the
/// lanes are added in order. A block's weights first, into an array (a
/// loop the compiler vectorises with `exp_neg`'s select kept a select),
/// zero past the end up to a whole number of lanes (a zero changes no sum
/// of non-negative terms), then their lane sums, `Σw` and `Σw²` each in
/// a loop of its own.
#[inline(always)]
pub fn lane_sums2_zip<X: Copy, Y: Copy>(
    xs: &[X],
    ys: &[Y],
    weight: impl Fn(X, Y) -> f32,
) -> (f32, f32) {
    let (mut a, mut b) = ([0.0f32; LANES], [0.0f32; LANES]);
    let n = xs.len().min(ys.len());
    let mut w = [0.0f32; BLOCK];
    for (xb, yb) in xs[..n].chunks(BLOCK).zip(ys[..n].chunks(BLOCK)) {
        let len = sweep_len(xb.len());
        let (xb, yb) = (&xb[..len], &yb[..len]);
        for k in 0..len {
            w[k] = weight(xb[k], yb[k]);
        }
        let m = len.next_multiple_of(LANES);
        w[len..m].fill(0.0);
        // Two reductions of their own (one packed add, or a multiply and
        // an add, per chunk): interleaved, the compiler packs `a` and `b`
        // together and shuffles.
        for c in w[..m].chunks_exact(LANES) {
            for l in 0..LANES {
                a[l] += c[l];
            }
        }
        for c in w[..m].chunks_exact(LANES) {
            for l in 0..LANES {
                b[l] += c[l] * c[l];
            }
        }
    }
    (a.iter().sum(), b.iter().sum())
}
