//! Pruning of the colour-only association: for the whole cloud once a
//! pass ([`CloudCands`]), or per block of particles when the cloud is not
//! prunable, the landmarks that cannot change a class detection's term
//! are skipped, and the result is the same, bit for bit, as the
//! exhaustive pass.
//!
//! A detection with a class and no id scores, per particle `k`,
//! `max(b_k, floor)` with `b_k` the best `class_ll − inv2var · g` over the
//! landmarks in view (`worst = −2 · inv2var` when none is). The invariant
//! the pruning relies on — **a landmark whose term is ≤ `floor` for every
//! particle of the block (or that no particle of the block sees) changes
//! nothing** — holds because:
//!
//! - a term of `-inf` (not in view) never wins a `max`;
//! - a finite term `≤ floor` either loses to a better one, or the best is
//!   `≤ floor` anyway and `max(·, floor)` gives `floor` — also when, without
//!   it, no landmark is left in view, *provided* `worst ≤ floor`
//!   ([`Levels::new`] turns the bound off otherwise).
//!
//! A change to the class term must keep that invariant (or change the
//! bound with it): the bound is "the term of landmark `j` is `≤ floor` for
//! every particle of the block", derived from a lower bound on the
//! innovation angle.
//!
//! The bound ([`BlockBound`]): the block's positions lie in a disk (centre
//! `c`, radius `ρ`, from their bounding box), its headings in `tc ± ht`.
//! For a landmark at distance `D > ρ` from `c`, the direction from any
//! particle to it is within `asin(ρ / D)` of the direction from `c`, and
//! each particle's measured direction is within `ht` of the centre's, so
//! the innovation is at least the centre's angle less `T = asin(ρ/D) + ht`
//! (plus a safety margin, [`MARGIN_RAD`], far above f32 rounding). When
//! that is past the angle `e_min` at which the term reaches the floor
//! (`sin² e_min = (class_ll − floor) / inv2var`), the landmark is skipped;
//! likewise when its direction is past the field of view by `T` for the
//! whole block. A spread-out block (global start) prunes nothing and the
//! exhaustive loop runs. The tests hold pruned and exhaustive passes equal
//! bit for bit on tight, spread and degenerate blocks.
//!
//! # Examples
//!
//! The bound works on cosines: a landmark is kept for a detection when
//! the cosine of the angle between the block centre's measured direction
//! and the landmark's direction is at least its threshold.
//!
//! ```text
//! keep(j) ⇔ m · d̂_j ≥ cos(e_min + asin(ρ/D_j) + ht + margin)
//! ```

use super::lanes::BLOCK;
use super::measurement::rotate;
use crate::geometry::wrap;
use crate::hal::MAX_DETECTIONS;
use crate::map::{Class, Map};
use crate::math::{self, kernel, PI, TAU};
use heapless::Vec;

/// Safety margin of the angular bound, radians (0.057°): f32 rounding of
/// the per-particle terms (positions, the heading's `sin_cos`, the
/// detection's rotation) moves an innovation angle by well under 1e-3 rad
/// where the bound can prune (the landmark at least `1e-3 · |coordinates|`
/// from the block); the term reaches the floor at about 8°.
pub(super) const MARGIN_RAD: f32 = 1e-3;

/// Largest heading half-spread plus margin a block may have to prune
/// (π/4): with `asin(ρ/D) ≤ π/4` and `e_min ≤ π/2` the angles stay below
/// π, where the cosine test is monotonic.
const MAX_SPREAD_RAD: f32 = core::f32::consts::FRAC_PI_4;
/// Largest `ρ / D` of a prunable landmark (sin π/4).
const MAX_RATIO: f32 = core::f32::consts::FRAC_1_SQRT_2;

/// How one class-match level (the detection's own class, or another
/// class under confusion) is pruned.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Level {
    /// Never pruned by the innovation (the field of view still prunes).
    Keep,
    /// Always at or below the floor: `class_ll ≤ floor`.
    Below,
    /// Pruned past the angle `e_min`: its `(cos, sin)`.
    Past(f32, f32),
}

/// The pruning settings of one likelihood pass, prepared once an update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Levels {
    /// A landmark of the detection's own class (`class_ll = 0`).
    pub(super) same: Level,
    /// A landmark of another class (`class_ll = other_class_ll`).
    pub(super) other: Level,
    /// `(cos, sin)` of the field of view's half-angle (`None`: all round).
    pub(super) fov: Option<(f32, f32)>,
    /// The field of view's half-angle.
    pub(super) fov_half: f32,
    /// The pass's `1 / (2σ²)` and `other_class_ll`, for the dominance
    /// bound ([`BlockBound::candidates`]).
    pub(super) inv2var: f32,
    pub(super) other_class_ll: f32,
    /// Whether the dominance bound applies: the floor bound is on and the
    /// view is all round (every particle sees every landmark).
    pub(super) dominance: bool,
}

impl Levels {
    /// No pruning at all (the exhaustive pass; for tests).
    #[cfg(test)]
    pub(super) const OFF: Levels = Levels {
        same: Level::Keep,
        other: Level::Keep,
        fov: None,
        fov_half: PI,
        inv2var: 0.0,
        other_class_ll: f32::NEG_INFINITY,
        dominance: false,
    };

