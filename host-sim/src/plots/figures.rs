//! One function per figure. Each draws a whole figure onto a white root
//! area of any plotters backend, so the same code writes the PNGs and, in
//! tests, an in-memory pixel buffer.

use std::iter::once;
use std::ops::Range;

use firmware::map::{Bounds, Class};
use firmware::model::Pose;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::{
    axis_decimals, cloud_box, density_cells, equal_aspect, fmt_fixed, fmt_tick, in_view,
    line_indices, map_box, particle_count, pick_evenly, runs, step_at, stride, unwrap, waypoints,
    weights, wrap_deg, wrap_rad, DensityGrid, Span, MAX_SCATTER,
};
use super::stroke::stroke;
use super::style::{
    class_color, class_name, entry, font, font_in, legend, mesh, note, titled, with_side,
    DrawResult, Entry, Glyph, BOUNDS, ESTIMATE, MUTED, ODOMETRY, TRUTH, WAYPOINT,
};
use crate::record::{ParticleSnapshot, RunRecord, StepRecord};

/// A figure: draws everything onto a white root area.
pub(crate) type Figure<DB> = fn(&DrawingArea<DB, Shift>, &RunRecord) -> DrawResult<(), DB>;

/// How many figures there are.
pub(crate) const COUNT: usize = 10;

/// The figures' file names, in the seed's order.
pub(crate) const NAMES: [&str; COUNT] = [
    "fig01_map.png",
    "fig02_bearing_histogram.png",
    "fig04_particle_init.png",
    "fig05_states.png",
    "fig06_paths.png",
    "fig07_particle_density.png",
    "fig07b_particle_density_init.png",
    "fig10_odometry_path.png",
    "fig11_bearings.png",
    "fig12_error.png",
];

/// The figure functions, in the order of [`NAMES`].
pub(crate) fn all<DB: DrawingBackend>() -> [Figure<DB>; COUNT] {
    [
        map::<DB>,
        bearing_histogram::<DB>,
        particle_init::<DB>,
        states::<DB>,
        paths::<DB>,
        density_late::<DB>,
        density_init::<DB>,
        odometry_path::<DB>,
        bearings::<DB>,
        error::<DB>,
    ]
}

type Xy = Cartesian2d<RangedCoordf64, RangedCoordf64>;
type View = (Range<f64>, Range<f64>);

/// Log-axis tick labels without float noise.
fn tick(v: &f64) -> String {
    fmt_tick(*v)
}

/// Tick labels for a linear axis over `r`, with just enough decimals.
fn axis_fmt(r: &Range<f64>) -> impl Fn(&f64) -> String {
    let d = axis_decimals(r.end - r.start);
    move |v: &f64| fmt_fixed(*v, d)
}

fn f(v: f32) -> f64 {
    f64::from(v)
}

fn pose_xy(p: &Pose) -> (f64, f64) {
    (f(p.x), f(p.y))
}

/// A chart of the map with equal metres per pixel on both axes, showing
/// at least `data`.
fn map_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    data: View,
) -> DrawResult<(ChartContext<'a, DB, Xy>, View), DB> {
    const MARGIN: u32 = 12;
    const RIGHT: u32 = 30;
    const LEFT: u32 = 72;
    const BOTTOM: u32 = 58;
    let (w, h) = area.dim_in_pixel();
    let plot = (
        w.saturating_sub(MARGIN + RIGHT + LEFT),
        h.saturating_sub(2 * MARGIN + BOTTOM),
    );
    let view = equal_aspect(data, plot);
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .margin_right(RIGHT)
        .x_label_area_size(BOTTOM)
        .y_label_area_size(LEFT)
        .build_cartesian_2d(view.0.clone(), view.1.clone())?;
    let (fx, fy) = (axis_fmt(&view.0), axis_fmt(&view.1));
    mesh(&mut chart, "x (m)", "y (m)")
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .draw()?;
    Ok((chart, view))
}

/// A time-series panel: time on x, `y` on y, y ticks by `y_fmt`.
fn time_chart<'a, DB, Y>(
    area: &'a DrawingArea<DB, Shift>,
    t: Range<f64>,
    y: Y,
    y_desc: &str,
    y_fmt: &dyn Fn(&f64) -> String,
    bottom: bool,
) -> DrawResult<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y::CoordDescType>>, DB>
where
    DB: DrawingBackend,
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let ft = axis_fmt(&t);
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .margin_right(24)
        .x_label_area_size(if bottom { 55 } else { 30 })
        .y_label_area_size(78)
        .build_cartesian_2d(t, y)?;
    mesh(&mut chart, if bottom { "time (s)" } else { "" }, y_desc)
        .x_label_formatter(&ft)
        .y_label_formatter(y_fmt)
        .draw()?;
    Ok(chart)
}

/// The run's time span from 0 (or its first time, if negative), at least
/// one second wide.
fn time_range(rec: &RunRecord) -> Range<f64> {
    let mut t = Span::EMPTY;
    rec.steps.iter().for_each(|s| t.include(s.t_s));
    if t.is_empty() {
        return 0.0..1.0;
    }
    let lo = t.lo.min(0.0);
    lo..t.hi.max(lo + 1.0)
}

fn draw_bounds<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Xy>,
    b: &Bounds,
    view: &View,
) -> DrawResult<(), DB> {
    if !b.is_valid() {
        return Ok(());
    }
    let (x0, x1, y0, y1) = (f(b.min_x), f(b.max_x), f(b.min_y), f(b.max_y));
    // Each edge clipped to the view by hand: plotters would clamp an
    // outside corner onto the frame and draw a false edge there.
    let (vx, vy) = (&view.0, &view.1);
    let mut edges = Vec::new();
    for x in [x0, x1] {
        let (a, c) = (y0.max(vy.start), y1.min(vy.end));
        if vx.contains(&x) && a < c {
            edges.push(vec![(x, a), (x, c)]);
        }
    }
    for y in [y0, y1] {
        let (a, c) = (x0.max(vx.start), x1.min(vx.end));
        if vy.contains(&y) && a < c {
            edges.push(vec![(a, y), (c, y)]);
        }
    }
    for e in edges {
        chart.draw_series(once(PathElement::new(e, BOUNDS.stroke_width(2))))?;
    }
    Ok(())
}

