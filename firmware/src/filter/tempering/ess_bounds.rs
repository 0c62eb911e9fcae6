//! Rigorous bounds on what [`lanes::ess`](crate::filter::lanes) returns
//! for an equally weighted cloud (every log-weight `+0`), from bins of the
//! scratch log-likelihoods, so that [`stage_beta`]'s bisection settles a
//! comparison `ess(β) ≥ target` without the pass wherever the bounds
//! already do, and runs the pass only where they do not: the same
//! comparisons, so the same β, bit for bit.
//!
//! What the pass computes, for `ll` values `lᵢ` and `β > 0`: `pᵢ = fl(β lᵢ)`,
//! `m = max pᵢ = fl(β l_max)` (rounding is monotone, `l_max` the largest
//! finite `lᵢ`), `x̃ᵢ = fl(pᵢ − m)`, `tᵢ = exp_neg(x̃ᵢ)` (`0` for
//! `x̃ᵢ ≤ −87`, `−∞` and NaN likelihoods included), `S1 = Σ tᵢ`,
//! `S2 = Σ fl(tᵢ²)` in four lanes of `⌈n/4⌉` additions then three more,
//! `ESS = fl(fl(S1²) / S2)`.
//!
//! The bounds, with `u = 2⁻²⁴` and `Dᵢ = l_max − lᵢ ≥ 0` the depth:
//!
//! - the exponent: `|x̃ᵢ + β Dᵢ| ≤ u β (|lᵢ| + |l_max|) + u |x̃ᵢ| (1 + 2u)`
//!   plus `10⁻⁴²` (`> 2⁻¹⁴⁹`) for subnormal products, and `|x̃ᵢ| < 87` for a weight
//!   that is not flushed: `E = u (β (2|l_max| + D) + 87)(1 + 4u) + 10⁻⁴²`
//!   for depths up to `D`, plus `2.3·10⁻¹⁶ β D` for the binned `f64`
//!   depths (`Dᵢ (1 ± 2⁻⁵³)`); a particle deeper than [`DepthBins::cut`] is
//!   flushed (exactly `0`), one shallower than [`DepthBins::flush`] never;
//! - `exp_neg(x) = eˣ (1 ± δ)` on `(−87, 0]` ([`EXP_NEG_REL`], held by a
//!   test over the whole range);
//! - a bin of `c` depths in `[a, b]` with mean `μ`: `c e^(−βμ) ≤ Σ e^(−βD)`
//!   (Jensen) `≤ c ((b − μ) e^(−βa) + (μ − a) e^(−βb)) / (b − a)` (the
//!   chord), the same at `2β` for `S2`;
//! - the lane sums of non-negative terms: a factor `1 ± γ`,
//!   `γ = k u / (1 − k u)`, `k = ⌈n/4⌉ + 4`; `fl(t²)`, `fl(S1²)` and the
//!   quotient a factor `1 ± u` each;
//! - the bins' own `f64` arithmetic (depths, sums, `exp`, the bounds' sums
//!   over at most [`BINS`] bins) a relative `10⁻⁹`, far above its
//!   `~10⁻¹²`; it also covers a weight under `e⁻⁸⁷` counted as flushed or
//!   not at a bin's edge (`n e⁻⁸⁷` at most against the top weight, 1).
//!
//! [`stage_beta`]: crate::filter::ParticleFilter

use crate::filter::lanes::max_of_zip;

/// Bins of the depth: 16 a binary octave (`SUB` mantissa bits), 32
/// octaves, the first bin from depth 0, the last open above.
pub(super) const BINS: usize = 512;
const SUB: u32 = 4;
/// `exp_neg`'s relative error bound on `(−87, 0]`, with room (the test
/// measures it over the whole range).
pub(super) const EXP_NEG_REL: f64 = 1.0 / 1_048_576.0;
const U: f64 = 1.0 / 16_777_216.0;
/// The bins' `f64` arithmetic, relative.
const SLACK: f64 = 1e-9;