    /// The levels for a pass with these settings. The innovation bound is
    /// on only where the invariant holds: a finite floor at least the
    /// score of "none in view" (`worst = −2 · inv2var ≤ floor`).
    pub(super) fn new(inv2var: f32, floor: f32, other_class_ll: f32, fov_half: f32) -> Self {
        let on =
            floor.is_finite() && inv2var.is_finite() && inv2var > 0.0 && -2.0 * inv2var <= floor;
        let level = |class_ll: f32| {
            if !on || !class_ll.is_finite() {
                return Level::Keep;
            }
            if class_ll <= floor {
                return Level::Below;
            }
            let g_min = (class_ll - floor) / inv2var;
            if g_min.is_finite() && g_min <= 1.0 {
                Level::Past(math::sqrt(1.0 - g_min), math::sqrt(g_min))
            } else {
                Level::Keep
            }
        };
        Levels {
            same: level(0.0),
            other: level(other_class_ll),
            fov: (0.0..PI)
                .contains(&fov_half)
                .then(|| (math::cos(fov_half), math::sin(fov_half))),
            fov_half,
            inv2var,
            other_class_ll,
            dominance: on && fov_half >= PI,
        }
    }

    /// Whether nothing can ever be pruned.
    fn is_off(&self) -> bool {
        self.same == Level::Keep && self.other == Level::Keep && self.fov.is_none()
    }
}

/// Slack of the dominance bound's sines (and, relatively, of its upper
/// bound on the squared innovation).
const DOM_SLACK: f32 = 1e-4;

/// Slack of the cosine thresholds: the direction's unit vector from a
/// two-step inverse square root (relative error below 1e-5) and the
/// rounding of the thresholds themselves.
const SLACK: f32 = 3e-5;

/// `1/√x` for a positive normal `x`, to a relative error below 1e-5 (the
/// bit-pattern first guess and two Newton steps; plain f32 arithmetic, so
/// the same on every target).
#[inline]
fn inv_sqrt(x: f32) -> f32 {
    let mut y = f32::from_bits(0x5f37_5a86u32.wrapping_sub(x.to_bits() >> 1));
    let h = 0.5 * x;
    y *= 1.5 - h * y * y;
    y *= 1.5 - h * y * y;
    y
}

/// One landmark's bound in a block.
#[derive(Clone, Copy)]
struct Bound {
    /// Unit direction from the block's centre to the landmark.
    dx: f32,
    dy: f32,
    /// Keep-thresholds on `m · d̂` for the own class and another class
    /// (`-inf`: always kept, `+inf`: never).
    same: f32,
    other: f32,
    /// A lower bound on `cos T` and an upper bound on `sin T`, `T =
    /// asin(ρ/D) + ht + margin` (both 0: no geometry, no dominance).
    cos_t: f32,
    sin_t: f32,
}

impl Bound {
    const KEEP: Bound = Bound {
        dx: 0.0,
        dy: 0.0,
        same: f32::NEG_INFINITY,
        other: f32::NEG_INFINITY,
        cos_t: 0.0,
        sin_t: 0.0,
    };
}

/// Where a set of particles lies, as [`BlockBound::build_from`] needs it:
/// the bounding box of the positions, and the headings' spread about the
/// first one seen (`lo ≤ 0 ≤ hi`, wrapped differences). Added to block by
/// block, so a bound can be built for the whole cloud as for one block.
#[derive(Clone, Copy, Debug)]
pub(super) struct Spread {
    x0: f32,
    x1: f32,
    y0: f32,
    y1: f32,
    /// The first heading seen (`None`: no particle yet).
    t0: Option<f32>,
    lo: f32,
    hi: f32,
    /// Every position in the plane and every heading in `[−π, π]` (the
    /// filter's are wrapped).
    finite: bool,
}

impl Spread {
    /// No particle seen.
    pub(super) const EMPTY: Spread = Spread {
        x0: f32::INFINITY,
        x1: f32::NEG_INFINITY,
        y0: f32::INFINITY,
        y1: f32::NEG_INFINITY,
        t0: None,
        lo: 0.0,
        hi: 0.0,
        finite: true,
    };

    /// The particles `xs`, `ys`, `ts` added (the three of equal length).
    #[inline]
    pub(super) fn add(&mut self, xs: &[f32], ys: &[f32], ts: &[f32]) {
        let len = xs.len().min(ys.len()).min(ts.len());
        if len == 0 {
            return;
        }
        let (xs, ys, ts) = (&xs[..len], &ys[..len], &ts[..len]);
        let t0 = *self.t0.get_or_insert(ts[0]);
        let Spread {
            mut x0,
            mut x1,
            mut y0,
            mut y1,
            mut lo,
            mut hi,
            mut finite,
            ..
        } = *self;
        for k in 0..len {
            let (x, y, t) = (xs[k], ys[k], ts[k]);
            // Branch-free (it runs over the whole cloud once a pass):
            // finite positions and headings in `[−π, π]`, so a difference
            // is within `±2π` and one turn wraps it (a NaN or an unwrapped
            // heading turns the bound off: `finite` is false).
            finite &= (math::abs(x) < f32::INFINITY)
                & (math::abs(y) < f32::INFINITY)
                & (math::abs(t) <= PI);
            x0 = if x < x0 { x } else { x0 };
            x1 = if x > x1 { x } else { x1 };
            y0 = if y < y0 { y } else { y0 };
            y1 = if y > y1 { y } else { y1 };
            let d = t - t0;
            let d = if d > PI {
                d - TAU
            } else if d < -PI {
                d + TAU
            } else {
                d
            };
            lo = if d < lo { d } else { lo };
            hi = if d > hi { d } else { hi };
        }
        (self.x0, self.x1, self.y0, self.y1) = (x0, x1, y0, y1);
        (self.lo, self.hi, self.finite) = (lo, hi, finite);
    }
}

impl Spread {
    /// The disk and heading range that hold every particle seen: centre
    /// `(cx, cy)`, radius `ρ` (rounded up), centre heading `tc` and
    /// half-range `ht`, as [`BlockBound::build_from`] takes them; `None`
    /// for no particle or one not finite.
    pub(super) fn disk(&self) -> Option<(f32, f32, f32, f32, f32)> {
        let t0 = self.t0?;
        if !self.finite {
            return None;
        }
        let (wx, wy) = (self.x1 - self.x0, self.y1 - self.y0);
        let rho = 0.5 * math::sqrt(wx * wx + wy * wy) * 1.001 + 1e-6;
        let cx = 0.5 * (self.x0 + self.x1);
        let cy = 0.5 * (self.y0 + self.y1);
        let tc = wrap(t0 + 0.5 * (self.lo + self.hi));
        let ht = 0.5 * (self.hi - self.lo);
        (rho.is_finite() && cx.is_finite() && cy.is_finite()).then_some((cx, cy, rho, tc, ht))
    }
}

