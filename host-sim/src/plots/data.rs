//! Plot-ready views of a [`RunRecord`]: extents, deterministic
//! downsampling, line segments, particle weights and density grids.
//!
//! Everything here is pure and skips non-finite values, so the figure code
//! never sees a NaN and never divides by an empty range.

use std::ops::Range;

use firmware::map::Bounds;

use crate::record::{ParticleSnapshot, RunRecord, StepRecord};

/// Most points a single scatter draws; larger sets are thinned by a fixed
/// stride (no randomness, so a run always gives the same picture).
pub(crate) const MAX_SCATTER: usize = 20_000;

/// Most points a single line draws.
pub(crate) const MAX_LINE: usize = 5_000;

/// A closed interval grown by finite values; empty until the first one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Span {
    /// Smallest value seen (`+inf` while empty).
    pub lo: f64,
    /// Largest value seen (`-inf` while empty).
    pub hi: f64,
}

impl Span {
    /// The empty span.
    pub const EMPTY: Span = Span {
        lo: f64::INFINITY,
        hi: f64::NEG_INFINITY,
    };

    /// Grows the span to hold `v`; non-finite values are ignored.
    pub fn include(&mut self, v: f64) {
        if v.is_finite() {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
        }
    }

    /// Whether no finite value has been included.
    pub fn is_empty(&self) -> bool {
        self.lo > self.hi
    }

    /// The span grown by `frac` of its width on each side, at least
    /// `min_width` wide, centred on the data; `fallback` when empty.
    pub fn padded(&self, frac: f64, min_width: f64, fallback: Range<f64>) -> Range<f64> {
        if self.is_empty() {
            return fallback;
        }
        let mid = 0.5 * (self.lo + self.hi);
        let half = (0.5 * (self.hi - self.lo) * (1.0 + 2.0 * frac)).max(0.5 * min_width);
        let half = if half > 0.0 && half.is_finite() {
            half
        } else {
            0.5
        };
        (mid - half)..(mid + half)
    }
}

/// An axis-aligned box grown by finite points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Box2 {
    /// x extent.
    pub x: Span,
    /// y extent.
    pub y: Span,
}

impl Box2 {
    /// The empty box.
    pub const EMPTY: Box2 = Box2 {
        x: Span::EMPTY,
        y: Span::EMPTY,
    };

    /// Grows the box to hold `(x, y)` if both are finite.
    pub fn include(&mut self, x: f64, y: f64) {
        if x.is_finite() && y.is_finite() {
            self.x.include(x);
            self.y.include(y);
        }
    }

    /// Grows the box by every point.
    pub fn include_all(&mut self, pts: &[(f64, f64)]) {
        for &(x, y) in pts {
            self.include(x, y);
        }
    }

    /// Whether no point has been included.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty() || self.y.is_empty()
    }

    /// The box grown by `frac` of its larger side on every side and made at
    /// least `min_side` wide and tall; `[-1, 1]²` when empty.
    pub fn padded(&self, frac: f64, min_side: f64) -> (Range<f64>, Range<f64>) {
        if self.is_empty() {
            return (-1.0..1.0, -1.0..1.0);
        }
        let side = (self.x.hi - self.x.lo).max(self.y.hi - self.y.lo);
        let pad = frac * side;
        let grow = |s: Span| {
            let r = s.padded(0.0, min_side, -1.0..1.0);
            (r.start - pad)..(r.end + pad)
        };
        (grow(self.x), grow(self.y))
    }
}

/// The map bounds as a box if they are valid, else the empty box.
pub(crate) fn bounds_box(b: &Bounds) -> Box2 {
    let mut bx = Box2::EMPTY;
    if b.is_valid() {
        bx.include(f64::from(b.min_x), f64::from(b.min_y));
        bx.include(f64::from(b.max_x), f64::from(b.max_y));
    }
    bx
}