/// Landmarks inside the view as filled circles of radius `r` pixels, with
/// their ids beside them if `ids`.
fn draw_landmarks<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Xy>,
    rec: &RunRecord,
    view: &View,
    r: i32,
    ids: bool,
) -> DrawResult<(), DB> {
    let lms: Vec<_> = rec
        .landmarks
        .iter()
        .filter(|l| in_view(view, f(l.x), f(l.y)))
        .collect();
    chart.draw_series(lms.iter().map(|l| {
        EmptyElement::at((f(l.x), f(l.y)))
            + Circle::new((0, 0), r, class_color(l.class).filled())
            + Circle::new((0, 0), r, RGBColor(30, 30, 30).stroke_width(1))
    }))?;
    if ids {
        chart.draw_series(lms.iter().map(|l| {
            EmptyElement::at((f(l.x), f(l.y)))
                + Text::new(l.id.to_string(), (r + 2, -r - 10), font_in(12, MUTED))
        }))?;
    }
    Ok(())
}

/// A polyline (split at non-finite points), solid or dashed.
fn draw_path<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Xy>,
    pts: &[(f64, f64)],
    color: RGBColor,
    width: u32,
    dashed: bool,
) -> DrawResult<(), DB> {
    stroke(chart, pts, color.to_rgba(), width, dashed)
}

/// A pose: a circle with a heading tick `len` metres long.
fn draw_pose<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Xy>,
    p: &Pose,
    color: RGBColor,
    len: f64,
    view: &View,
) -> DrawResult<(), DB> {
    let (x, y) = pose_xy(p);
    if !in_view(view, x, y) {
        return Ok(());
    }
    chart.draw_series(once(Circle::new((x, y), 7, color.stroke_width(3))))?;
    let th = f(p.theta);
    if th.is_finite() {
        let tip = (x + len * th.cos(), y + len * th.sin());
        chart.draw_series(once(PathElement::new(
            vec![(x, y), tip],
            color.stroke_width(3),
        )))?;
    }
    Ok(())
}

/// Waypoints as hollow squares numbered in order, joined by a faint line.
fn draw_waypoints<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Xy>,
    wps: &[(f64, f64)],
) -> DrawResult<(), DB> {
    if wps.is_empty() {
        return Ok(());
    }
    stroke(chart, wps, WAYPOINT.mix(0.45), 1, false)?;
    chart.draw_series(wps.iter().map(|&p| {
        EmptyElement::at(p) + Rectangle::new([(-6, -6), (6, 6)], WAYPOINT.stroke_width(2))
    }))?;
    let every = wps.len().div_ceil(60).max(1);
    let last = wps.len() - 1;
    chart.draw_series(
        wps.iter()
            .enumerate()
            .filter(|(k, _)| k % every == 0 || *k == last)
            .map(|(k, &p)| {
                EmptyElement::at(p)
                    + Text::new(
                        (k + 1).to_string(),
                        (8, -20),
                        font_in(16, RGBColor(150, 70, 0)),
                    )
            }),
    )?;
    Ok(())
}

/// At most `max` particles of `s` inside the view as dots; returns how
/// many were drawn.
fn draw_cloud<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Xy>,
    s: &ParticleSnapshot,
    color: RGBAColor,
    max: usize,
    view: &View,
) -> DrawResult<usize, DB> {
    let pts: Vec<(f64, f64)> = stride(particle_count(s), max)
        .map(|i| (f(s.x[i]), f(s.y[i])))
        .filter(|&(x, y)| in_view(view, x, y))
        .collect();
    // Bigger dots while they are few enough not to merge.
    let r = if pts.len() <= 4_000 { 2 } else { 1 };
    chart.draw_series(pts.iter().map(|&p| Circle::new(p, r, color.filled())))?;
    Ok(pts.len())
}

/// Legend rows for the landmark classes; all three if `all`, else only
/// those present.
fn class_entries(rec: &RunRecord, all: bool) -> Vec<Entry> {
    Class::ALL
        .iter()
        .map(|&c| (c, rec.landmarks.iter().filter(|l| l.class == c).count()))
        .filter(|&(_, n)| all || n > 0)
        .map(|(c, n)| {
            entry(
                Glyph::Disc(class_color(c), 6),
                format!("{} landmarks ({n})", class_name(c)),
            )
        })
        .collect()
}

/// The run's identity for the legend panel.
fn run_info(rec: &RunRecord) -> Vec<String> {
    let mode = if rec.mode.is_empty() {
        "-"
    } else {
        rec.mode.as_str()
    };
    let mut v = vec![
        format!("mode: {mode}"),
        format!("seed: {}", rec.seed),
        format!("steps: {}", rec.steps.len()),
    ];
    if rec.dt_s.is_finite() {
        v.push(format!("dt: {} s", fmt_tick(f(rec.dt_s))));
    }
    if rec.fov_half_rad.is_finite() {
        v.push(format!("FOV: ±{:.0}°", f(rec.fov_half_rad).to_degrees()));
    }
    v
}

/// Points of one pose series (`truth`, `odometry` or `estimate`) over
/// the steps thinned for a line.
fn path_of(steps: &[StepRecord], pick: fn(&StepRecord) -> &Pose) -> Vec<(f64, f64)> {
    line_indices(steps.len())
        .into_iter()
        .map(|i| pose_xy(pick(&steps[i])))
        .collect()
}

fn truth_of(s: &StepRecord) -> &Pose {
    &s.truth
}

fn estimate_of(s: &StepRecord) -> &Pose {
    &s.estimate
}

fn odometry_of(s: &StepRecord) -> &Pose {
    &s.odometry
}

/// "1 particle", "5 particles".
fn particles(n: usize) -> String {
    if n == 1 {
        "1 particle".to_string()
    } else {
        format!("{n} particles")
    }
}

/// The length of a heading tick for a view: 4 % of its larger side.
fn tick_len(view: &View) -> f64 {
    0.04 * (view.0.end - view.0.start).max(view.1.end - view.1.start)
}

