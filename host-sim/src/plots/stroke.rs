//! Lines drawn in pixel space: clipped to the plotting area, dashed, and
//! stroked segment by segment.
//!
//! Plotters turns a wide polyline into one polygon with mitred joins; on a
//! noisy series (N_eff jumping every step, a path folding back on itself)
//! the inner mitres of sharp turns shoot far out of the chart. Points
//! outside the axis ranges are also clamped onto the frame, which draws
//! false lines along it. So lines here are mapped to pixels, clipped by
//! hand, and a wide line is drawn as one short rectangle per segment with
//! round joins.

use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::prelude::*;

use super::data::segments;
use super::style::DrawResult;

/// A point in pixels, relative to the plotting area's top-left corner.
type Px = (f64, f64);

/// Draws `pts` (data coordinates; non-finite points break the line) on the
/// chart's plotting area, `width` pixels wide, dashed if `dashed`.
pub(crate) fn stroke<DB, X, Y>(
    chart: &ChartContext<'_, DB, Cartesian2d<X, Y>>,
    pts: &[(f64, f64)],
    color: RGBAColor,
    width: u32,
    dashed: bool,
) -> DrawResult<(), DB>
where
    DB: DrawingBackend,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let area = chart.plotting_area().strip_coord_spec();
    let (bx, by) = area.get_base_pixel();
    let (w, h) = area.dim_in_pixel();
    let rect = (0.0, 0.0, f64::from(w.max(1) - 1), f64::from(h.max(1) - 1));
    for run in segments(pts.iter().copied(), None) {
        let px: Vec<Px> = run
            .iter()
            .map(|p| {
                let (x, y) = chart.backend_coord(p);
                (f64::from(x - bx), f64::from(y - by))
            })
            .collect();
        for piece in clip_polyline(&px, rect) {
            let pieces = if dashed {
                dash(&piece, 9.0, 6.0)
            } else {
                vec![piece]
            };
            for p in pieces {
                draw_piece(&area, &p, color, width)?;
            }
        }
    }
    Ok(())
}

/// Draws one unbroken polyline in pixels.
fn draw_piece<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    piece: &[Px],
    color: RGBAColor,
    width: u32,
) -> DrawResult<(), DB> {
    let mut pts: Vec<(i32, i32)> = piece
        .iter()
        .map(|&(x, y)| (x.round() as i32, y.round() as i32))
        .collect();
    pts.dedup();
    if pts.len() < 2 {
        return Ok(());
    }
    if width <= 1 {
        return area.draw(&PathElement::new(pts, color.stroke_width(1)));
    }
    for s in pts.windows(2) {
        area.draw(&PathElement::new(
            vec![s[0], s[1]],
            color.stroke_width(width),
        ))?;
    }
    if width >= 3 {
        let r = (width / 2) as i32;
        for &p in &pts[1..pts.len() - 1] {
            area.draw(&Circle::new(p, r, color.filled()))?;
        }
    }
    Ok(())
}

/// The part of segment `a`–`b` inside `(x0, y0, x1, y1)` (Liang–Barsky),
/// or `None`.
fn clip_segment(a: Px, b: Px, (x0, y0, x1, y1): (f64, f64, f64, f64)) -> Option<(Px, Px)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - x0),
        (dx, x1 - a.0),
        (-dy, a.1 - y0),
        (dy, y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                if r > t1 {
                    return None;
                }
                t0 = t0.max(r);
            } else {
                if r < t0 {
                    return None;
                }
                t1 = t1.min(r);
            }
        }
    }
    let at = |t: f64| (a.0 + t * dx, a.1 + t * dy);
    Some((
        if t0 > 0.0 { at(t0) } else { a },
        if t1 < 1.0 { at(t1) } else { b },
    ))
}

/// A polyline cut to the pieces inside a rectangle.
pub(crate) fn clip_polyline(pts: &[Px], rect: (f64, f64, f64, f64)) -> Vec<Vec<Px>> {
    let mut out = Vec::new();
    let mut cur: Vec<Px> = Vec::new();
    let flush = |cur: &mut Vec<Px>, out: &mut Vec<Vec<Px>>| {
        if cur.len() >= 2 {
            out.push(std::mem::take(cur));
        } else {
            cur.clear();
        }
    };
    for s in pts.windows(2) {
        match clip_segment(s[0], s[1], rect) {
            Some((a, b)) => {
                if cur.last() != Some(&a) {
                    flush(&mut cur, &mut out);
                    cur.push(a);
                }
                cur.push(b);
                if b != s[1] {
                    flush(&mut cur, &mut out);
                }
            }
            None => flush(&mut cur, &mut out),
        }
    }
    flush(&mut cur, &mut out);
    out
}

/// The dashes of a polyline: `on` pixels drawn, `off` pixels skipped.
pub(crate) fn dash(pts: &[Px], on: f64, off: f64) -> Vec<Vec<Px>> {
    if pts.len() < 2 || on <= 0.0 || off <= 0.0 {
        return vec![pts.to_vec()];
    }
    let dist = |a: Px, b: Px| (b.0 - a.0).hypot(b.1 - a.1);
    let mut out = Vec::new();
    let mut cur = vec![pts[0]];
    let (mut solid, mut left) = (true, on);
    for s in pts.windows(2) {
        let (mut a, b) = (s[0], s[1]);
        let mut seg = dist(a, b);
        while seg > left {
            let t = left / seg;
            let m = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            if solid {
                cur.push(m);
                out.push(std::mem::take(&mut cur));
            } else {
                cur = vec![m];
            }
            solid = !solid;
            left = if solid { on } else { off };
            seg = dist(m, b);
            a = m;
        }
        left -= seg;
        if solid {
            cur.push(b);
        }
    }
    if solid && cur.len() >= 2 {
        out.push(cur);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: (f64, f64, f64, f64) = (0.0, 0.0, 10.0, 10.0);

    #[test]
    fn plots_clip_keeps_inside_and_cuts_outside() {
        let inside = [(1.0, 1.0), (5.0, 5.0), (9.0, 1.0)];
        assert_eq!(clip_polyline(&inside, R), vec![inside.to_vec()]);
        // Out through the right edge and back in.
        let out_in = [(5.0, 5.0), (15.0, 5.0), (5.0, 6.0)];
        let pieces = clip_polyline(&out_in, R);
        assert_eq!(pieces.len(), 2);
        assert_eq!(pieces[0], vec![(5.0, 5.0), (10.0, 5.0)]);
        assert_eq!(pieces[1][0].0, 10.0);
        // Entirely outside.
        assert!(clip_polyline(&[(20.0, 20.0), (30.0, 20.0)], R).is_empty());
        // Crossing the whole rectangle from outside.
        let across = clip_polyline(&[(-5.0, 5.0), (15.0, 5.0)], R);
        assert_eq!(across, vec![vec![(0.0, 5.0), (10.0, 5.0)]]);
    }

    #[test]
    fn plots_dash_pattern() {
        let d = dash(&[(0.0, 0.0), (30.0, 0.0)], 9.0, 6.0);
        assert_eq!(d.len(), 2);
        assert_eq!(d[0], vec![(0.0, 0.0), (9.0, 0.0)]);
        assert_eq!(d[1], vec![(15.0, 0.0), (24.0, 0.0)]);
        // Dashes carry over polyline corners.
        let d = dash(&[(0.0, 0.0), (5.0, 0.0), (5.0, 5.0)], 9.0, 6.0);
        assert_eq!(d, vec![vec![(0.0, 0.0), (5.0, 0.0), (5.0, 4.0)]]);
    }
}