/// The map: valid bounds plus every landmark.
pub(crate) fn map_box(rec: &RunRecord) -> Box2 {
    let mut bx = bounds_box(&rec.bounds);
    for l in &rec.landmarks {
        bx.include(f64::from(l.x), f64::from(l.y));
    }
    bx
}

/// Ranges with the same metres per pixel on both axes for a plotting area
/// of `px` pixels, centred on `(x, y)`.
pub(crate) fn equal_aspect(
    (x, y): (Range<f64>, Range<f64>),
    (pw, ph): (u32, u32),
) -> (Range<f64>, Range<f64>) {
    let (pw, ph) = (f64::from(pw.max(1)), f64::from(ph.max(1)));
    let scale = ((x.end - x.start) / pw).max((y.end - y.start) / ph);
    let (cx, cy) = (0.5 * (x.start + x.end), 0.5 * (y.start + y.end));
    let (hw, hh) = (0.5 * scale * pw, 0.5 * scale * ph);
    ((cx - hw)..(cx + hw), (cy - hh)..(cy + hh))
}

/// Whether `(x, y)` lies in the view (edges included).
pub(crate) fn in_view(view: &(Range<f64>, Range<f64>), x: f64, y: f64) -> bool {
    x >= view.0.start && x <= view.0.end && y >= view.1.start && y <= view.1.end
}

/// Every `k`-th index of `0..n`, `k` chosen so at most `max` come out.
pub(crate) fn stride(n: usize, max: usize) -> std::iter::StepBy<Range<usize>> {
    let step = n.div_ceil(max.max(1)).max(1);
    (0..n).step_by(step)
}

/// At most `k` indices of `0..n`, evenly spread, first and last included.
pub(crate) fn pick_evenly(n: usize, k: usize) -> Vec<usize> {
    if n <= k {
        return (0..n).collect();
    }
    if k <= 1 {
        return vec![n - 1];
    }
    let mut out: Vec<usize> = (0..k).map(|i| i * (n - 1) / (k - 1)).collect();
    out.dedup();
    out
}

/// Radians to degrees wrapped into `[-180, 180)`.
pub(crate) fn wrap_deg(rad: f64) -> f64 {
    (rad.to_degrees() + 180.0).rem_euclid(360.0) - 180.0
}