/// Fig. 1: the map.
fn map<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, rec: &RunRecord) -> DrawResult<(), DB> {
    let b = &rec.bounds;
    let title = if b.is_valid() {
        format!(
            "Fig. 1 — Map: {} landmarks in [{}, {}] × [{}, {}] m",
            rec.landmarks.len(),
            fmt_tick(f(b.min_x)),
            fmt_tick(f(b.max_x)),
            fmt_tick(f(b.min_y)),
            fmt_tick(f(b.max_y)),
        )
    } else {
        format!("Fig. 1 — Map: {} landmarks", rec.landmarks.len())
    };
    let body = titled(root, &title)?;
    let (area, side) = with_side(&body);
    let (mut chart, view) = map_chart(&area, map_box(rec).padded(0.04, 1.0))?;
    draw_bounds(&mut chart, b, &view)?;
    draw_landmarks(&mut chart, rec, &view, 7, rec.landmarks.len() <= 60)?;
    if rec.landmarks.is_empty() {
        note(&area, "no landmarks")?;
    }
    let mut entries = class_entries(rec, true);
    if b.is_valid() {
        entries.push(entry(Glyph::Line(BOUNDS, 2), "map bounds"));
    }
    legend(&side, &entries, &run_info(rec))?;
    Ok(())
}

/// Detections of the run as (time s, measured deg, class, noise-free deg).
fn detections(rec: &RunRecord) -> Vec<(f64, f64, Class, f64)> {
    rec.steps
        .iter()
        .flat_map(|s| {
            s.detections.iter().filter_map(move |d| {
                let b = f(d.bearing_rad);
                (b.is_finite() && s.t_s.is_finite())
                    .then(|| (s.t_s, wrap_deg(b), d.class, wrap_deg(f(d.true_bearing_rad))))
            })
        })
        .collect()
}

/// The half-range of a bearing axis, degrees: the field of view with some
/// room, widened to hold every measurement, at most 180.
fn bearing_limit(rec: &RunRecord, dets: &[(f64, f64, Class, f64)]) -> f64 {
    let max_abs = dets.iter().map(|d| d.1.abs()).fold(0.0, f64::max);
    let fov = f(rec.fov_half_rad).to_degrees();
    if fov.is_finite() && fov < 179.5 && fov > 0.0 {
        (fov * 1.15).max(max_abs * 1.03).clamp(5.0, 180.0)
    } else {
        180.0
    }
}

/// Vertical dashed lines at ± the field of view, if it is narrower than
/// all round.
fn draw_fov<DB: DrawingBackend, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    rec: &RunRecord,
    vertical: bool,
    other: Range<f64>,
) -> DrawResult<bool, DB>
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
{
    let fov = f(rec.fov_half_rad).to_degrees();
    if !(fov.is_finite() && fov > 0.0 && fov < 179.5) {
        return Ok(false);
    }
    for a in [-fov, fov] {
        let pts = if vertical {
            vec![(a, other.start), (a, other.end)]
        } else {
            vec![(other.start, a), (other.end, a)]
        };
        chart.draw_series(DashedLineSeries::new(pts, 8, 6, MUTED.stroke_width(2)))?;
    }
    Ok(true)
}

/// Fig. 2: histogram of measured bearings, stacked by reported class.
fn bearing_histogram<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rec: &RunRecord,
) -> DrawResult<(), DB> {
    let dets = detections(rec);
    let body = titled(
        root,
        &format!(
            "Fig. 2 — Measured bearings: {} detections over {} steps",
            dets.len(),
            rec.steps.len()
        ),
    )?;
    let (area, side) = with_side(&body);
    let lim = bearing_limit(rec, &dets);
    let bw = [0.5, 1.0, 2.0, 5.0, 10.0, 15.0, 30.0]
        .into_iter()
        .find(|bw| 2.0 * lim / bw <= 90.0)
        .unwrap_or(30.0);
    let (k0, k1) = ((-lim / bw).floor() as i64, (lim / bw).ceil() as i64);
    let nb = (k1 - k0).max(1) as usize;
    let mut counts = vec![[0u32; Class::COUNT]; nb];
    for d in &dets {
        let k = ((d.1 / bw).floor() as i64 - k0).clamp(0, nb as i64 - 1) as usize;
        counts[k][d.2 as usize] += 1;
    }
    let top = counts
        .iter()
        .map(|c| c.iter().sum::<u32>())
        .max()
        .unwrap_or(0);
    let y_max = (f64::from(top) * 1.1).max(1.0);
    let x = (k0 as f64 * bw)..(k1 as f64 * bw);
    let mut chart = ChartBuilder::on(&area)
        .margin(12)
        .margin_right(30)
        .x_label_area_size(58)
        .y_label_area_size(78)
        .build_cartesian_2d(x.clone(), 0.0..y_max)?;
    let (fx, fy) = (axis_fmt(&x), axis_fmt(&(0.0..y_max)));
    mesh(
        &mut chart,
        &format!(
            "measured bearing relative to heading (deg), {}° bins",
            fmt_tick(bw)
        ),
        "detections (count)",
    )
    .x_label_formatter(&fx)
    .y_label_formatter(&fy)
    .draw()?;
    let mut entries = Vec::new();
    for c in Class::ALL {
        let ci = c as usize;
        let col = class_color(c);
        chart.draw_series(
            counts
                .iter()
                .enumerate()
                .filter(|(_, n)| n[ci] > 0)
                .map(|(k, n)| {
                    let below: u32 = n[..ci].iter().sum();
                    let x0 = (k0 + k as i64) as f64 * bw;
                    Rectangle::new(
                        [(x0, f64::from(below)), (x0 + bw, f64::from(below + n[ci]))],
                        col.filled(),
                    )
                }),
        )?;
        let total: u32 = counts.iter().map(|n| n[ci]).sum();
        entries.push(entry(
            Glyph::Swatch(col.to_rgba()),
            format!("reported {} ({total})", class_name(c)),
        ));
    }
    if draw_fov(&mut chart, rec, true, 0.0..y_max)? {
        entries.push(entry(Glyph::Dashed(MUTED, 2), "field of view"));
    }
    if dets.is_empty() {
        note(&area, "no detections")?;
    }
    legend(&side, &entries, &run_info(rec))?;
    Ok(())
}