/// One block's bound: per landmark the direction from the block's centre,
/// the cosine thresholds of the two levels and the dominance angles, in
/// lanes of their own (structure of arrays) and grouped by class, so a
/// detection's candidate scan ([`BlockBound::candidates`]) reads its
/// class's entries as contiguous runs.
pub(super) struct BlockBound<const L: usize> {
    /// `(cos, sin)` of the block's centre heading.
    heading: (f32, f32),
    /// [`Bound`]'s fields, by slot: the landmarks grouped by class, each
    /// group in map order (`order` gives a slot's map index).
    dx: [f32; L],
    dy: [f32; L],
    same: [f32; L],
    other: [f32; L],
    cos_t: [f32; L],
    sin_t: [f32; L],
    /// Each slot's landmark (its index in the map).
    order: [u16; L],
    /// Where each class's group of slots starts (and the end).
    start: [u16; Class::COUNT + 1],
}

impl<const L: usize> BlockBound<L> {
    /// A bound to [`Self::build`] into, holding nothing until then: kept
    /// from block to block in the pass's
    /// [`BlockBuf`](super::measurement::BlockBuf), so the measurement
    /// pass's frame holds no copy of it (a bound is over a kilobyte at 48
    /// landmarks, and a 16 KB Cortex-M0 counts them). All zeros, so it
    /// costs no `.rodata` (`build` writes every entry it reads).
    pub(super) const UNBUILT: Self = BlockBound {
        heading: (0.0, 0.0),
        dx: [0.0; L],
        dy: [0.0; L],
        same: [0.0; L],
        other: [0.0; L],
        cos_t: [0.0; L],
        sin_t: [0.0; L],
        order: [0; L],
        start: [0; Class::COUNT + 1],
    };

    /// The bound of the block `xs`, `ys`, `ts` (`None`: nothing prunable,
    /// run the exhaustive loop).
    #[cfg(test)]
    pub(super) fn new(
        xs: &[f32],
        ys: &[f32],
        ts: &[f32],
        levels: &Levels,
        map: &Map<L>,
    ) -> Option<Self> {
        let mut b = Self::UNBUILT;
        b.build(xs, ys, ts, levels, map).then_some(b)
    }

    /// [`Self::new`] in place: the bound of the block `xs`, `ys`, `ts`
    /// into `self`; false when nothing is prunable (run the exhaustive
    /// loop; `self` then holds nothing of use). Not inlined: it runs once
    /// a block at most, and only where the cloud's bound is off.
    #[inline(never)]
    pub(super) fn build(
        &mut self,
        xs: &[f32],
        ys: &[f32],
        ts: &[f32],
        levels: &Levels,
        map: &Map<L>,
    ) -> bool {
        let len = xs.len().min(ys.len()).min(ts.len()).min(BLOCK);
        let mut spread = Spread::EMPTY;
        spread.add(&xs[..len], &ys[..len], &ts[..len]);
        self.build_from(&spread, levels, map)
    }