/// Splits a polyline into drawable pieces: a non-finite point ends a piece,
/// and so does a jump in y larger than `max_jump` (a heading wrapping
/// round). Pieces of one point are kept (drawn as nothing by a line).
pub(crate) fn segments<I>(points: I, max_jump: Option<f64>) -> Vec<Vec<(f64, f64)>>
where
    I: IntoIterator<Item = (f64, f64)>,
{
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for (x, y) in points {
        if !(x.is_finite() && y.is_finite()) {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            continue;
        }
        if let (Some(&(_, py)), Some(j)) = (cur.last(), max_jump) {
            if (y - py).abs() > j {
                out.push(std::mem::take(&mut cur));
            }
        }
        cur.push((x, y));
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Indices of `0..n` thinned to about [`MAX_LINE`], the last always
/// included (so a line ends where the run ended).
pub(crate) fn line_indices(n: usize) -> Vec<usize> {
    let mut out: Vec<usize> = stride(n, MAX_LINE).collect();
    if n > 0 && out.last() != Some(&(n - 1)) {
        out.push(n - 1);
    }
    out
}

/// Radians wrapped into `[-π, π)`.
pub(crate) fn wrap_rad(a: f64) -> f64 {
    use std::f64::consts::PI;
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// An angle series made continuous (no jumps of more than π between
/// finite neighbours); non-finite entries stay NaN and are stepped over.
pub(crate) fn unwrap(angles: impl IntoIterator<Item = f64>) -> Vec<f64> {
    let mut prev: Option<(f64, f64)> = None;
    angles
        .into_iter()
        .map(|a| {
            if !a.is_finite() {
                return f64::NAN;
            }
            let u = prev.map_or(a, |(pa, pu)| pu + wrap_rad(a - pa));
            prev = Some((a, u));
            u
        })
        .collect()
}

/// The index ranges of the runs of consecutive `true` in `mask`.
pub(crate) fn runs(mask: &[bool]) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, &m) in mask.iter().enumerate() {
        match (m, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push(s..i);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push(s..mask.len());
    }
    out
}

/// The waypoints of the run, in order: the record's list, or else the
/// driver's goals as they changed from step to step.
pub(crate) fn waypoints(rec: &RunRecord) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    if rec.waypoints.is_empty() {
        let mut last: Option<(f32, f32)> = None;
        for g in rec.steps.iter().filter_map(|s| s.goal) {
            if last != Some(g) {
                out.push((f64::from(g.0), f64::from(g.1)));
                last = Some(g);
            }
        }
    } else {
        out.extend(
            rec.waypoints
                .iter()
                .map(|&(x, y)| (f64::from(x), f64::from(y))),
        );
    }
    out.retain(|&(x, y)| x.is_finite() && y.is_finite());
    out
}

/// How many particles a snapshot holds (the shortest of x and y).
pub(crate) fn particle_count(s: &ParticleSnapshot) -> usize {
    s.x.len().min(s.y.len())
}

/// Relative particle weights `exp(log_w − max)`, one per particle; a
/// missing or non-finite log-weight gives 0, and if no weight is usable
/// all particles weigh 1.
pub(crate) fn weights(s: &ParticleSnapshot) -> Vec<f64> {
    let n = particle_count(s);
    if s.log_w.is_empty() {
        return vec![1.0; n];
    }
    let lw = |i: usize| s.log_w.get(i).map_or(f64::NAN, |&v| f64::from(v));
    let max = (0..n)
        .map(lw)
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return vec![1.0; n];
    }
    (0..n)
        .map(|i| {
            let v = lw(i);
            if v.is_finite() {
                (v - max).exp()
            } else {
                0.0
            }
        })
        .collect()
}

/// The step record taken at `step`, or for step 0 (before any step) the
/// first record.
pub(crate) fn step_at(rec: &RunRecord, step: u32) -> Option<&StepRecord> {
    rec.steps.iter().find(|s| s.step == step).or_else(|| {
        if step == 0 {
            rec.steps.first()
        } else {
            None
        }
    })
}

/// Weighted quantiles `qs` of `vals` (pairs of value and weight), skipping
/// non-finite values and non-positive weights; `None` when nothing is left.
pub(crate) fn weighted_quantiles(mut vals: Vec<(f64, f64)>, qs: &[f64]) -> Option<Vec<f64>> {
    vals.retain(|&(v, w)| v.is_finite() && w.is_finite() && w > 0.0);
    if vals.is_empty() {
        return None;
    }
    vals.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = vals.iter().map(|p| p.1).sum();
    let mut out = Vec::with_capacity(qs.len());
    for &q in qs {
        let target = q.clamp(0.0, 1.0) * total;
        let mut acc = 0.0;
        let mut pick = vals[vals.len() - 1].0;
        for &(v, w) in &vals {
            acc += w;
            if acc >= target {
                pick = v;
                break;
            }
        }
        out.push(pick);
    }
    Some(out)
}

/// The box holding the bulk (1 %–99 % weighted quantiles per axis) of a
/// snapshot's weight, from a deterministic subsample.
pub(crate) fn cloud_box(s: &ParticleSnapshot, w: &[f64]) -> Box2 {
    let idx: Vec<usize> = stride(particle_count(s), MAX_SCATTER).collect();
    let xs = idx.iter().map(|&i| (f64::from(s.x[i]), w[i])).collect();
    let ys = idx.iter().map(|&i| (f64::from(s.y[i]), w[i])).collect();
    let mut bx = Box2::EMPTY;
    if let (Some(qx), Some(qy)) = (
        weighted_quantiles(xs, &[0.01, 0.99]),
        weighted_quantiles(ys, &[0.01, 0.99]),
    ) {
        bx.include(qx[0], qy[0]);
        bx.include(qx[1], qy[1]);
    }
    bx
}