/// Fig. 4: particles right after initialisation.
fn particle_init<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rec: &RunRecord,
) -> DrawResult<(), DB> {
    let snap = rec
        .snapshots
        .iter()
        .find(|s| s.step == 0)
        .or(rec.snapshots.first());
    let title = match snap {
        Some(s) => format!(
            "Fig. 4 — Filter initialisation: {} (snapshot at step {})",
            particles(particle_count(s)),
            s.step
        ),
        None => "Fig. 4 — Filter initialisation: no particle snapshot".to_string(),
    };
    let body = titled(root, &title)?;
    let (area, side) = with_side(&body);
    let mut bx = map_box(rec);
    if let Some(s) = snap {
        for i in stride(particle_count(s), MAX_SCATTER) {
            bx.include(f(s.x[i]), f(s.y[i]));
        }
    }
    let start = rec.steps.first().map(|s| s.truth);
    if let Some(p) = &start {
        bx.include(f(p.x), f(p.y));
    }
    let (mut chart, view) = map_chart(&area, bx.padded(0.03, 1.0))?;
    draw_bounds(&mut chart, &rec.bounds, &view)?;
    let mut entries = Vec::new();
    let particle_col = RGBColor(60, 60, 60).mix(0.5);
    if let Some(s) = snap {
        let shown = draw_cloud(&mut chart, s, particle_col, MAX_SCATTER, &view)?;
        let n = particle_count(s);
        let label = if shown < n {
            format!("particles ({shown} of {n})")
        } else {
            format!("particles ({n})")
        };
        entries.push(entry(Glyph::Dots(particle_col), label));
    } else {
        note(&area, "no particle snapshot")?;
    }
    draw_landmarks(&mut chart, rec, &view, 7, false)?;
    if let Some(p) = &start {
        draw_pose(&mut chart, p, TRUTH, tick_len(&view), &view)?;
        entries.push(entry(Glyph::Pose(TRUTH), "true pose, step 1"));
    }
    entries.extend(class_entries(rec, false));
    legend(&side, &entries, &run_info(rec))?;
    Ok(())
}

/// Draws `vals` against `t` as a line (broken at non-finite points).
fn draw_time_line<DB: DrawingBackend, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, Y>>,
    t: &[f64],
    vals: &[f64],
    (color, width): (RGBColor, u32),
    dashed: bool,
) -> DrawResult<(), DB>
where
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let pts: Vec<(f64, f64)> = t.iter().copied().zip(vals.iter().copied()).collect();
    stroke(chart, &pts, color.to_rgba(), width, dashed)
}

/// Fig. 5: x, y and heading over time, true, estimated and dead-reckoned.
///
/// Heading is unwrapped (continuous) so it does not jump at ±180°: the
/// truth and odometry on their own, the estimate as truth plus its wrapped
/// error, which keeps the error visible at its true size.
fn states<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rec: &RunRecord,
) -> DrawResult<(), DB> {
    let body = titled(
        root,
        "Fig. 5 — State profiles: true, estimated (±2σ) and odometry",
    )?;
    let (area, side) = with_side(&body);
    let panels = area.split_evenly((3, 1));
    let t_range = time_range(rec);
    let all = &rec.steps;
    // Headings, unwrapped over every step before thinning.
    let th_truth = unwrap(all.iter().map(|s| f(s.truth.theta)));
    let th_est: Vec<f64> = all
        .iter()
        .zip(&th_truth)
        .map(|(s, &tu)| tu + wrap_rad(f(s.estimate.theta) - f(s.truth.theta)))
        .collect();
    let mut th_odo = unwrap(all.iter().map(|s| f(s.odometry.theta)));
    if let Some((o, tu)) = th_odo
        .iter()
        .zip(&th_truth)
        .find(|(o, tu)| o.is_finite() && tu.is_finite())
    {
        let turns = ((tu - o) / std::f64::consts::TAU).round() * std::f64::consts::TAU;
        th_odo.iter_mut().for_each(|v| *v += turns);
    }
    let idx = line_indices(all.len());
    let t: Vec<f64> = idx.iter().map(|&i| all[i].t_s).collect();
    let pick = |v: &dyn Fn(usize) -> f64| -> Vec<f64> { idx.iter().map(|&i| v(i)).collect() };
    let deg = |v: &[f64]| -> Vec<f64> { idx.iter().map(|&i| v[i].to_degrees()).collect() };
    let sd = |k: usize, scale: f64| -> Vec<f64> {
        idx.iter()
            .map(|&i| f(all[i].cov[k]).max(0.0).sqrt() * scale)
            .collect()
    };
    /// One panel's series, over the thinned steps.
    struct Profile {
        desc: &'static str,
        truth: Vec<f64>,
        est: Vec<f64>,
        odo: Vec<f64>,
        sig: Vec<f64>,
    }
    let profiles = [
        Profile {
            desc: "x (m)",
            truth: pick(&|i| f(all[i].truth.x)),
            est: pick(&|i| f(all[i].estimate.x)),
            odo: pick(&|i| f(all[i].odometry.x)),
            sig: sd(0, 1.0),
        },
        Profile {
            desc: "y (m)",
            truth: pick(&|i| f(all[i].truth.y)),
            est: pick(&|i| f(all[i].estimate.y)),
            odo: pick(&|i| f(all[i].odometry.y)),
            sig: sd(3, 1.0),
        },
        Profile {
            desc: "θ (deg, unwrapped)",
            truth: deg(&th_truth),
            est: deg(&th_est),
            odo: deg(&th_odo),
            sig: sd(5, 180.0 / std::f64::consts::PI),
        },
    ];
    for (k, (panel, p)) in panels.iter().zip(profiles).enumerate() {
        let Profile {
            desc,
            truth,
            est,
            odo,
            sig,
        } = p;
        let mut sp = Span::EMPTY;
        for &v in truth.iter().chain(&est).chain(&odo) {
            sp.include(v);
        }
        let y = sp.padded(0.06, if k == 2 { 10.0 } else { 1.0 }, -1.0..1.0);
        let fy = axis_fmt(&y);
        let mut chart = time_chart(panel, t_range.clone(), y.clone(), desc, &fy, k == 2)?;
        // ±2σ band around the estimate, one polygon per unbroken run.
        let ok: Vec<bool> = (0..t.len())
            .map(|i| t[i].is_finite() && est[i].is_finite() && sig[i].is_finite())
            .collect();
        let clamp = |v: f64| v.clamp(y.start, y.end);
        for r in runs(&ok).into_iter().filter(|r| r.len() >= 2) {
            let mut poly: Vec<(f64, f64)> = r
                .clone()
                .map(|i| (t[i], clamp(est[i] + 2.0 * sig[i])))
                .collect();
            poly.extend(r.rev().map(|i| (t[i], clamp(est[i] - 2.0 * sig[i]))));
            chart.draw_series(once(Polygon::new(poly, ESTIMATE.mix(0.18).filled())))?;
        }
        draw_time_line(&mut chart, &t, &odo, (ODOMETRY, 2), true)?;
        draw_time_line(&mut chart, &t, &truth, (TRUTH, 4), false)?;
        draw_time_line(&mut chart, &t, &est, (ESTIMATE, 2), false)?;
        if k == 1 && rec.steps.is_empty() {
            note(panel, "no steps recorded")?;
        }
    }
    let entries = [
        entry(Glyph::Line(TRUTH, 4), "true"),
        entry(Glyph::Line(ESTIMATE, 2), "estimate"),
        entry(Glyph::Swatch(ESTIMATE.mix(0.18)), "estimate ±2σ"),
        entry(Glyph::Dashed(ODOMETRY, 2), "odometry"),
    ];
    legend(&side, &entries, &run_info(rec))?;
    Ok(())
}