    /// The bound of every particle [`Spread::add`] has seen into `self`
    /// (one block's, or the whole cloud's: the bound holds for any subset
    /// of the particles it is built from); false when nothing is prunable.
    pub(super) fn build_from(&mut self, spread: &Spread, levels: &Levels, map: &Map<L>) -> bool {
        // Candidates are `u16` indices (a map's ids are `u16` too), with
        // room for [`CloudCands`]' sentinels.
        if levels.is_off() || L >= usize::from(u16::MAX) {
            return false;
        }
        let Some(t0) = spread.t0 else {
            return false;
        };
        let Spread {
            x0,
            x1,
            y0,
            y1,
            lo,
            hi,
            finite,
            ..
        } = *spread;
        if !finite {
            return false;
        }
        let ht = 0.5 * (hi - lo);
        let b = ht + MARGIN_RAD;
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let (wx, wy) = (x1 - x0, y1 - y0);
        // The disk holds the box: its radius rounded up generously.
        let w2 = wx * wx + wy * wy;
        let rho = if w2.is_normal() {
            0.5 * w2 * inv_sqrt(w2) * 1.001 + 1e-6
        } else {
            0.5 * math::sqrt(w2) * 1.001 + 1e-6
        };
        let big = math::abs(x0)
            .max(math::abs(x1))
            .max(math::abs(y0))
            .max(math::abs(y1));
        let spread_ok = b <= MAX_SPREAD_RAD && rho.is_finite() && big.is_finite();
        if !spread_ok && levels.same != Level::Below && levels.other != Level::Below {
            return false;
        }
        let (sb, cb) = kernel::sin_cos(b);
        let heading = {
            let (s, c) = kernel::sin_cos(wrap(t0 + 0.5 * (lo + hi)));
            (c, s)
        };
        // `(cos, sin)` of `α = e_min + b` per level and of `half + b` for
        // the view: the angle a landmark's direction must be past, less
        // its own `asin(ρ/D)`.
        let plus_b = |(c, s): (f32, f32)| (c * cb - s * sb, s * cb + c * sb);
        let alpha = |level: Level| match level {
            Level::Past(ce, se) => Some(plus_b((ce, se))),
            _ => None,
        };
        let (a_same, a_other) = (alpha(levels.same), alpha(levels.other));
        let a_fov = levels.fov.filter(|_| levels.fov_half + b < PI).map(plus_b);
        let below = |level: Level| {
            if level == Level::Below {
                f32::INFINITY
            } else {
                f32::NEG_INFINITY
            }
        };
        let (below_same, below_other) = (below(levels.same), below(levels.other));
        // Written where it lives, slot by slot: the slots of the map's
        // landmarks, all a scan reads.
        let out = self;
        out.heading = heading;
        // Counting sort by class, stable (each group in map order): the
        // groups' starts first, then each landmark's slot as it comes.
        out.start = [0; Class::COUNT + 1];
        for lm in map.iter().take(L) {
            if let Some(n) = out.start.get_mut(usize::from(lm.class.code()) + 1) {
                *n += 1;
            }
        }
        for c in 0..Class::COUNT {
            out.start[c + 1] += out.start[c];
        }
        let mut next = out.start;
        let mut any = false;
        for (j, lm) in map.iter().enumerate().take(L) {
            // A level that is always below the floor needs no geometry.
            let mut bound = Bound {
                same: below_same,
                other: below_other,
                ..Bound::KEEP
            };
            let (dx, dy) = (lm.x - cx, lm.y - cy);
            let d2 = dx * dx + dy * dy;
            if spread_ok && d2.is_normal() {
                let inv_d = inv_sqrt(d2);
                let d = d2 * inv_d;
                let scale = big.max(math::abs(lm.x)).max(math::abs(lm.y));
                // `s ≥ ρ/D = sin a`, and `1 − s² ≤ cos a`.
                let s = rho * inv_d * (1.0 + 1e-4);
                if s <= MAX_RATIO && d - rho >= 1e-3 * scale + 1e-6 {
                    let c_low = 1.0 - s * s;
                    // A lower bound on cos(α + a), for α + a ≤ π.
                    let thr = |(ca, sa): (f32, f32)| {
                        ca * (if ca >= 0.0 { c_low } else { 1.0 }) - sa * s - SLACK
                    };
                    bound.dx = dx * inv_d;
                    bound.dy = dy * inv_d;
                    bound.cos_t = c_low * cb - s * sb;
                    bound.sin_t = s * cb + sb;
                    if let Some(a) = a_same {
                        bound.same = thr(a);
                    }
                    if let Some(a) = a_other {
                        bound.other = thr(a);
                    }
                    if let Some(a) = a_fov {
                        // Out of view for the whole block: the centre's
                        // direction past half + b + a (checked below π).
                        let h = heading.0 * bound.dx + heading.1 * bound.dy;
                        if a.0 > -c_low && h < thr(a) {
                            bound.same = f32::INFINITY;
                            bound.other = f32::INFINITY;
                        }
                    }
                }
            }
            any |= bound.same > f32::NEG_INFINITY || bound.other > f32::NEG_INFINITY;
            let Some(n) = next.get_mut(usize::from(lm.class.code())) else {
                continue;
            };
            let k = usize::from(*n);
            *n += 1;
            if k < L {
                out.order[k] = j as u16;
                out.dx[k] = bound.dx;
                out.dy[k] = bound.dy;
                out.same[k] = bound.same;
                out.other[k] = bound.other;
                out.cos_t[k] = bound.cos_t;
                out.sin_t[k] = bound.sin_t;
            }
        }
        any
    }

    /// The block centre's measured direction for a detection whose bearing
    /// has the unit vector `(cz, sz)`.
    #[inline]
    pub(super) fn direction(&self, cz: f32, sz: f32) -> (f32, f32) {
        let (c, s) = self.heading;
        rotate(c, s, cz, sz)
    }

    /// Whether landmark `j` (its index in the map) may change the term of
    /// a detection with the centre direction `m` (from [`Self::direction`]);
    /// `same`: it has the detection's class.
    #[cfg(test)]
    pub(super) fn keeps(&self, j: usize, m: (f32, f32), same: bool) -> bool {
        let n = usize::from(self.start[Class::COUNT]);
        match self.order[..n].iter().position(|&o| usize::from(o) == j) {
            Some(k) => {
                let thr = if same { self.same[k] } else { self.other[k] };
                let dot = m.0 * self.dx[k] + m.1 * self.dy[k];
                dot >= thr || dot.is_nan()
            }
            None => true,
        }
    }

    /// The landmarks (indices in map order) that may change the term of
    /// a class detection of `class` with the centre direction `m`, into
    /// `out`: those [`Self::keeps`] keeps, less those *dominated* for
    /// every particle of the block (with the view all round): when some
    /// landmark's term is at least `B` for every particle, one whose term
    /// is below `B` for every particle never wins the best match. Both
    /// from the same angular bound (sines and cosines of the centre's
    /// angle `θ` to the landmark, `θ ± T`), with a slack of 1e-4 on every
    /// sine, far above the f32 rounding of the per-particle terms.
    ///
    /// The keep test runs over a class's slots as one contiguous run (the
    /// thresholds of its level), so the few landmarks it keeps are the
    /// only ones the rest of the bound looks at.
    pub(super) fn candidates(
        &self,
        m: (f32, f32),
        class: Class,
        levels: &Levels,
        out: &mut Vec<u16, L>,
    ) {
        out.clear();
        let mut kept = Kept {
            out,
            upper: Vec::new(),
            floor_b: f32::NEG_INFINITY,
        };
        let own = usize::from(class.code());
        if levels.other_class_ll > f32::NEG_INFINITY {
            // Under confusion every landmark may match: every group, then
            // the kept ones back into map order (an insertion sort: a
            // handful of them once the block is tight).
            for c in 0..Class::COUNT {
                self.scan_group(c, c == own, m, levels, &mut kept);
            }
            let Kept { out, upper, .. } = &mut kept;
            for i in 1..out.len() {
                let mut k = i;
                while k > 0 && out[k - 1] > out[k] {
                    out.swap(k - 1, k);
                    upper.swap(k - 1, k);
                    k -= 1;
                }
            }
        } else {
            // Only the detection's own class.
            self.scan_group(own, true, m, levels, &mut kept);
        }
        // By reference: `upper` is `L` floats, not to be moved.
        let Kept {
            out,
            upper,
            floor_b,
        } = &mut kept;
        let floor_b = *floor_b;
        if floor_b > f32::NEG_INFINITY {
            let mut k = 0;
            out.retain(|_| {
                let u = upper.get(k).copied().unwrap_or(f32::INFINITY);
                let keep = u >= floor_b || u.is_nan();
                k += 1;
                keep
            });
        }
    }