/// A weighted 2-D histogram of particle positions over a view, as a
/// probability density (per square metre).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct DensityGrid {
    /// Left edge of the first column, metres.
    pub x0: f64,
    /// Bottom edge of the first row, metres.
    pub y0: f64,
    /// Cell side, metres.
    pub cell: f64,
    /// Columns.
    pub nx: usize,
    /// Rows.
    pub ny: usize,
    /// Density per cell, row-major from the bottom row, 1/m².
    pub density: Vec<f64>,
    /// Largest density.
    pub max: f64,
}

impl DensityGrid {
    /// Bins `s` (weights `w`) over `view` with about `cells` cells along
    /// its longer side; weight outside the view still counts in the total,
    /// so the grid integrates to the share of weight inside it.
    pub fn new(
        s: &ParticleSnapshot,
        w: &[f64],
        view: &(Range<f64>, Range<f64>),
        cells: usize,
    ) -> Self {
        let (wx, wy) = (view.0.end - view.0.start, view.1.end - view.1.start);
        let cell = (wx.max(wy) / cells.max(1) as f64).max(f64::MIN_POSITIVE);
        let nx = ((wx / cell).ceil() as usize).clamp(1, 400);
        let ny = ((wy / cell).ceil() as usize).clamp(1, 400);
        let mut density = vec![0.0; nx * ny];
        let mut total = 0.0;
        for ((&x, &y), &wi) in s.x.iter().zip(&s.y).zip(w) {
            let (x, y) = (f64::from(x), f64::from(y));
            if !(x.is_finite() && y.is_finite() && wi.is_finite() && wi > 0.0) {
                continue;
            }
            total += wi;
            let cx = ((x - view.0.start) / cell).floor();
            let cy = ((y - view.1.start) / cell).floor();
            if cx >= 0.0 && cy >= 0.0 && (cx as usize) < nx && (cy as usize) < ny {
                density[cy as usize * nx + cx as usize] += wi;
            }
        }
        if total > 0.0 {
            let norm = 1.0 / (total * cell * cell);
            density.iter_mut().for_each(|d| *d *= norm);
        }
        let max = density.iter().copied().fold(0.0, f64::max);
        DensityGrid {
            x0: view.0.start,
            y0: view.1.start,
            cell,
            nx,
            ny,
            density,
            max,
        }
    }
}

/// Cells along a density grid's longer side for `n` particles: enough that
/// a cell holds a few particles, between 8 and 100.
pub(crate) fn density_cells(n: usize) -> usize {
    ((n as f64).sqrt() * 0.7).round().clamp(8.0, 100.0) as usize
}

/// A number for a log-axis tick, without float noise (`0.001`, `20`,
/// `1e-5`).
pub(crate) fn fmt_tick(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor();
    if !(-3.0..5.0).contains(&mag) {
        return format!("{v:.0e}");
    }
    fmt_fixed(v, (-mag).max(0.0) as usize + 2)
}

/// `v` with at most `decimals` decimals, trailing zeros dropped.
pub(crate) fn fmt_fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" {
        "0".to_string()
    } else {
        s
    }
}

