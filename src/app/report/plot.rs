//! Drawing: decimation of long series for the screen, panels of lines and bands, the
//! level strip.

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::FONT;
use crate::estimation::health::Level;

/// Min and max of `y` per column of `t` (`columns` equal spans over the range of `t`),
/// in time order: the drawn line covers every extreme of the data. Non-finite values
/// are left out.
pub fn decimate(t: &[f64], y: &[f64], columns: usize) -> Vec<(f64, f64)> {
    let n = t.len().min(y.len());
    if n <= 2 * columns.max(1) {
        return t
            .iter()
            .zip(y)
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .map(|(&a, &b)| (a, b))
            .collect();
    }
    let (lo, hi) = (t[0], t[n - 1]);
    let span = (hi - lo).max(f64::MIN_POSITIVE);
    let mut out = Vec::with_capacity(4 * columns);
    let mut i = 0;
    while i < n {
        let col = (((t[i] - lo) / span * columns as f64) as usize).min(columns - 1);
        let mut min = (f64::INFINITY, 0.0);
        let mut max = (f64::NEG_INFINITY, 0.0);
        while i < n && (((t[i] - lo) / span * columns as f64) as usize).min(columns - 1) == col {
            let v = y[i];
            if v.is_finite() {
                if v < min.0 {
                    min = (v, t[i]);
                }
                if v > max.0 {
                    max = (v, t[i]);
                }
            }
            i += 1;
        }
        if min.0.is_finite() {
            if min.1 <= max.1 {
                out.push((min.1, min.0));
                out.push((max.1, max.0));
            } else {
                out.push((max.1, max.0));
                out.push((min.1, min.0));
            }
        }
    }
    out
}

/// A band `lo..hi` decimated: per column the lowest `lo` and highest `hi`, as the
/// polygon of the upper edge then the lower edge reversed.
pub(crate) fn band(t: &[f64], lo: &[f64], hi: &[f64], columns: usize) -> Vec<(f64, f64)> {
    let up = envelope(t, hi, columns, f64::max);
    let mut down = envelope(t, lo, columns, f64::min);
    down.reverse();
    let mut poly = up;
    poly.extend(down);
    poly
}

fn envelope(t: &[f64], y: &[f64], columns: usize, pick: fn(f64, f64) -> f64) -> Vec<(f64, f64)> {
    let n = t.len().min(y.len());
    if n == 0 {
        return Vec::new();
    }
    let (lo, hi) = (t[0], t[n - 1]);
    let span = (hi - lo).max(f64::MIN_POSITIVE);
    let mut cols: Vec<Option<(f64, f64)>> = vec![None; columns.max(1)];
    for i in 0..n {
        if !y[i].is_finite() {
            continue;
        }
        let c = (((t[i] - lo) / span * columns as f64) as usize).min(columns - 1);
        cols[c] = Some(match cols[c] {
            None => (t[i], y[i]),
            Some((tt, v)) => (tt, pick(v, y[i])),
        });
    }
    cols.into_iter().flatten().collect()
}

// ---------------------------------------------------------------------------------------
// drawing

pub(crate) type DrawResult<DB> =
    Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A line: label, colour, points (already scaled and decimated), dashed.
pub(crate) struct Line {
    pub(crate) label: String,
    pub(crate) color: RGBColor,
    pub(crate) points: Vec<(f64, f64)>,
    pub(crate) width: u32,
    /// Each point marked (a series of a few points: a ledger's flights).
    pub(crate) markers: bool,
}

/// A filled band: label, colour, polygon.
pub(crate) struct Band {
    pub(crate) label: String,
    pub(crate) color: RGBColor,
    pub(crate) polygon: Vec<(f64, f64)>,
}

/// One panel.
pub(crate) struct Panel {
    pub(crate) title: String,
    pub(crate) x_label: String,
    pub(crate) y_label: String,
    /// y values are log10 of the quantity; labels show the quantity.
    pub(crate) log_y: bool,
    pub(crate) lines: Vec<Line>,
    pub(crate) bands: Vec<Band>,
    pub(crate) note: Option<String>,
    /// Show a tick within 1e-9 of the axis span of zero as "0" (a tick at zero comes
    /// out as e.g. -5.6e-17). Off in the paper's figures, which stay as they were.
    pub(crate) snap_zero: bool,
}

impl Panel {
    /// An empty linear panel.
    pub(crate) fn new(title: String, x_label: &str, y_label: &str) -> Self {
        Panel {
            title,
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            log_y: false,
            lines: Vec::new(),
            bands: Vec::new(),
            note: None,
            snap_zero: false,
        }
    }
}

pub(crate) const BLUE: RGBColor = RGBColor(31, 119, 180);
pub(crate) const ORANGE: RGBColor = RGBColor(230, 120, 20);
pub(crate) const GREEN_: RGBColor = RGBColor(44, 160, 44);
pub(crate) const GREY: RGBColor = RGBColor(90, 90, 90);
pub(crate) const RED_: RGBColor = RGBColor(214, 39, 40);
pub(crate) const PURPLE: RGBColor = RGBColor(148, 103, 189);