    /// [`Self::candidates`]' scan of class `c`'s slots (`same`: the
    /// detection's class) into `kept`, in slot order (map order within the
    /// class): the keep test, one contiguous run of the level's
    /// thresholds, then the dominance bounds of the few it keeps.
    #[inline(always)]
    fn scan_group(
        &self,
        c: usize,
        same: bool,
        m: (f32, f32),
        levels: &Levels,
        kept: &mut Kept<'_, L>,
    ) {
        let (a, b) = (usize::from(self.start[c]), usize::from(self.start[c + 1]));
        let (a, b) = (a.min(b).min(L), b.min(L));
        let thr = if same { &self.same } else { &self.other };
        let (dx, dy, thr) = (&self.dx[a..b], &self.dy[a..b], &thr[a..b]);
        let (cos_t, sin_t, order) = (&self.cos_t[a..b], &self.sin_t[a..b], &self.order[a..b]);
        let class_ll = if same { 0.0 } else { levels.other_class_ll };
        for (i, ((&dx, &dy), &t)) in dx.iter().zip(dy).zip(thr).enumerate() {
            let c = m.0 * dx + m.1 * dy;
            // NaN is kept.
            if c < t {
                continue;
            }
            let mut u = class_ll;
            let (cos_t, sin_t) = (cos_t[i], sin_t[i]);
            if levels.dominance && cos_t > 0.0 && c > 0.0 {
                let sn = math::abs(m.0 * dy - m.1 * dx);
                // |e| ≥ θ − T: the term at most `u`.
                let s_lo = sn * cos_t - c * sin_t - DOM_SLACK;
                if s_lo > 0.0 {
                    u = class_ll - levels.inv2var * (s_lo * s_lo);
                }
                // |e| ≤ θ + T < π/2: the term at least `l`.
                if c * cos_t - sn * sin_t > DOM_SLACK {
                    let s_hi = sn + c * sin_t + DOM_SLACK;
                    let l = class_ll - levels.inv2var * (s_hi * s_hi * (1.0 + DOM_SLACK));
                    kept.floor_b = if l > kept.floor_b { l } else { kept.floor_b };
                }
            }
            // Cannot overflow: at most one entry a landmark, `L` of them.
            let _ = kept.upper.push(u);
            let _ = kept.out.push(order[i]);
        }
    }
}

/// What [`BlockBound::candidates`] has kept so far: the landmarks, each
/// one's upper bound on its term (by position in `out`), and the largest
/// lower bound of any (`-inf`: none).
struct Kept<'a, const L: usize> {
    out: &'a mut Vec<u16, L>,
    upper: Vec<f32, L>,
    floor_b: f32,
}

/// Room for the cloud's candidates: half as many again as detections (a
/// converged cloud keeps ~1.3 a detection; a pass that needs more falls
/// back to a bound per block).
const POOL: usize = MAX_DETECTIONS + MAX_DETECTIONS / 2;

/// The candidates of a pass's class detections for the **whole cloud**:
/// one bound from every particle ([`Spread`], [`BlockBound::build_from`])
/// and one scan per detection, once a pass, where each block would
/// otherwise build its own bound and scan it once a detection. The bound
/// holds for every block (a subset of the cloud), so the pass's result is
/// the exhaustive one, bit for bit, as with per-block bounds; it keeps a
/// little more where a block is tighter than the cloud, which costs a
/// sweep, not a bit. Off (every block bounds itself, as before) when the
/// cloud is not prunable or its candidates do not fit the pool.
pub(super) struct CloudCands {
    /// The candidates (map indices), detection after detection.
    pool: [u16; POOL],
    /// Where each detection's run in `pool` ends (`u8`: `POOL` ≤ 255).
    ends: [u8; MAX_DETECTIONS],
    /// Each detection's one landmark (its map index), where its term is
    /// that landmark's known term (`fill`'s `known_like`, one candidate,
    /// of the detection's own class). [`NONE`]: none.
    single: [u16; MAX_DETECTIONS],
    /// Bit `i`: detection `i` has two candidates, both of its own class
    /// (with `fill`'s `known_like`), so its term is the known term of
    /// whichever is nearer in innovation ([`Self::pair`]).
    pairs: u64,
    /// How many detections have runs (0: off).
    len: usize,
}

const _: () = assert!(MAX_DETECTIONS <= u64::BITS as usize);

const _: () = assert!(POOL <= u8::MAX as usize);

/// No landmark ([`CloudCands::single`]; a map index is below it: the
/// bound is off for maps of `u16::MAX` landmarks or more).
const NONE: u16 = u16::MAX;

impl CloudCands {
    /// Off: every block builds its own bound.
    pub(super) const OFF: CloudCands = CloudCands {
        pool: [0; POOL],
        ends: [0; MAX_DETECTIONS],
        single: [NONE; MAX_DETECTIONS],
        pairs: 0,
        len: 0,
    };

    /// Whether a pass has the cloud's candidates.
    pub(super) fn is_on(&self) -> bool {
        self.len > 0
    }

