//! The wheel-speed loop's step responses (`host-sim wheel-step`): one wheel
//! of `robot.toml`'s robot, its speed and duty over time, without and with
//! a load step.

use std::path::Path;

use plotters::prelude::*;

use super::chart::{axis_fmt, time_chart};
use super::stroke::stroke;
use super::style::*;
use super::{ensure_font, DrawError, PlotError, FIGURE_SIZE_PX};
use crate::world::motor::StepResponse;

/// The response without load.
const FREE: RGBColor = RGBColor(20, 40, 225);
/// The response with the load step.
const LOADED: RGBColor = RGBColor(225, 20, 20);

/// Writes the figure of `free` (no load) and `loaded` (with its load step)
/// into the PNG file `path`; `info` goes under the legend.
pub fn write_step_figure(
    path: &Path,
    free: &StepResponse,
    loaded: &StepResponse,
    info: &[String],
) -> Result<(), PlotError> {
    ensure_font()?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| PlotError::CreateDir {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    draw(path, free, loaded, info).map_err(|source| PlotError::Draw {
        path: path.to_path_buf(),
        source,
    })
}

fn draw(
    path: &Path,
    free: &StepResponse,
    loaded: &StepResponse,
    info: &[String],
) -> Result<(), DrawError> {
    let root = BitMapBackend::new(path, FIGURE_SIZE_PX).into_drawing_area();
    root.fill(&WHITE)?;
    let body = titled(
        &root,
        "Wheel-speed loop: step response, without and with a load step",
    )?;
    let (area, side) = with_side(&body);
    let (top, bottom) = area.split_vertically(area.dim_in_pixel().1 * 3 / 5);
    let end = free
        .samples
        .iter()
        .chain(&loaded.samples)
        .map(|s| s.t_s)
        .fold(1.0f64, f64::max);
    let t = 0.0..end;
    let target = free.spec.target_mps;
    let vmax = free
        .samples
        .iter()
        .chain(&loaded.samples)
        .map(|s| s.speed_mps)
        .fold(target, f64::max);
    let v_range = 0.0..(1.15 * vmax);
    let fv = axis_fmt(&v_range);
    let mut speed = time_chart(&top, t.clone(), v_range, "wheel speed (m/s)", &fv, false)?;
    // The ±2 % band around the set-point.
    let band = 0.02 * target;
    speed.draw_series(std::iter::once(Rectangle::new(
        [(0.0, target - band), (end, target + band)],
        RGBAColor(0, 150, 60, 0.15).filled(),
    )))?;
    let set: Vec<(f64, f64)> = vec![(0.0, target), (end, target)];
    stroke(&speed, &set, MUTED.to_rgba(), 1, true)?;
    for (r, color) in [(free, FREE), (loaded, LOADED)] {
        let pts: Vec<(f64, f64)> = r.samples.iter().map(|s| (s.t_s, s.speed_mps)).collect();
        stroke(&speed, &pts, color.to_rgba(), 2, false)?;
    }
    let measured: Vec<(f64, f64)> = loaded
        .samples
        .iter()
        .map(|s| (s.t_s, s.measured_mps))
        .collect();
    stroke(&speed, &measured, LOADED.mix(0.45), 1, false)?;
    if let Some(at) = loaded.spec.load_at_s {
        stroke(
            &speed,
            &[(at, 0.0), (at, 1.15 * vmax)],
            WAYPOINT.to_rgba(),
            1,
            true,
        )?;
    }
    let d_range = -0.05..1.05;
    let fd = axis_fmt(&d_range);
    let duty = time_chart(&bottom, t, d_range, "duty", &fd, true)?;
    for (r, color) in [(free, FREE), (loaded, LOADED)] {
        let pts: Vec<(f64, f64)> = r.samples.iter().map(|s| (s.t_s, s.duty)).collect();
        stroke(&duty, &pts, color.to_rgba(), 2, false)?;
    }
    let entries = [
        entry(Glyph::Dashed(MUTED, 1), "set-point"),
        entry(Glyph::Swatch(RGBAColor(0, 150, 60, 0.15)), "±2 % band"),
        entry(Glyph::Line(FREE, 2), "no load (under red"),
        entry(Glyph::Line(WHITE, 1), "  until the load)"),
        entry(Glyph::Line(LOADED, 2), "load step"),
        entry(Glyph::Line(RGBColor(240, 160, 160), 1), "measured (load)"),
        entry(Glyph::Dashed(WAYPOINT, 1), "load applied"),
    ];
    legend(&side, &entries, info)?;
    root.present()
}