/// The depths `l_max − lᵢ` of an equally weighted cloud's likelihoods,
/// binned by their `f64` exponent and top mantissa bits (monotone in the
/// depth, no `ln` per particle): count and depth sum a bin.
pub(super) struct DepthBins {
    l_max: f32,
    /// The key (`bits >> (52 − SUB)`) of bin 1's lower edge.
    base: u64,
    count: [u32; BINS],
    sum: [f64; BINS],
    /// One past the deepest non-empty bin.
    used: usize,
    /// The lane sums' relative rounding bound `γ`.
    gamma: f64,
}

impl DepthBins {
    /// The bins of `ll` (f32 bits) for a bisection whose largest β is
    /// `beta_max`, or `None` where the bounds do not hold: a log-weight
    /// other than `+0`, a likelihood of `+∞`, none finite, or a `β l_max`
    /// near overflow.
    pub(super) fn new(logw: &[f32], ll: &[u32], beta_max: f32) -> Option<Self> {
        if logw.iter().fold(0u32, |a, w| a | w.to_bits()) != 0
            || beta_max.is_nan()
            || beta_max <= 0.0
        {
            return None;
        }
        let ll = &ll[..logw.len()];
        let l_max = max_of_zip(ll, ll, |l, _| f32::from_bits(l));
        if !l_max.is_finite() || f64::from(beta_max) * f64::from(l_max).abs() > 1e30 {
            return None;
        }
        // Bin 0 up to a depth where the largest β weighs it 2⁻⁸ at most.
        let e0 = -8 - libm::ceil(libm::log2(f64::from(beta_max))) as i32;
        let base = libm::ldexp(1.0, e0).to_bits() >> (52 - SUB);
        let mut bins = Self {
            l_max,
            base,
            count: [0; BINS],
            sum: [0.0; BINS],
            used: 0,
            gamma: 0.0,
        };
        let top = f64::from(l_max);
        // A `−∞` or NaN likelihood (exactly 0 weight) lands in the last
        // bin, whose bounds use neither its mean nor a lower bound.
        for l in ll {
            let d = top - f64::from(f32::from_bits(*l));
            let key = d.to_bits() >> (52 - SUB);
            let j = (key.saturating_sub(base) as usize).min(BINS - 1);
            bins.count[j] += 1;
            bins.sum[j] += d;
        }
        bins.used = bins.count.iter().rposition(|c| *c > 0).map_or(0, |j| j + 1);
        let k = (logw.len().div_ceil(4) + 4) as f64;
        bins.gamma = k * U / (1.0 - k * U);
        Some(bins)
    }

    /// Bin `j`'s edges of the `f64` depths (the last bin open above; the
    /// depths' own rounding, `2⁻⁵³` relative, is in the exponent's bound).
    fn edges(&self, j: usize) -> (f64, f64) {
        let edge = |k: u64| f64::from_bits(k << (52 - SUB));
        let a = if j == 0 {
            0.0
        } else {
            edge(self.base + j as u64)
        };
        let b = if j + 1 == BINS {
            f64::INFINITY
        } else {
            edge(self.base + j as u64 + 1)
        };
        (a, b)
    }

    /// Depths beyond which every weight is flushed (`x̃ ≤ −87`) and below
    /// which none is, at `β`.
    fn cut_and_flush(&self, beta: f64) -> (f64, f64) {
        let top = U * beta * 2.0 * f64::from(self.l_max).abs() + 88.0 * U;
        (
            (87.0 + top) / (beta * (1.0 - U)),
            (87.0 - top) / (beta * (1.0 + U)),
        )
    }