/// Fig. 6: true and estimated paths with the particle clouds.
fn paths<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, rec: &RunRecord) -> DrawResult<(), DB> {
    let picked = pick_evenly(rec.snapshots.len(), 12);
    let body = titled(
        root,
        &format!(
            "Fig. 6 — Robot and particle paths ({} of {} snapshots)",
            picked.len(),
            rec.snapshots.len()
        ),
    )?;
    let (area, side) = with_side(&body);
    let truth = path_of(&rec.steps, truth_of);
    let est = path_of(&rec.steps, estimate_of);
    let wps = waypoints(rec);
    let mut bx = map_box(rec);
    bx.include_all(&truth);
    bx.include_all(&est);
    bx.include_all(&wps);
    let (mut chart, view) = map_chart(&area, bx.padded(0.03, 1.0))?;
    draw_bounds(&mut chart, &rec.bounds, &view)?;
    let mut entries = vec![
        entry(Glyph::Line(TRUTH, 4), "true path"),
        entry(Glyph::Line(ESTIMATE, 2), "estimated path"),
    ];
    let k = picked.len();
    let budget = MAX_SCATTER / k.max(1);
    let cloud_col = |j: usize| {
        let g = if k > 1 {
            185 - (145 * j / (k - 1)) as u8
        } else {
            110
        };
        RGBColor(g, g, g).mix(0.6)
    };
    // The first (widest) cloud goes under everything, the later, tight
    // ones over the paths so they are not hidden by them.
    if let Some(&i) = picked.first() {
        draw_cloud(&mut chart, &rec.snapshots[i], cloud_col(0), budget, &view)?;
    }
    if let (Some(&first), Some(&last)) = (picked.first(), picked.last()) {
        let s0 = rec.snapshots[first].step;
        entries.push(entry(
            Glyph::Dots(cloud_col(0)),
            format!("particles, step {s0}"),
        ));
        if k > 1 {
            let s1 = rec.snapshots[last].step;
            entries.push(entry(
                Glyph::Dots(cloud_col(k - 1)),
                format!("particles, step {s1}"),
            ));
        }
    }
    draw_landmarks(&mut chart, rec, &view, 6, false)?;
    draw_waypoints(&mut chart, &wps)?;
    draw_path(&mut chart, &truth, TRUTH, 4, false)?;
    draw_path(&mut chart, &est, ESTIMATE, 2, false)?;
    for (j, &i) in picked.iter().enumerate().skip(1) {
        draw_cloud(&mut chart, &rec.snapshots[i], cloud_col(j), budget, &view)?;
    }
    let len = tick_len(&view);
    if let (Some(first), Some(last)) = (rec.steps.first(), rec.steps.last()) {
        chart.draw_series(
            once(pose_xy(&first.truth))
                .filter(|&(x, y)| in_view(&view, x, y))
                .map(|p| Circle::new(p, 5, TRUTH.filled())),
        )?;
        draw_pose(&mut chart, &last.truth, TRUTH, len, &view)?;
        draw_pose(&mut chart, &last.estimate, ESTIMATE, len, &view)?;
        entries.push(entry(Glyph::Disc(TRUTH, 5), "start (true)"));
        entries.push(entry(Glyph::Pose(TRUTH), "final pose, true"));
        entries.push(entry(Glyph::Pose(ESTIMATE), "final pose, estimate"));
    } else {
        note(&area, "no steps recorded")?;
    }
    if !wps.is_empty() {
        entries.push(entry(
            Glyph::Square(WAYPOINT),
            format!("waypoints 1–{} in order", wps.len()),
        ));
    }
    entries.extend(class_entries(rec, false));
    let mut info = run_info(rec);
    if let Some(last) = rec.steps.last() {
        if last.position_error_m.is_finite() {
            info.push(format!(
                "final error: {} m",
                fmt_tick(f(last.position_error_m))
            ));
        }
    }
    legend(&side, &entries, &info)?;
    Ok(())
}

