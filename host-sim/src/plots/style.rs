//! The look shared by every figure: colours, fonts, the title bar and the
//! legend panel beside each chart.

use firmware::map::Class;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::FONT_FAMILY;

/// A drawing result for backend `DB`.
pub(crate) type DrawResult<T, DB> =
    Result<T, DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// True pose and path.
pub(crate) const TRUTH: RGBColor = RGBColor(0, 0, 0);
/// The filter's estimate.
pub(crate) const ESTIMATE: RGBColor = RGBColor(0, 150, 60);
/// Dead-reckoned odometry.
pub(crate) const ODOMETRY: RGBColor = RGBColor(150, 60, 180);
/// Waypoints and goals.
pub(crate) const WAYPOINT: RGBColor = RGBColor(230, 120, 0);
/// Map bounds.
pub(crate) const BOUNDS: RGBColor = RGBColor(60, 60, 60);
/// Secondary text and reference lines.
pub(crate) const MUTED: RGBColor = RGBColor(110, 110, 110);
/// Grid lines.
pub(crate) const GRID: RGBColor = RGBColor(228, 228, 228);

// Sizes are even on purpose: plotters' ab_glyph renderer rounds glyph
// offsets of odd sizes inconsistently, which lifts '.' and ',' by a pixel.

/// Title text size, pixels.
pub(crate) const TITLE_PX: u32 = 26;
/// Axis description size, pixels.
pub(crate) const AXIS_PX: u32 = 18;
/// Tick label size, pixels.
pub(crate) const TICK_PX: u32 = 16;
/// Legend text size, pixels.
pub(crate) const LEGEND_PX: u32 = 16;
/// Width of the legend panel right of a chart, pixels.
pub(crate) const SIDE_PX: u32 = 230;

/// The colour a landmark of `class` is drawn in (the seed's red, blue,
/// cyan; cyan darkened a little to show on white).
pub(crate) fn class_color(class: Class) -> RGBColor {
    match class {
        Class::Red => RGBColor(225, 20, 20),
        Class::Blue => RGBColor(20, 40, 225),
        Class::Cyan => RGBColor(0, 190, 215),
    }
}

/// The class's name for legends.
pub(crate) fn class_name(class: Class) -> &'static str {
    match class {
        Class::Red => "red",
        Class::Blue => "blue",
        Class::Cyan => "cyan",
    }
}

/// The bundled font at `px` pixels.
pub(crate) fn font(px: u32) -> TextStyle<'static> {
    TextStyle::from((FONT_FAMILY, px).into_font())
}

/// The bundled font at `px` pixels in `color`.
pub(crate) fn font_in(px: u32, color: RGBColor) -> TextStyle<'static> {
    let mut style = font(px);
    style.color = color.to_backend_color();
    style
}

/// Draws `text` as the figure title and returns the area below it.
pub(crate) fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    text: &str,
) -> DrawResult<DrawingArea<DB, Shift>, DB> {
    let body = root.titled(text, font(TITLE_PX))?;
    Ok(body.margin(4, 0, 0, 0))
}

/// Splits a body into the chart (left) and the legend panel (right).
pub(crate) fn with_side<DB: DrawingBackend>(
    body: &DrawingArea<DB, Shift>,
) -> (DrawingArea<DB, Shift>, DrawingArea<DB, Shift>) {
    let (w, _) = body.dim_in_pixel();
    body.split_horizontally(w.saturating_sub(SIDE_PX))
}

/// Writes `text` centred in `area` in muted grey (for "no data").
pub(crate) fn note<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
) -> DrawResult<(), DB> {
    let (w, h) = area.dim_in_pixel();
    let style = font_in(22, MUTED).pos(Pos::new(HPos::Center, VPos::Center));
    area.draw(&Text::new(
        text.to_string(),
        ((w / 2) as i32, (h / 2) as i32),
        style,
    ))
}

/// How a legend entry is drawn.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Glyph {
    /// A filled circle with a dark rim, radius in pixels.
    Disc(RGBColor, i32),
    /// A small dot cluster (particles).
    Dots(RGBAColor),
    /// A solid line, width in pixels.
    Line(RGBColor, u32),
    /// A dashed line, width in pixels.
    Dashed(RGBColor, u32),
    /// A filled square (a band or a bar).
    Swatch(RGBAColor),
    /// A hollow square (a waypoint).
    Square(RGBColor),
    /// A pose: circle with a heading tick.
    Pose(RGBColor),
    /// A row of short vertical ticks (events along a time axis).
    Rug(RGBColor),
}

/// One legend row.
#[derive(Clone, Debug)]
pub(crate) struct Entry {
    /// Its mark.
    pub glyph: Glyph,
    /// Its text.
    pub label: String,
}