fn range(panel: &Panel, x_max: f64) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    let pts = panel
        .lines
        .iter()
        .flat_map(|l| &l.points)
        .chain(panel.bands.iter().flat_map(|b| &b.polygon));
    for &(_, y) in pts {
        if y.is_finite() {
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(if panel.log_y { 0.1 } else { 1e-12 });
    (0.0..x_max.max(1e-9), (lo - pad)..(hi + pad))
}

fn fmt_tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

pub(crate) fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel,
    x_max: f64,
) -> DrawResult<DB> {
    let (xr, yr) = range(p, x_max);
    let zero = if p.snap_zero {
        (yr.end - yr.start).abs() * 1e-9
    } else {
        0.0
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FONT, 20))
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(xr, yr)?;
    let log = p.log_y;
    let y_fmt = move |v: &f64| {
        if log {
            fmt_tick(10f64.powf(*v))
        } else if v.abs() < zero {
            fmt_tick(0.0)
        } else {
            fmt_tick(*v)
        }
    };
    chart
        .configure_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .x_label_formatter(&|v| fmt_tick(*v))
        .y_label_formatter(&y_fmt)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for b in &p.bands {
        let c = b.color;
        chart
            .draw_series(std::iter::once(Polygon::new(
                b.polygon.clone(),
                c.mix(0.25).filled(),
            )))?
            .label(&b.label)
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 6), (x + 20, y + 6)], c.mix(0.25).filled())
            });
    }
    for l in &p.lines {
        let c = l.color;
        let w = l.width;
        chart
            .draw_series(LineSeries::new(l.points.iter().copied(), c.stroke_width(w)))?
            .label(&l.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        if l.markers {
            chart.draw_series(
                l.points
                    .iter()
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .map(|&pt| Circle::new(pt, 3 + w, c.filled())),
            )?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    if let Some(n) = &p.note {
        area.draw(&Text::new(
            n.clone(),
            (90, i32::try_from(area.dim_in_pixel().1).unwrap_or(0) - 80),
            (FONT, 15).into_font().color(&RED_),
        ))?;
    }
    Ok(())
}

/// The health level as a coloured band over time (OK green, WARN yellow, ERROR red,
/// STALE grey), one rectangle per run of equal level.
pub(super) fn draw_levels<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    t: &[f64],
    level: &[u8],
    x_max: f64,
    x_label: &str,
) -> DrawResult<DB> {
    let mut chart = level_chart(area, "health level", x_max, 1.0, x_label)?;
    chart.draw_series(level_runs(t, level, x_max, (0.0, 1.0)))?;
    for level in Level::ALL {
        let c = level_colour(level.as_u8());
        chart
            .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())?
            .label(level.name())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], c.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 13))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// `t / s` elementwise (seconds to the plot's time unit).
pub(super) fn scaled(t: &[f64], s: f64) -> Vec<f64> {
    t.iter().map(|v| v / s).collect()
}

/// A chart for health levels: time on x (0..x_max), rows 0..y_max without a y axis.
fn level_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x_max: f64,
    y_max: f64,
    x_label: &str,
) -> Result<LevelChart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 18))
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..x_max.max(1e-9), 0.0..y_max)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(0)
        .x_desc(x_label)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .x_label_formatter(&|v| fmt_tick(*v))
        .draw()?;
    Ok(chart)
}

type LevelChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// One rectangle per run of equal level between heights `y.0` and `y.1`, the last run
/// to `x_max`.
fn level_runs(t: &[f64], level: &[u8], x_max: f64, y: (f64, f64)) -> Vec<Rectangle<(f64, f64)>> {
    let n = t.len().min(level.len());
    let mut runs = Vec::new();
    let mut i = 0;
    while i < n {
        let (l, start) = (level[i], t[i]);
        while i < n && level[i] == l {
            i += 1;
        }
        let end = t.get(i).copied().unwrap_or(x_max);
        runs.push(Rectangle::new(
            [(start, y.0), (end, y.1)],
            level_colour(l).filled(),
        ));
    }
    runs
}

/// Colour of a health level (OK green, WARN yellow, ERROR red, STALE grey).
fn level_colour(l: u8) -> RGBColor {
    match l {
        0 => RGBColor(60, 170, 60),
        1 => RGBColor(240, 200, 40),
        2 => RGBColor(214, 39, 40),
        _ => RGBColor(150, 150, 150),
    }
}

/// Several health levels over time in one chart, one band each (the first on top),
/// each named inside its band, the colours named in the caption (a legend would cover
/// the bands); one rectangle per run of equal level.
pub(super) fn draw_level_rows<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rows: &[(String, Vec<u8>)],
    t: &[f64],
    x_max: f64,
    x_label: &str,
) -> DrawResult<DB> {
    let n = rows.len();
    let mut chart = level_chart(
        area,
        "health level (OK green, WARN yellow, ERROR red, STALE grey)",
        x_max,
        n as f64,
        x_label,
    )?;
    for (r, (name, level)) in rows.iter().enumerate() {
        // Row 0 on top; a thin gap between the bands.
        let (y0, y1) = ((n - 1 - r) as f64 + 0.08, (n - r) as f64 - 0.08);
        chart.draw_series(level_runs(t, level, x_max, (y0, y1)))?;
        chart.draw_series(std::iter::once(Text::new(
            name.clone(),
            (x_max * 0.01, (y0 + y1) / 2.0),
            (FONT, 15)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Center)),
        )))?;
    }
    Ok(())
}