/// The YlOrBr colour ramp for densities; `t` in `[0, 1]`.
pub(crate) fn heat(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 8] = [
        (255.0, 255.0, 229.0),
        (255.0, 247.0, 188.0),
        (254.0, 227.0, 145.0),
        (254.0, 196.0, 79.0),
        (254.0, 153.0, 41.0),
        (236.0, 112.0, 20.0),
        (204.0, 76.0, 2.0),
        (120.0, 40.0, 4.0),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let u = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let lerp = |p: f64, q: f64| (p + (q - p) * u).round().clamp(0.0, 255.0) as u8;
    RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

/// The colour of a density cell, `d / max` in `(0, 1]`: the faintest
/// non-empty cell still shows on white.
fn cell_color(frac: f64) -> RGBColor {
    heat(0.1 + 0.9 * frac)
}

/// A vertical colour bar for densities `0..max` in the legend panel, from
/// pixel row `top` down.
fn colorbar<DB: DrawingBackend>(
    side: &DrawingArea<DB, Shift>,
    top: i32,
    max: f64,
) -> DrawResult<(), DB> {
    let (_, h) = side.dim_in_pixel();
    let top = top.max(0) as u32 + 6;
    if top + 160 > h || !(max.is_finite() && max > 0.0) {
        return Ok(());
    }
    let height = (h - top).min(380);
    let area = side.clone().shrink((6, top), (140, height));
    let mut chart = ChartBuilder::on(&area)
        .margin(10)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..1.0, 0.0..max)?;
    let fy = axis_fmt(&(0.0..max));
    const N: usize = 100;
    chart.draw_series((0..N).map(|i| {
        let (a, b) = (i as f64 / N as f64, (i + 1) as f64 / N as f64);
        Rectangle::new([(0.0, a * max), (1.0, b * max)], cell_color(a).filled())
    }))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("density (1/m²)")
        .axis_desc_style(font(LEGEND_AXIS_PX))
        .label_style(font(14))
        .y_label_formatter(&fy)
        .y_labels(6)
        .draw()?;
    chart.draw_series(once(Rectangle::new(
        [(0.0, 0.0), (1.0, max)],
        RGBColor(90, 90, 90).stroke_width(1),
    )))?;
    Ok(())
}

const LEGEND_AXIS_PX: u32 = 14;

/// Fig. 7: a snapshot's weighted particle density, zoomed to the cloud or
/// over the whole map.
fn density<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rec: &RunRecord,
    snap: Option<&ParticleSnapshot>,
    whole_map: bool,
    title: &str,
) -> DrawResult<(), DB> {
    let body = titled(root, title)?;
    let (area, side) = with_side(&body);
    let Some(s) = snap else {
        let (mut chart, view) = map_chart(&area, map_box(rec).padded(0.03, 1.0))?;
        draw_bounds(&mut chart, &rec.bounds, &view)?;
        draw_landmarks(&mut chart, rec, &view, 6, false)?;
        note(&area, "no particle snapshot")?;
        legend(&side, &class_entries(rec, false), &run_info(rec))?;
        return Ok(());
    };
    let w = weights(s);
    let n = particle_count(s);
    let at = step_at(rec, s.step);
    let map = map_box(rec);
    let map_side = if map.is_empty() {
        1.0
    } else {
        (map.x.hi - map.x.lo).max(map.y.hi - map.y.lo)
    };
    let data = if whole_map {
        let mut bx = map;
        for i in stride(n, MAX_SCATTER) {
            bx.include(f(s.x[i]), f(s.y[i]));
        }
        bx.padded(0.03, 1.0)
    } else {
        let mut bx = cloud_box(s, &w);
        if let Some(r) = at {
            bx.include(f(r.truth.x), f(r.truth.y));
            bx.include(f(r.estimate.x), f(r.estimate.y));
        }
        if bx.is_empty() {
            bx = map;
        }
        bx.padded(0.15, (0.001 * map_side).max(0.02))
    };
    let (mut chart, view) = map_chart(&area, data)?;
    let grid = DensityGrid::new(s, &w, &view, density_cells(n));
    if grid.max > 0.0 {
        let (g, max) = (&grid, grid.max);
        chart.draw_series((0..g.ny).flat_map(|j| {
            (0..g.nx).filter_map(move |i| {
                let d = g.density[j * g.nx + i];
                (d > 0.0).then(|| {
                    let x0 = g.x0 + i as f64 * g.cell;
                    let y0 = g.y0 + j as f64 * g.cell;
                    Rectangle::new(
                        [(x0, y0), (x0 + g.cell, y0 + g.cell)],
                        cell_color(d / max).filled(),
                    )
                })
            })
        }))?;
    } else {
        note(&area, "no particle weight in view")?;
    }
    draw_bounds(&mut chart, &rec.bounds, &view)?;
    draw_landmarks(&mut chart, rec, &view, 6, false)?;
    let len = 1.5 * tick_len(&view);
    let mut entries = vec![entry(
        Glyph::Swatch(cell_color(0.7).to_rgba()),
        "particle density",
    )];
    if let Some(r) = at {
        draw_pose(&mut chart, &r.truth, TRUTH, len, &view)?;
        entries.push(entry(
            Glyph::Pose(TRUTH),
            format!("true pose, step {}", r.step),
        ));
        if !whole_map {
            draw_pose(&mut chart, &r.estimate, ESTIMATE, len, &view)?;
            entries.push(entry(Glyph::Pose(ESTIMATE), "estimate"));
        }
    }
    entries.extend(
        class_entries(rec, false)
            .into_iter()
            .filter(|_| rec.landmarks.iter().any(|l| in_view(&view, f(l.x), f(l.y)))),
    );
    let sum: f64 = w.iter().sum();
    let sum2: f64 = w.iter().map(|v| v * v).sum();
    let mut info = vec![
        format!("snapshot after step {}", s.step),
        format!("particles: {n}"),
    ];
    if sum2 > 0.0 {
        info.push(format!("N_eff (weights): {:.0}", sum * sum / sum2));
    }
    info.push(format!("cell: {} m", fmt_tick(grid.cell)));
    if let Some(r) = at {
        if r.position_error_m.is_finite() && !whole_map {
            info.push(format!("error: {} m", fmt_tick(f(r.position_error_m))));
        }
    }
    let y = legend(&side, &entries, &info)?;
    colorbar(&side, y, grid.max)?;
    Ok(())
}