/// A legend row.
pub(crate) fn entry(glyph: Glyph, label: impl Into<String>) -> Entry {
    Entry {
        glyph,
        label: label.into(),
    }
}

/// Draws the legend panel: a framed list of entries, then plain info
/// lines (mode, seed, counts) below it. Returns the y pixel below the
/// last line.
pub(crate) fn legend<DB: DrawingBackend>(
    side: &DrawingArea<DB, Shift>,
    entries: &[Entry],
    info: &[String],
) -> DrawResult<i32, DB> {
    const ROW: i32 = 26;
    let (w, _) = side.dim_in_pixel();
    let (x0, mut y) = (8, 14);
    if !entries.is_empty() {
        let h = ROW * entries.len() as i32 + 10;
        side.draw(&Rectangle::new(
            [(x0 - 4, y - 6), (w as i32 - 6, y + h - 6)],
            RGBColor(170, 170, 170).stroke_width(1),
        ))?;
        y += 8;
        let text = font(LEGEND_PX).pos(Pos::new(HPos::Left, VPos::Center));
        for e in entries {
            draw_glyph(side, e.glyph, (x0 + 16, y))?;
            side.draw(&Text::new(e.label.clone(), (x0 + 38, y), text.clone()))?;
            y += ROW;
        }
        y += 12;
    }
    let text = font_in(LEGEND_PX - 2, RGBColor(70, 70, 70)).pos(Pos::new(HPos::Left, VPos::Center));
    for line in info {
        side.draw(&Text::new(line.clone(), (x0, y), text.clone()))?;
        y += ROW - 4;
    }
    Ok(y)
}

/// Draws `glyph` centred at pixel `c` of `area`.
pub(crate) fn draw_glyph<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    glyph: Glyph,
    c: (i32, i32),
) -> DrawResult<(), DB> {
    let (x, y) = c;
    match glyph {
        Glyph::Disc(col, r) => {
            area.draw(&Circle::new(c, r, col.filled()))?;
            area.draw(&Circle::new(c, r, RGBColor(40, 40, 40).stroke_width(1)))
        }
        Glyph::Dots(col) => {
            for (dx, dy) in [(-8, -3), (-3, 4), (2, -4), (6, 3), (9, -1), (-6, 2), (0, 0)] {
                area.draw(&Circle::new((x + dx, y + dy), 2, col.filled()))?;
            }
            Ok(())
        }
        Glyph::Line(col, wd) => area.draw(&PathElement::new(
            vec![(x - 13, y), (x + 13, y)],
            col.stroke_width(wd),
        )),
        Glyph::Dashed(col, wd) => {
            for x1 in [x - 13, x - 3, x + 7] {
                area.draw(&PathElement::new(
                    vec![(x1, y), (x1 + 6, y)],
                    col.stroke_width(wd),
                ))?;
            }
            Ok(())
        }
        Glyph::Swatch(col) => area.draw(&Rectangle::new(
            [(x - 12, y - 7), (x + 12, y + 7)],
            col.filled(),
        )),
        Glyph::Square(col) => area.draw(&Rectangle::new(
            [(x - 6, y - 6), (x + 6, y + 6)],
            col.stroke_width(2),
        )),
        Glyph::Rug(col) => {
            for dx in [-10, -5, -3, 2, 8, 11] {
                area.draw(&PathElement::new(
                    vec![(x + dx, y + 6), (x + dx, y - 4)],
                    col.stroke_width(1),
                ))?;
            }
            Ok(())
        }
        Glyph::Pose(col) => {
            area.draw(&Circle::new(c, 6, col.stroke_width(2)))?;
            area.draw(&PathElement::new(
                vec![(x, y), (x + 14, y)],
                col.stroke_width(2),
            ))
        }
    }
}

/// The shared mesh style: light grid, units on the axes.
pub(crate) fn mesh<'a, 'b, DB, X, Y>(
    chart: &'b mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    x_desc: &str,
    y_desc: &str,
) -> plotters::chart::MeshStyle<'a, 'b, X, Y, DB>
where
    DB: DrawingBackend,
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>
        + plotters::coord::ranged1d::ValueFormatter<f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>
        + plotters::coord::ranged1d::ValueFormatter<f64>,
{
    let mut m = chart.configure_mesh();
    m.x_desc(x_desc)
        .y_desc(y_desc)
        .axis_desc_style(font(AXIS_PX))
        .label_style(font(TICK_PX))
        .max_light_lines(4)
        .light_line_style(GRID.mix(0.6))
        .bold_line_style(GRID)
        .axis_style(RGBColor(90, 90, 90));
    m
}