    /// Detection `i`'s candidates for every particle of the cloud, in map
    /// order (`None`: off, or `i` past the pass's detections).
    #[inline]
    pub(super) fn of(&self, i: usize) -> Option<&[u16]> {
        if i >= self.len {
            return None;
        }
        let end = usize::from(*self.ends.get(i)?);
        let start = match i.checked_sub(1) {
            Some(p) => usize::from(*self.ends.get(p)?),
            None => 0,
        };
        self.pool.get(start..end)
    }

    /// Detection `i`'s one landmark (its map index), when its term is that
    /// landmark's known term.
    #[inline(always)]
    pub(super) fn single(&self, i: usize) -> Option<usize> {
        let &j = self.single.get(i).filter(|_| i < self.len)?;
        (j != NONE).then_some(usize::from(j))
    }

    /// Detection `i`'s two landmarks (map indices, in map order), when its
    /// term is the known term of whichever of them has the smaller
    /// penalty: `max(−q₁, −q₂)` with both `q` at most `−floor` is
    /// `−min(q₂, q₁)`, the floor never binding.
    #[inline(always)]
    pub(super) fn pair(&self, i: usize) -> Option<[usize; 2]> {
        if (self.pairs >> (i % 64)) & 1 == 0 {
            return None;
        }
        match self.of(i)? {
            &[a, b] => Some([usize::from(a), usize::from(b)]),
            _ => None,
        }
    }