/// Fig. 7: the last snapshot, zoomed to the cloud.
fn density_late<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rec: &RunRecord,
) -> DrawResult<(), DB> {
    let snap = rec.snapshots.last();
    let title = match snap {
        Some(s) => format!(
            "Fig. 7 — Particle density after step {} ({}, weighted)",
            s.step,
            particles(particle_count(s))
        ),
        None => "Fig. 7 — Particle density: no particle snapshot".to_string(),
    };
    density(root, rec, snap, false, &title)
}

/// Fig. 7b: the first snapshot over the whole map.
fn density_init<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rec: &RunRecord,
) -> DrawResult<(), DB> {
    let snap = rec.snapshots.first();
    let title = match snap {
        Some(s) => format!(
            "Fig. 7b — Particle density after initialisation ({})",
            particles(particle_count(s))
        ),
        None => "Fig. 7b — Particle density: no particle snapshot".to_string(),
    };
    density(root, rec, snap, true, &title)
}

/// Fig. 10: true path against the dead-reckoned one.
fn odometry_path<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rec: &RunRecord,
) -> DrawResult<(), DB> {
    let truth = path_of(&rec.steps, truth_of);
    let odo = path_of(&rec.steps, odometry_of);
    let drift = rec
        .steps
        .last()
        .map(|s| (f(s.odometry.x) - f(s.truth.x)).hypot(f(s.odometry.y) - f(s.truth.y)));
    let title = match drift {
        Some(d) if d.is_finite() => format!(
            "Fig. 10 — True vs dead-reckoned path (final odometry drift {} m)",
            fmt_tick(d)
        ),
        _ => "Fig. 10 — True vs dead-reckoned path".to_string(),
    };
    let body = titled(root, &title)?;
    let (area, side) = with_side(&body);
    let wps = waypoints(rec);
    let mut bx = map_box(rec);
    bx.include_all(&truth);
    bx.include_all(&odo);
    bx.include_all(&wps);
    let (mut chart, view) = map_chart(&area, bx.padded(0.03, 1.0))?;
    draw_bounds(&mut chart, &rec.bounds, &view)?;
    draw_landmarks(&mut chart, rec, &view, 5, false)?;
    draw_waypoints(&mut chart, &wps)?;
    draw_path(&mut chart, &truth, TRUTH, 2, false)?;
    draw_path(&mut chart, &odo, ODOMETRY, 2, true)?;
    let mut entries = vec![
        entry(Glyph::Line(TRUTH, 2), "true path"),
        entry(Glyph::Dashed(ODOMETRY, 2), "dead-reckoned path"),
    ];
    let len = tick_len(&view);
    if let (Some(first), Some(last)) = (rec.steps.first(), rec.steps.last()) {
        chart.draw_series(
            once(pose_xy(&first.truth))
                .filter(|&(x, y)| in_view(&view, x, y))
                .map(|p| Circle::new(p, 5, TRUTH.filled())),
        )?;
        draw_pose(&mut chart, &last.truth, TRUTH, len, &view)?;
        draw_pose(&mut chart, &last.odometry, ODOMETRY, len, &view)?;
        entries.push(entry(Glyph::Disc(TRUTH, 5), "start (true)"));
        entries.push(entry(Glyph::Pose(TRUTH), "final pose, true"));
        entries.push(entry(Glyph::Pose(ODOMETRY), "final pose, odometry"));
    } else {
        note(&area, "no steps recorded")?;
    }
    if !wps.is_empty() {
        entries.push(entry(
            Glyph::Square(WAYPOINT),
            format!("waypoints 1–{} in order", wps.len()),
        ));
    }
    entries.extend(class_entries(rec, false));
    legend(&side, &entries, &run_info(rec))?;
    Ok(())
}

/// Fig. 11: measured bearings over time, coloured by reported class.
fn bearings<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rec: &RunRecord,
) -> DrawResult<(), DB> {
    let dets = detections(rec);
    let body = titled(
        root,
        &format!(
            "Fig. 11 — Bearing measurements over time ({} detections)",
            dets.len()
        ),
    )?;
    let (area, side) = with_side(&body);
    let lim = bearing_limit(rec, &dets);
    let t = time_range(rec);
    let mut chart = ChartBuilder::on(&area)
        .margin(12)
        .margin_right(30)
        .x_label_area_size(58)
        .y_label_area_size(78)
        .build_cartesian_2d(t.clone(), -lim..lim)?;
    let (ft, fb) = (axis_fmt(&t), axis_fmt(&(-lim..lim)));
    mesh(&mut chart, "time (s)", "bearing relative to heading (deg)")
        .x_label_formatter(&ft)
        .y_label_formatter(&fb)
        .draw()?;
    let shown: Vec<usize> = stride(dets.len(), MAX_SCATTER / 2).collect();
    let faint = RGBColor(150, 150, 150).mix(0.6);
    chart.draw_series(
        shown
            .iter()
            .map(|&i| (dets[i].0, dets[i].3))
            .filter(|&(_, b)| b.is_finite())
            .map(|p| Circle::new(p, 1, faint.filled())),
    )?;
    let mut entries = Vec::new();
    for c in Class::ALL {
        let col = class_color(c);
        chart.draw_series(
            shown
                .iter()
                .map(|&i| dets[i])
                .filter(|d| d.2 == c)
                .map(|d| Circle::new((d.0, d.1), 2, col.filled())),
        )?;
        let n = dets.iter().filter(|d| d.2 == c).count();
        if n > 0 {
            entries.push(entry(
                Glyph::Disc(col, 4),
                format!("reported {} ({n})", class_name(c)),
            ));
        }
    }
    if !dets.is_empty() {
        entries.push(entry(Glyph::Dots(faint), "noise-free bearing"));
    }
    if draw_fov(&mut chart, rec, false, t)? {
        entries.push(entry(Glyph::Dashed(MUTED, 2), "field of view"));
    }
    if dets.is_empty() {
        note(&area, "no detections")?;
    }
    let mut info = run_info(rec);
    if shown.len() < dets.len() {
        info.push(format!("showing {} of {}", shown.len(), dets.len()));
    }
    legend(&side, &entries, &info)?;
    Ok(())
}