/// Decimals that tell apart the ticks of a linear axis `span` wide (about
/// ten ticks).
pub(crate) fn axis_decimals(span: f64) -> usize {
    if !(span.is_finite() && span > 0.0) {
        return 2;
    }
    ((-(span / 10.0).log10().floor()).max(0.0) as usize + 1).min(9)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plots_span_padding_and_fallback() {
        let mut s = Span::EMPTY;
        assert_eq!(s.padded(0.1, 0.0, 0.0..1.0), 0.0..1.0);
        s.include(f64::NAN);
        assert!(s.is_empty());
        s.include(2.0);
        let r = s.padded(0.0, 1.0, 0.0..1.0);
        assert_eq!(r, 1.5..2.5);
    }

    #[test]
    fn plots_equal_aspect_keeps_metres_per_pixel() {
        let (x, y) = equal_aspect((0.0..10.0, 0.0..10.0), (200, 100));
        assert!(((x.end - x.start) / 200.0 - (y.end - y.start) / 100.0).abs() < 1e-12);
        assert!(x.start <= 0.0 && x.end >= 10.0 && y.start <= 0.0 && y.end >= 10.0);
    }

    #[test]
    fn plots_stride_and_pick() {
        assert_eq!(stride(0, 10).count(), 0);
        assert!(stride(1_000_000, MAX_SCATTER).count() <= MAX_SCATTER);
        assert_eq!(pick_evenly(3, 5), vec![0, 1, 2]);
        assert_eq!(pick_evenly(100, 3), vec![0, 49, 99]);
        assert_eq!(pick_evenly(0, 3), Vec::<usize>::new());
    }

    #[test]
    fn plots_segments_split_on_nan_and_wrap() {
        let pts = vec![
            (0.0, 170.0),
            (1.0, 179.0),
            (2.0, -179.0),
            (3.0, f64::NAN),
            (4.0, 0.0),
        ];
        let s = segments(pts, Some(180.0));
        assert_eq!(s.len(), 3);
        assert_eq!(s[0].len(), 2);
    }

    #[test]
    fn plots_wrap_deg_range() {
        for r in [-10.0f64, -3.2, 0.0, 3.1, 3.2, 7.0] {
            let d = wrap_deg(r);
            assert!((-180.0..180.0).contains(&d), "{d}");
        }
    }

    #[test]
    fn plots_weights_and_density_integrate() {
        let s = ParticleSnapshot {
            step: 3,
            x: vec![0.5, 0.5, 1.5, f32::NAN],
            y: vec![0.5, 0.5, 1.5, 0.0],
            theta: vec![0.0; 4],
            log_w: vec![0.0, 0.0, f32::NEG_INFINITY, 0.0],
        };
        let w = weights(&s);
        assert_eq!(w, vec![1.0, 1.0, 0.0, 1.0]);
        let g = DensityGrid::new(&s, &w, &(0.0..2.0, 0.0..2.0), 2);
        let mass: f64 = g.density.iter().sum::<f64>() * g.cell * g.cell;
        assert!((mass - 1.0).abs() < 1e-12);
        assert_eq!(g.max, 1.0);
    }

    #[test]
    fn plots_quantiles() {
        let v: Vec<(f64, f64)> = (0..101).map(|i| (f64::from(i), 1.0)).collect();
        let q = weighted_quantiles(v, &[0.0, 0.5, 1.0]).unwrap();
        assert_eq!(q, vec![0.0, 50.0, 100.0]);
        assert!(weighted_quantiles(vec![(f64::NAN, 1.0)], &[0.5]).is_none());
    }

    #[test]
    fn plots_tick_format() {
        assert_eq!(fmt_tick(0.001), "0.001");
        assert_eq!(fmt_tick(20.0), "20");
        assert_eq!(fmt_tick(0.25), "0.25");
        assert_eq!(fmt_tick(1e-5), "1e-5");
        assert_eq!(fmt_fixed(14.15, axis_decimals(0.54)), "14.15");
        assert_eq!(fmt_fixed(20.0, axis_decimals(100.0)), "20");
        assert_eq!(fmt_fixed(-0.0001, 2), "0");
    }

    #[test]
    fn plots_unwrap_and_runs() {
        use std::f64::consts::PI;
        let u = unwrap([3.0, -3.0, f64::NAN, -2.9]);
        assert!((u[1] - (2.0 * PI - 3.0)).abs() < 1e-12);
        assert!(u[2].is_nan());
        assert!((u[3] - (2.0 * PI - 2.9)).abs() < 1e-12);
        assert_eq!(runs(&[true, true, false, true]), vec![0..2, 3..4]);
        assert_eq!(line_indices(0), Vec::<usize>::new());
        assert_eq!(line_indices(3), vec![0, 1, 2]);
        assert_eq!(*line_indices(12_345).last().unwrap(), 12_344);
    }
}