    /// The candidates of the detections `dets` (`Some((cz, sz, class))`
    /// for a class detection, `None` for one that needs none) from the
    /// cloud's `bound`; off when they do not fit. With `known_like` (the
    /// class term of one own-class landmark is its known term), each
    /// detection left one landmark of its own class is [`Self::single`],
    /// and one left two of its own class a [`Self::pair`].
    pub(super) fn fill<const L: usize>(
        &mut self,
        bound: &BlockBound<L>,
        levels: &Levels,
        dets: impl Iterator<Item = Option<(f32, f32, Class)>>,
        map: &Map<L>,
        known_like: bool,
    ) {
        self.len = 0;
        self.single = [NONE; MAX_DETECTIONS];
        self.pairs = 0;
        let mut cands = Vec::<u16, L>::new();
        let mut end = 0usize;
        for (i, d) in dets.enumerate() {
            if let Some((cz, sz, class)) = d {
                bound.candidates(bound.direction(cz, sz), class, levels, &mut cands);
                let Some(run) = self.pool.get_mut(end..end + cands.len()) else {
                    self.len = 0;
                    return;
                };
                run.copy_from_slice(&cands);
                end += cands.len();
                let own = |c: &u16| {
                    let lm = map.landmarks().get(usize::from(*c));
                    lm.is_some_and(|lm| lm.class == class)
                };
                match (known_like, &cands[..]) {
                    (true, &[c]) if own(&c) => {
                        if let Some(s) = self.single.get_mut(i) {
                            *s = c;
                        }
                    }
                    (true, [a, b]) if own(a) && own(b) && i < 64 => self.pairs |= 1 << i,
                    _ => {}
                }
            }
            let Some(e) = self.ends.get_mut(i) else {
                self.len = 0;
                return;
            };
            // `end ≤ POOL ≤ 255`.
            *e = end as u8;
            self.len = i + 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::camera::ViewSplit;
    use super::super::config::FilterConfig;
    use super::super::measurement::{
        associate, block_log_likelihoods, innovation_sq, share_from, BlockBuf, Lik, Pass, Target,
    };
    use super::super::UpdateReport;
    use super::*;
    use crate::hal::Detection;
    use crate::map::{Bounds, Class, Landmark};
    use crate::model::Pose;
    use crate::sampling::{gaussian, uniform_in};
    use rand_core::SeedableRng;
    use rand_xorshift::XorShiftRng;

    fn random_map(r: &mut XorShiftRng, n: u16) -> Map<64> {
        let mut map = Map::new(Bounds::square(50.0)).unwrap();
        for i in 0..n {
            let class = Class::ALL[(uniform_in(r, 0.0, 2.999) as usize).min(Class::COUNT - 1)];
            let (x, y) = (uniform_in(r, -50.0, 50.0), uniform_in(r, -50.0, 50.0));
            map.push(Landmark::new(i, x, y, class)).unwrap();
        }
        map
    }

    /// Class-only detections of what `truth` sees, noisy, with a wrong
    /// colour and an outlier among them.
    fn detections(
        r: &mut XorShiftRng,
        map: &Map<64>,
        truth: Pose,
        half: f32,
    ) -> std::vec::Vec<Detection> {
        let mut out: std::vec::Vec<Detection> = map
            .iter()
            .filter_map(|l| {
                let b = truth.bearing_to(l.x, l.y) + gaussian(r, 0.035);
                (wrap(b).abs() <= half).then(|| Detection::by_class(wrap(b), l.class))
            })
            .collect();
        out.truncate(24);
        if let Some(d) = out.get_mut(1) {
            d.class = Class::ALL[(d.class as usize + 1) % Class::COUNT];
        }
        out.push(Detection::by_class(
            uniform_in(r, -half, half),
            Class::ALL[0],
        ));
        out
    }

    /// A block of `n` particles about `truth` with these spreads.
    fn block(
        r: &mut XorShiftRng,
        truth: Pose,
        n: usize,
        sxy: f32,
        sth: f32,
    ) -> [std::vec::Vec<f32>; 3] {
        let xs = (0..n).map(|_| truth.x + gaussian(r, sxy)).collect();
        let ys = (0..n).map(|_| truth.y + gaussian(r, sxy)).collect();
        let ts = (0..n)
            .map(|_| wrap(truth.theta + gaussian(r, sth)))
            .collect();
        [xs, ys, ts]
    }

    /// The colour-only log-likelihoods as the exhaustive loop computed
    /// them before the fused sweeps: per detection, every landmark in map
    /// order into a per-particle best, then "none in view" and the floor.
    fn exhaustive_reference(
        xs: &[f32],
        ys: &[f32],
        ts: &[f32],
        pass: &Pass,
        map: &Map<64>,
    ) -> std::vec::Vec<f32> {
        let n = xs.len();
        let (mut cs, mut sn, mut acc) = (vec![0.0f32; n], vec![0.0f32; n], vec![0.0f32; n]);
        for k in 0..n {
            (sn[k], cs[k]) = kernel::sin_cos(ts[k]);
        }
        let (inv2var, floor, fov) = (pass.inv2var, pass.floor, pass.fov);
        for &(cz, sz, target) in pass.dets.iter() {
            let Target::Class(class) = target else {
                panic!("a known detection in a colour-only test")
            };
            let mut best = vec![f32::NEG_INFINITY; n];
            for lm in map.iter() {
                let class_ll = if lm.class == class {
                    0.0
                } else if pass.other_class_ll > f32::NEG_INFINITY {
                    pass.other_class_ll
                } else {
                    continue;
                };
                for k in 0..n {
                    let (dx, dy) = (lm.x - xs[k], lm.y - ys[k]);
                    // Written out, not `measurement::rotate`: the reference stays
                    // independent of the code under test.
                    let ux = cs[k] * cz - sn[k] * sz;
                    let uy = sn[k] * cz + cs[k] * sz;
                    let term = match pass.class_scale() {
                        // The scaled form (all round): the known sweep's
                        // penalty.
                        Some(scale) => {
                            let (cz, sz) = (cz * scale, sz * scale);
                            let ux = cs[k] * cz - sn[k] * sz;
                            let uy = sn[k] * cz + cs[k] * sz;
                            let (dot, cross) = (ux * dx + uy * dy, ux * dy - uy * dx);
                            let p = if dot > 0.0 {
                                cross * cross / (dx * dx + dy * dy)
                            } else {
                                f32::INFINITY
                            };
                            class_ll - kernel::min(p, -floor)
                        }
                        None => class_ll - inv2var * innovation_sq(ux, uy, dx, dy),
                    };
                    let seen = fov.contains_direction(cs[k] * dx + sn[k] * dy, dx * dx + dy * dy);
                    let v = if seen { term } else { f32::NEG_INFINITY };
                    best[k] = kernel::max(v, best[k]);
                }
            }
            let worst = -2.0 * inv2var;
            for k in 0..n {
                let b = if best[k] == f32::NEG_INFINITY {
                    worst
                } else {
                    best[k]
                };
                acc[k] += kernel::max(b, floor);
            }
        }
        if let Some(cam) = &pass.camera {
            cam.add(xs, ys, &cs, &sn, map, &ViewSplit::OFF, &mut acc);
        }
        acc
    }

    #[test]
    fn pruned_and_exhaustive_passes_give_the_same_bits() {
        let mut r = XorShiftRng::seed_from_u64(11);
        let mut pruned_blocks = 0;
        let mut blocks = 0;
        for trial in 0..60 {
            let map = random_map(&mut r, 40);
            let truth = Pose::new(
                uniform_in(&mut r, -40.0, 40.0),
                uniform_in(&mut r, -40.0, 40.0),
                uniform_in(&mut r, -3.1, 3.1),
            );
            let half = [PI, 0.785, 0.52, 2.0][trial % 4];
            let config = FilterConfig {
                fov_half_rad: half,
                class_confusion: [0.0, 0.1, 0.3][trial % 3],
                outlier_prob: [0.02, 0.2, 0.001][trial % 3],
                ..FilterConfig::default()
            };
            let dets = detections(&mut r, &map, truth, half);
            let mut report = UpdateReport::default();
            let assoc = associate(&dets, &map, &mut report);
            for lik in [Lik::Robust(config.outlier_floor()), Lik::Gaussian] {
                let pass = Pass::new(&config, &assoc, lik, map.bounds());
                let mut plain = Pass::new(&config, &assoc, lik, map.bounds());
                plain.prune = Levels::OFF;
                for (sxy, sth) in [
                    (0.02, 0.005),
                    (0.2, 0.03),
                    (1.0, 0.1),
                    (5.0, 0.5),
                    (60.0, 3.0),
                    (0.0, 0.0),
                ] {
                    let n = 1 + (uniform_in(&mut r, 0.0, 63.99) as usize);
                    let [mut xs, mut ys, ts] = block(&mut r, truth, n, sxy, sth);
                    if trial % 5 == 0 {
                        // A particle exactly on a landmark.
                        let lm = map.iter().next().unwrap();
                        (xs[0], ys[0]) = (lm.x, lm.y);
                    }
                    if trial % 7 == 0 {
                        xs[n - 1] = f32::NAN;
                    }
                    let (mut a, mut b) = (BlockBuf::new(), BlockBuf::new());
                    block_log_likelihoods(&xs, &ys, &ts, &pass, &map, &mut a);
                    block_log_likelihoods(&xs, &ys, &ts, &plain, &map, &mut b);
                    let reference = exhaustive_reference(&xs, &ys, &ts, &plain, &map);
                    for (k, r) in reference.iter().enumerate() {
                        assert_eq!(
                            a.ll[k].to_bits(),
                            r.to_bits(),
                            "trial {trial}, {lik:?}, spread {sxy}: particle {k} against the \
                             exhaustive loop: {} vs {}",
                            a.ll[k],
                            r
                        );
                        assert_eq!(
                            a.ll[k].to_bits(),
                            b.ll[k].to_bits(),
                            "trial {trial}, {lik:?}, spread {sxy}: particle {k}: {} vs {}",
                            a.ll[k],
                            b.ll[k]
                        );
                    }
                    blocks += 1;
                    if let Some(bound) = BlockBound::new(&xs, &ys, &ts, &pass.prune, &map) {
                        let (cz, sz, _) = pass.dets[0];
                        let m = bound.direction(cz, sz);
                        if map
                            .iter()
                            .enumerate()
                            .any(|(j, _)| !bound.keeps(j, m, true))
                        {
                            pruned_blocks += 1;
                        }
                    }
                }
            }
        }
        // The bound does prune (tight blocks of the robust pass, and the
        // narrow views), not just fall back.
        assert!(
            pruned_blocks * 4 > blocks,
            "{pruned_blocks} of {blocks} blocks pruned"
        );
    }

    #[test]
    fn the_clouds_candidates_give_every_block_the_exhaustive_bits() {
        // Clouds of several blocks (tight, with a straggler, spread), every
        // block weighed with the candidates of the whole cloud against the
        // exhaustive loop; and the cloud's bound does share (most tight
        // clouds), not just fall back, and gives the known sweep own-class
        // pairs to take in its slots (`CloudCands::pair`); with a narrow
        // view, the camera terms with the view tests the cloud decides
        // (`ViewSplit`) against every landmark tested per particle.
        let mut r = XorShiftRng::seed_from_u64(17);
        let (mut shared, mut clouds, mut pairs, mut decided) = (0, 0, 0, 0);
        for trial in 0..40 {
            let map = random_map(&mut r, 40);
            let truth = Pose::new(
                uniform_in(&mut r, -40.0, 40.0),
                uniform_in(&mut r, -40.0, 40.0),
                uniform_in(&mut r, -3.1, 3.1),
            );
            let half = [PI, 0.785, 2.0][trial % 3];
            let config = FilterConfig {
                fov_half_rad: half,
                class_confusion: [0.0, 0.1][trial % 2],
                ..FilterConfig::default()
            };
            let dets = detections(&mut r, &map, truth, half);
            let mut report = UpdateReport::default();
            let assoc = associate(&dets, &map, &mut report);
            let pass = Pass::new(
                &config,
                &assoc,
                Lik::Robust(config.outlier_floor()),
                map.bounds(),
            );
            let mut plain = Pass::new(
                &config,
                &assoc,
                Lik::Robust(config.outlier_floor()),
                map.bounds(),
            );
            plain.prune = Levels::OFF;
            for (sxy, sth) in [(0.01, 0.003), (0.05, 0.01), (0.3, 0.05), (8.0, 1.0)] {
                let n = 64 * 3 + (uniform_in(&mut r, 0.0, 63.99) as usize);
                let [mut xs, mut ys, mut ts] = block(&mut r, truth, n, sxy, sth);
                if trial % 4 == 1 {
                    // A straggler in the last block.
                    xs[n - 1] += 1.5;
                    ys[n - 1] -= 0.7;
                    ts[n - 1] = wrap(ts[n - 1] + 0.2);
                }
                let mut spread = Spread::EMPTY;
                let mut buf = BlockBuf::new();
                for s in (0..n).step_by(BLOCK) {
                    let e = (s + BLOCK).min(n);
                    spread.add(&xs[s..e], &ys[s..e], &ts[s..e]);
                }
                clouds += 1;
                share_from(&spread, &pass, &map, &mut buf);
                shared += usize::from(buf.cloud.is_on());
                decided += buf.view.decided_count();
                pairs += (0..dets.len())
                    .filter(|&i| buf.cloud.pair(i).is_some())
                    .count();
                for s in (0..n).step_by(BLOCK) {
                    let e = (s + BLOCK).min(n);
                    let (xs, ys, ts) = (&xs[s..e], &ys[s..e], &ts[s..e]);
                    block_log_likelihoods(xs, ys, ts, &pass, &map, &mut buf);
                    let reference = exhaustive_reference(xs, ys, ts, &plain, &map);
                    for (k, r) in reference.iter().enumerate() {
                        assert_eq!(
                            buf.ll[k].to_bits(),
                            r.to_bits(),
                            "trial {trial}, spread {sxy}, block at {s}: particle {k}: {} vs {}",
                            buf.ll[k],
                            r
                        );
                    }
                }
            }
        }
        assert!(shared * 2 > clouds, "{shared} of {clouds} clouds shared");
        assert!(pairs >= 100, "{pairs} own-class pairs");
        // The camera's view tests the cloud decides (`ViewSplit`), on the
        // narrow views' tight clouds: most of their 40 landmarks.
        assert!(decided >= 1000, "{decided} view tests decided");
    }

    #[test]
    fn a_tight_block_keeps_only_the_landmarks_near_the_bearing() {
        // 40 landmarks, a converged block, a detection of landmark 7: most
        // landmarks are pruned, landmark 7 never.
        let mut r = XorShiftRng::seed_from_u64(3);
        let map = random_map(&mut r, 40);
        let truth = Pose::new(1.0, -2.0, 0.4);
        let [xs, ys, ts] = block(&mut r, truth, 64, 0.05, 0.01);
        let config = FilterConfig::default();
        let floor = config.outlier_floor();
        let lm = map.iter().nth(7).unwrap();
        let dets = [Detection::by_class(truth.bearing_to(lm.x, lm.y), lm.class)];
        let mut report = UpdateReport::default();
        let pass = Pass::new(
            &config,
            &associate(&dets, &map, &mut report),
            Lik::Robust(floor),
            map.bounds(),
        );
        let bound = BlockBound::new(&xs, &ys, &ts, &pass.prune, &map).unwrap();
        let (cz, sz, _) = pass.dets[0];
        let m = bound.direction(cz, sz);
        assert!(bound.keeps(7, m, true));
        let kept = (0..40).filter(|&j| bound.keeps(j, m, true)).count();
        assert!(kept <= 6, "{kept} of 40 kept");
        // The plain Gaussian all round prunes nothing.
        let gauss = Pass::new(
            &config,
            &associate(&dets, &map, &mut report),
            Lik::Gaussian,
            map.bounds(),
        );
        assert!(BlockBound::new(&xs, &ys, &ts, &gauss.prune, &map).is_none());
    }
}