/// Fig. 12: position and heading error, and the effective sample size.
fn error<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, rec: &RunRecord) -> DrawResult<(), DB> {
    let body = titled(root, "Fig. 12 — Estimation error and effective sample size")?;
    let (area, side) = with_side(&body);
    let panels = area.split_evenly((3, 1));
    let t_range = time_range(rec);
    let light = RGBColor(120, 120, 120);
    let all = &rec.steps;
    let idx = line_indices(all.len());
    let t: Vec<f64> = idx.iter().map(|&i| all[i].t_s).collect();
    let series =
        |v: &dyn Fn(&StepRecord) -> f64| -> Vec<f64> { idx.iter().map(|&i| v(&all[i])).collect() };
    let positive = |v: f64| {
        if v.is_finite() && v > 0.0 {
            v
        } else {
            f64::NAN
        }
    };
    // Noisy series with many points read better thin.
    let jagged_px = if idx.len() <= 800 { 2 } else { 1 };

    // Position and heading error, both log scale (an error of metres
    // while lost and of millimetres once converged are both readable).
    let pos = series(&|s| positive(f(s.position_error_m)));
    let sig = series(&|s| positive((f(s.cov[0]) + f(s.cov[3])).sqrt()));
    let head = series(&|s| positive(wrap_deg(f(s.heading_error_rad)).abs()));
    let sig_th = series(&|s| positive(f(s.cov[5]).max(0.0).sqrt().to_degrees()));
    for (panel, err, sd, desc) in [
        (&panels[0], &pos, &sig, "position error (m)"),
        (&panels[1], &head, &sig_th, "|heading error| (deg)"),
    ] {
        let mut sp = Span::EMPTY;
        err.iter().chain(sd.iter()).for_each(|&v| sp.include(v));
        let (lo, hi) = if sp.is_empty() {
            (1e-3, 1.0)
        } else {
            let lo = 10f64.powf(sp.lo.log10().floor()).max(1e-9);
            let hi = 10f64.powf(sp.hi.log10().ceil());
            (lo, if hi > lo { hi } else { lo * 10.0 })
        };
        let mut chart = time_chart(
            panel,
            t_range.clone(),
            (lo..hi).log_scale(),
            desc,
            &tick,
            false,
        )?;
        draw_time_line(&mut chart, &t, sd, (light, 2), true)?;
        draw_time_line(&mut chart, &t, err, (TRUTH, jagged_px), false)?;
    }

    // Effective sample size.
    let n_particles = rec.snapshots.last().map(particle_count).filter(|&n| n > 0);
    let neff = series(&|s| f(s.n_eff));
    let mut ns = Span::EMPTY;
    neff.iter().for_each(|&v| ns.include(v));
    let top = ns.hi.max(n_particles.map_or(0.0, |n| n as f64)).max(1.0) * 1.08;
    {
        let fy = axis_fmt(&(0.0..top));
        let mut chart = time_chart(
            &panels[2],
            t_range.clone(),
            0.0..top,
            "N_eff (particles)",
            &fy,
            true,
        )?;
        if let Some(n) = n_particles {
            chart.draw_series(DashedLineSeries::new(
                vec![(t_range.start, n as f64), (t_range.end, n as f64)],
                8,
                5,
                light.stroke_width(2),
            ))?;
        }
        draw_time_line(&mut chart, &t, &neff, (ESTIMATE, jagged_px), false)?;
        // Resampling steps as a rug of ticks along the bottom.
        let rug = top * 0.05;
        chart.draw_series(
            stride(all.len(), 5_000)
                .map(|i| &all[i])
                .filter(|s| s.resampled && s.t_s.is_finite())
                .map(|s| {
                    PathElement::new(vec![(s.t_s, 0.0), (s.t_s, rug)], ODOMETRY.stroke_width(1))
                }),
        )?;
    }
    if rec.steps.is_empty() {
        note(&panels[1], "no steps recorded")?;
    }

    let entries = vec![
        entry(Glyph::Line(TRUTH, 2), "error"),
        entry(Glyph::Dashed(light, 2), "filter σ (1 std. dev.)"),
        entry(Glyph::Line(ESTIMATE, 2), "N_eff"),
        entry(Glyph::Dashed(light, 2), "particle count"),
        entry(Glyph::Rug(ODOMETRY), "resampled (ticks)"),
    ];
    let mut info = run_info(rec);
    let finite = |it: &mut dyn Iterator<Item = f64>| -> Option<f64> {
        let (mut s, mut n) = (0.0, 0usize);
        for v in it.filter(|v| v.is_finite()) {
            s += v;
            n += 1;
        }
        (n > 0).then(|| s / n as f64)
    };
    if let Some(ms) = finite(&mut rec.steps.iter().map(|s| f(s.position_error_m).powi(2))) {
        info.push(format!("RMS pos. error: {} m", fmt_tick(ms.sqrt())));
    }
    if let Some(ms) = finite(&mut rec.steps.iter().map(|s| f(s.heading_error_rad).powi(2))) {
        info.push(format!("RMS heading err.: {:.2}°", ms.sqrt().to_degrees()));
    }
    if let Some(m) = finite(&mut rec.steps.iter().map(|s| f(s.n_eff))) {
        info.push(format!("mean N_eff: {m:.0}"));
    }
    let n_res = rec.steps.iter().filter(|s| s.resampled).count();
    info.push(format!("resampled: {n_res} steps"));
    legend(&side, &entries, &info)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::data::Box2;
    use super::*;

    #[test]
    fn plots_heat_ramp_ends() {
        assert_eq!(heat(0.0), RGBColor(255, 255, 229));
        assert_eq!(heat(1.0), RGBColor(120, 40, 4));
        assert_eq!(heat(f64::NAN), heat(0.0));
    }

    #[test]
    fn plots_figure_names_unique() {
        let mut sorted = NAMES.to_vec();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), COUNT);
        assert!(NAMES
            .iter()
            .all(|n| n.starts_with("fig") && n.ends_with(".png")));
        assert_eq!(all::<BitMapBackend<'static>>().len(), NAMES.len());
    }

    #[test]
    fn plots_empty_box_pads_to_unit_square() {
        // `Box2::EMPTY` pads to the unit square instead of failing.
        assert_eq!(Box2::EMPTY.padded(0.1, 1.0), (-1.0..1.0, -1.0..1.0));
    }
}