    /// `Some(ess(β) ≥ target)` where the bounds settle it, `None` where
    /// only the pass can.
    pub(super) fn decide(&self, beta: f32, target: f32) -> Option<bool> {
        if beta.is_nan() || beta <= 0.0 || beta.is_infinite() {
            return None;
        }
        let s = f64::from(beta);
        let (cut, flush) = self.cut_and_flush(s);
        let lmax = f64::from(self.l_max).abs();
        let (mut lo1, mut hi1, mut lo2, mut hi2) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        // `e^(−βa)` of the next bin: the last one's `e^(−βb)` (the edges
        // are shared).
        let mut next_ea = None;
        for j in 0..self.used {
            let c = self.count[j];
            let ea = next_ea.take();
            if c == 0 {
                continue;
            }
            let (a, b) = self.edges(j);
            if a >= cut {
                break; // this bin and every deeper one: exactly 0
            }
            let beff = b.min(cut);
            let e =
                U * (s * (2.0 * lmax + beff) + 87.0) * (1.0 + 4.0 * U) + s * beff * 2.3e-16 + 1e-42;
            if e > 0.25 {
                return None;
            }
            let c = f64::from(c);
            let mu = (self.sum[j] / c).clamp(a, b);
            let ea = ea.unwrap_or_else(|| libm::exp(-s * a));
            // Upper: the chord, or the bin's top weight where it is open.
            let (u1, u2) = if b.is_finite() && b > a {
                let eb = libm::exp(-s * b);
                next_ea = Some(eb);
                let w = b - a;
                (
                    c * ((b - mu) * ea + (mu - a) * eb) / w,
                    c * ((b - mu) * ea * ea + (mu - a) * eb * eb) / w,
                )
            } else {
                (c * ea, c * ea * ea)
            };
            hi1 += u1 * (1.0 + 2.0 * e);
            hi2 += u2 * (1.0 + 4.0 * e);
            // Lower: Jensen at the mean, unless a weight may be flushed.
            if b.is_finite() && b < flush {
                let em = libm::exp(-s * mu);
                lo1 += c * em * (1.0 - e);
                lo2 += c * em * em * (1.0 - 2.0 * e);
            }
        }
        let (g, d) = (self.gamma, EXP_NEG_REL);
        let s1_lo = lo1 * (1.0 - d) * (1.0 - g) * (1.0 - SLACK);
        let s1_hi = hi1 * (1.0 + d) * (1.0 + g) * (1.0 + SLACK);
        let s2_lo = lo2 * (1.0 - d) * (1.0 - d) * (1.0 - U) * (1.0 - g) * (1.0 - SLACK);
        let s2_hi = hi2 * (1.0 + d) * (1.0 + d) * (1.0 + U) * (1.0 + g) * (1.0 + SLACK);
        if s2_lo.is_nan() || s2_lo <= 0.0 {
            return None;
        }
        let q = (1.0 - U) * (1.0 - U) * (1.0 - SLACK);
        let ess_lo = s1_lo * s1_lo / s2_hi * q;
        let ess_hi = s1_hi * s1_hi / s2_lo / q;
        let t = f64::from(target);
        if ess_lo >= t {
            Some(true)
        } else if ess_hi < t {
            Some(false)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::lanes;
    use crate::math::kernel;
    use crate::sampling;
    use rand_core::SeedableRng;
    use rand_xorshift::XorShiftRng;

    #[test]
    fn exp_neg_is_within_its_bound_on_the_whole_range() {
        // Every 509th float from −0 to −87 (2.2 million), and −87's
        // neighbours: the relative error stays under half the bound used.
        let (first, last) = ((-0.0f32).to_bits(), (-87.0f32).to_bits());
        let mut worst = 0.0f64;
        let mut bits = first;
        while bits <= last + 2 {
            let x = f32::from_bits(bits);
            let y = kernel::exp_neg(x);
            if x > -87.0 {
                let e = libm::exp(f64::from(x));
                worst = worst.max((f64::from(y) / e - 1.0).abs());
            } else {
                assert_eq!(y, 0.0, "{x}");
            }
            bits += if bits + 600 > last { 1 } else { 509 };
        }
        assert!(worst < EXP_NEG_REL / 2.0, "worst {worst}");
    }

    const N: usize = 4099;

    /// A cloud's likelihoods of a given shape.
    fn cloud(shape: u32, n: usize, r: &mut XorShiftRng) -> [u32; N] {
        let mut ll = [0u32; N];
        for (i, l) in ll[..n].iter_mut().enumerate() {
            let u = sampling::uniform_in(r, 0.0, 1.0);
            let v: f32 = match shape {
                // Depths spread evenly, then a χ²-like pile near the top.
                0 => -300.0 * u,
                1 => -40.0 * u * u - 2.0,
                // One dominant particle, the rest far below.
                2 => {
                    if i == 0 {
                        -1.0
                    } else {
                        -60.0 - 5.0 * u
                    }
                }
                // Every likelihood equal.
                3 => -7.25,
                // Huge ranges: floors at −1e30, −∞, NaN, a far tail.
                4 => match i % 7 {
                    0 => -1e30,
                    1 => f32::NEG_INFINITY,
                    2 => f32::NAN,
                    3 => -1e6 * u,
                    _ => -3.0e4 - 20.0 * u,
                },
                // Large magnitudes close together (the products' rounding).
                _ => -5.0e5 - 3.0 * u,
            };
            *l = v.to_bits();
        }
        ll
    }

    #[test]
    fn settled_comparisons_agree_with_the_pass() {
        // For every shape, size and `remaining`, the bisection's midpoints
        // and random β, against targets at the stage's and just beside the
        // pass's own result: every comparison the bounds settle is the
        // pass's, and they settle a fair share of them.
        let mut r = XorShiftRng::seed_from_u64(7);
        let logw = [0.0f32; N];
        let (mut settled, mut asked) = (0u32, 0u32);
        for shape in 0..6 {
            for n in [1, 2, 5, 64, 999, N] {
                let ll = cloud(shape, n, &mut r);
                let (w, l) = (&logw[..n], &ll[..n]);
                for remaining in [1.0f32, 0.37, 1e-3] {
                    let Some(bins) = DepthBins::new(w, l, remaining) else {
                        continue;
                    };
                    for k in 0..60 {
                        let u = sampling::uniform_in(&mut r, 0.0, 1.0);
                        let beta = libm::expf(libm::logf(remaining) - 30.0 * u);
                        let exact = lanes::ess(w, Some(l), beta);
                        let targets = [
                            0.5 * n as f32,
                            0.1 * n as f32,
                            exact * (1.0 + 1e-4),
                            exact * (1.0 - 1e-4),
                            exact,
                            exact * (1.0 + 1e-2 * (k as f32 - 30.0) / 30.0),
                        ];
                        for target in targets {
                            asked += 1;
                            if let Some(d) = bins.decide(beta, target) {
                                settled += 1;
                                assert_eq!(
                                    d,
                                    exact >= target,
                                    "shape {shape} n {n} β {beta} target {target} ess {exact}"
                                );
                            }
                        }
                    }
                }
            }
        }
        assert!(settled * 3 > asked, "settled {settled} of {asked}");
    }

    #[test]
    fn unequal_weights_and_infinite_likelihoods_get_no_bounds() {
        let mut logw = [0.0f32; 8];
        let ll = [(-1.0f32).to_bits(); 8];
        assert!(DepthBins::new(&logw, &ll, 1.0).is_some());
        logw[3] = -0.5;
        assert!(DepthBins::new(&logw, &ll, 1.0).is_none());
        logw[3] = -0.0;
        assert!(DepthBins::new(&logw, &ll, 1.0).is_none());
        let mut ll = ll;
        logw[3] = 0.0;
        ll[5] = f32::INFINITY.to_bits();
        assert!(DepthBins::new(&logw, &ll, 1.0).is_none());
        let ll = [f32::NEG_INFINITY.to_bits(); 8];
        assert!(DepthBins::new(&logw, &ll, 1.0).is_none());
    }
}
