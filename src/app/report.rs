//! `report`: figures (PNG and SVG) and an `index.html` summary from a results bag
//! written by `replay` (ideally with `--with-nominal`).
//!
//! Per channel: the tilt `delta` and its estimates (estimator and plain nominal filter,
//! the paper's Figs. 3 and 5); the estimation error with its +-3 sigma band (Figs. 4
//! and 6) when `/sim/truth` is present, else the normalised innovations; the
//! identified `tau_w` and `sigma_w` with their 95 % intervals; the GLR and block-NIS
//! statistics with their thresholds and the health level over time.
//!
//! Statistics use every message; only drawing is decimated (min and max per pixel
//! column), so a many-hour bag draws in about a second. Text is drawn with DejaVu Sans
//! shipped in the `dejavu` crate: no system fonts are needed.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use rayon::prelude::*;

use crate::estimation::units::DEG_PER_HOUR;
use crate::io::bag::{BagError, BagReader};
use crate::io::msgs::{self, InsHealth, NominalEstimate, SimTruth};
use crate::io::topics::{
    NOMINAL as NOMINAL_TOPIC, STATE_IN_BAG as STATE_TOPIC, TRUTH as TRUTH_TOPIC,
};

/// Radians to arc seconds.
const ARCSEC_PER_RAD: f64 = 180.0 / std::f64::consts::PI * 3600.0;
/// Figure size, px.
const SIZE: (u32, u32) = (1400, 800);
/// Plot columns that decimation keeps per figure panel (about the pixel width).
const COLUMNS: usize = 1400;
/// Font family registered for the bitmap backend.
const FONT: &str = "sans-serif";
/// Channel names.
const AXES: [&str; 2] = ["east", "north"];

/// Errors of [`report`].
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The results bag cannot be read.
    #[error("cannot read results bag: {0}")]
    Open(BagError),
    /// The bag has no `/ins_health/state` message.
    #[error(
        "{file}: no decodable {STATE_TOPIC} message; is this the output of `ins-health replay`? \
         Run `ins-health replay INPUT --output RESULTS --with-nominal` first"
    )]
    NoStates {
        /// The bag.
        file: PathBuf,
    },
    /// The output cannot be written.
    #[error("cannot write {path}: {message}")]
    Write {
        /// File or directory.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl ReportError {
    /// Process exit code: 1 for an unreadable or unsuitable bag, 3 when the output
    /// cannot be written.
    pub fn exit_code(&self) -> u8 {
        match self {
            ReportError::Open(_) | ReportError::NoStates { .. } => 1,
            ReportError::Write { .. } => 3,
        }
    }
}

/// What [`report`] wrote.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReportSummary {
    /// The `index.html`.
    pub index: PathBuf,
    /// Every figure written (PNG and SVG).
    pub figures: Vec<PathBuf>,
    /// State messages used.
    pub states: usize,
    /// Nominal filter messages used.
    pub nominal: usize,
    /// Truth messages used.
    pub truth: usize,
    /// Undecodable messages skipped.
    pub skipped: usize,
    /// Wall time, s.
    pub elapsed_s: f64,
}

/// One channel's time series (all messages, SI except where noted).
#[derive(Debug, Default, Clone)]
struct Chan {
    delta: Vec<f64>,
    delta_sd: Vec<f64>,
    nu: Vec<f64>,
    tau: [Vec<f64>; 3],
    sigma_dh: [Vec<f64>; 3],
    glr: Vec<f64>,
    nis: Vec<f64>,
    level: Vec<u8>,
}

#[derive(Debug, Default, Clone)]
struct Nominal {
    t: Vec<f64>,
    delta: Vec<f64>,
    delta_sd: Vec<f64>,
    nu: Vec<f64>,
    stamp: Vec<i64>,
}

#[derive(Debug, Default, Clone)]
struct Data {
    t: Vec<f64>,
    stamp: Vec<i64>,
    ch: [Chan; 2],
    nominal: [Nominal; 2],
    truth: [HashMap<i64, f64>; 2],
    true_model: Option<[(f64, f64); 2]>,
    last: InsHealth,
    hours: bool,
    truth_count: usize,
    nominal_count: usize,
    skipped: usize,
}

impl Data {
    fn load(path: &Path) -> Result<Self, ReportError> {
        let reader = BagReader::open_recover(path).map_err(ReportError::Open)?;
        let mut d = Data::default();
        let mut t0: Option<i64> = None;
        for m in reader.messages() {
            match &*m.topic {
                STATE_TOPIC => {
                    let Ok(h) = msgs::decode_cdr::<InsHealth>(&m.data) else {
                        d.skipped += 1;
                        continue;
                    };
                    if h.channels.len() < 2 {
                        d.skipped += 1;
                        continue;
                    }
                    let stamp = h.header.stamp.as_nanos();
                    let t0 = *t0.get_or_insert(stamp);
                    d.t.push(crate::estimation::units::ns_to_s(stamp - t0));
                    d.stamp.push(stamp);
                    for (c, s) in d.ch.iter_mut().zip(&h.channels) {
                        c.delta.push(s.state[1]);
                        c.delta_sd.push(s.covariance[5].max(0.0).sqrt());
                        c.nu.push(s.innovation / s.innovation_sigma);
                        for (v, x) in c.tau.iter_mut().zip([s.tau_w, s.tau_w_lo, s.tau_w_hi]) {
                            v.push(x);
                        }
                        for (v, x) in
                            c.sigma_dh
                                .iter_mut()
                                .zip([s.sigma_w, s.sigma_w_lo, s.sigma_w_hi])
                        {
                            v.push(x / DEG_PER_HOUR);
                        }
                        c.glr.push(s.glr);
                        c.nis.push(s.nis_block);
                        c.level.push(s.level);
                    }
                    d.last = h;
                }
                NOMINAL_TOPIC => {
                    let Ok(n) = msgs::decode_cdr::<NominalEstimate>(&m.data) else {
                        d.skipped += 1;
                        continue;
                    };
                    d.nominal_count += 1;
                    let stamp = n.header.stamp.as_nanos();
                    for (c, s) in d.nominal.iter_mut().zip(&n.channels) {
                        c.stamp.push(stamp);
                        c.delta.push(s.state[1]);
                        c.delta_sd.push(s.covariance[5].max(0.0).sqrt());
                        c.nu.push(s.innovation / s.innovation_sigma);
                    }
                }
                TRUTH_TOPIC => {
                    let Ok(tr) = msgs::decode_cdr::<SimTruth>(&m.data) else {
                        d.skipped += 1;
                        continue;
                    };
                    d.truth_count += 1;
                    let stamp = tr.header.stamp.as_nanos();
                    for (c, s) in d.truth.iter_mut().zip(&tr.channels) {
                        c.insert(stamp, s.state[1]);
                    }
                    if let [e, n, ..] = tr.channels.as_slice() {
                        d.true_model = Some([
                            (e.tau_w, e.sigma_w / DEG_PER_HOUR),
                            (n.tau_w, n.sigma_w / DEG_PER_HOUR),
                        ]);
                    }
                }
                _ => {}
            }
        }
        let Some(t0) = t0 else {
            return Err(ReportError::NoStates {
                file: path.to_path_buf(),
            });
        };
        for n in &mut d.nominal {
            n.t = n
                .stamp
                .iter()
                .map(|&s| crate::estimation::units::ns_to_s(s - t0))
                .collect();
        }
        d.hours = d.t.last().is_some_and(|&t| t > 3.0 * 3600.0);
        Ok(d)
    }

    fn time_unit(&self) -> (&'static str, f64) {
        if self.hours {
            ("time from start (h)", 3600.0)
        } else {
            ("time from start (min)", 60.0)
        }
    }

    fn has_truth(&self) -> bool {
        self.truth_count > 0
    }

    fn has_nominal(&self) -> bool {
        self.nominal_count > 0
    }
}

// ---------------------------------------------------------------------------------------
// decimation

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
fn band(t: &[f64], lo: &[f64], hi: &[f64], columns: usize) -> Vec<(f64, f64)> {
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

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A line: label, colour, points (already scaled and decimated), dashed.
struct Line {
    label: String,
    color: RGBColor,
    points: Vec<(f64, f64)>,
    width: u32,
}

/// A filled band: label, colour, polygon.
struct Band {
    label: String,
    color: RGBColor,
    polygon: Vec<(f64, f64)>,
}

/// One panel.
struct Panel {
    title: String,
    x_label: String,
    y_label: String,
    /// y values are log10 of the quantity; labels show the quantity.
    log_y: bool,
    lines: Vec<Line>,
    bands: Vec<Band>,
    note: Option<String>,
}

const BLUE: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(230, 120, 20);
const GREEN_: RGBColor = RGBColor(44, 160, 44);
const GREY: RGBColor = RGBColor(90, 90, 90);
const RED_: RGBColor = RGBColor(214, 39, 40);
const PURPLE: RGBColor = RGBColor(148, 103, 189);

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

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel,
    x_max: f64,
) -> DrawResult<DB> {
    let (xr, yr) = range(p, x_max);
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
fn draw_levels<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    t: &[f64],
    level: &[u8],
    x_max: f64,
    x_label: &str,
) -> DrawResult<DB> {
    let mut chart = ChartBuilder::on(area)
        .caption("health level", (FONT, 18))
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..x_max.max(1e-9), 0.0..1.0)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(0)
        .x_desc(x_label)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .x_label_formatter(&|v| fmt_tick(*v))
        .draw()?;
    let colour = |l: u8| match l {
        0 => RGBColor(60, 170, 60),
        1 => RGBColor(240, 200, 40),
        2 => RGBColor(214, 39, 40),
        _ => RGBColor(150, 150, 150),
    };
    let mut runs = Vec::new();
    let mut i = 0;
    while i < t.len().min(level.len()) {
        let l = level[i];
        let start = t[i];
        while i < t.len() && level[i] == l {
            i += 1;
        }
        let end = t.get(i).copied().unwrap_or(x_max);
        runs.push(Rectangle::new(
            [(start, 0.0), (end, 1.0)],
            colour(l).filled(),
        ));
    }
    chart.draw_series(runs)?;
    for (name, l) in [("OK", 0), ("WARN", 1), ("ERROR", 2), ("STALE", 3)] {
        let c = colour(l);
        chart
            .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())?
            .label(name)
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

/// Which figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fig {
    Delta,
    Error,
    Ident,
    Stats,
}

impl Fig {
    const ALL: [Fig; 4] = [Fig::Delta, Fig::Error, Fig::Ident, Fig::Stats];

    fn stem(self, k: usize) -> String {
        let n = match self {
            Fig::Delta => "delta",
            Fig::Error => "error",
            Fig::Ident => "identification",
            Fig::Stats => "statistics",
        };
        format!("{n}_{}", AXES[k])
    }

    fn caption(self, d: &Data, k: usize) -> String {
        let ch = AXES[k];
        match self {
            Fig::Delta => format!(
                "{ch} channel: tilt delta and its estimates, estimator and plain nominal filter (paper Figs. 3 and 5)"
            ),
            Fig::Error if d.has_truth() => format!(
                "{ch} channel: estimation error of delta with its +-3 sigma band (paper Figs. 4 and 6)"
            ),
            Fig::Error => format!(
                "{ch} channel: normalised innovations nu/sqrt(S) with +-3 bounds (no /sim/truth in the bag, so the estimation error cannot be drawn)"
            ),
            Fig::Ident => format!(
                "{ch} channel: identified tau_w and sigma_w with 95 % intervals, nominal and true values"
            ),
            Fig::Stats => format!(
                "{ch} channel: GLR and block-NIS statistics with thresholds; health level over time"
            ),
        }
    }
}

fn scaled(t: &[f64], s: f64) -> Vec<f64> {
    t.iter().map(|v| v / s).collect()
}

fn lines_for(d: &Data, fig: Fig, k: usize) -> Vec<Panel> {
    let (xl, ts) = d.time_unit();
    let t = scaled(&d.t, ts);
    let c = &d.ch[k];
    let nom = &d.nominal[k];
    let tn = scaled(&nom.t, ts);
    let ch = AXES[k];
    let arcsec = |v: &[f64]| v.iter().map(|x| x * ARCSEC_PER_RAD).collect::<Vec<f64>>();
    let truth_at = |stamps: &[i64]| -> Vec<f64> {
        stamps
            .iter()
            .map(|s| d.truth[k].get(s).copied().unwrap_or(f64::NAN))
            .collect()
    };
    let panel = |title: String, y_label: &str| Panel {
        title,
        x_label: xl.to_string(),
        y_label: y_label.to_string(),
        log_y: false,
        lines: Vec::new(),
        bands: Vec::new(),
        note: None,
    };
    let line = |label: &str, color, t: &[f64], y: &[f64], width| Line {
        label: label.to_string(),
        color,
        points: decimate(t, y, COLUMNS),
        width,
    };
    match fig {
        Fig::Delta => {
            let truth = arcsec(&truth_at(&d.stamp));
            let mut a = panel(format!("{ch}: estimator"), "delta (arcsec)");
            let mut b = panel(format!("{ch}: plain nominal filter"), "delta (arcsec)");
            if d.has_truth() {
                a.lines.push(line("true delta", GREY, &t, &truth, 1));
                b.lines.push(line("true delta", GREY, &t, &truth, 1));
            }
            a.lines
                .push(line("estimate", BLUE, &t, &arcsec(&c.delta), 2));
            if d.has_nominal() {
                b.lines
                    .push(line("estimate", ORANGE, &tn, &arcsec(&nom.delta), 2));
            } else {
                b.note = Some("no /ins_health/nominal: replay with --with-nominal".into());
            }
            vec![a, b]
        }
        Fig::Error if d.has_truth() => {
            let mk = |title: String, tt: &[f64], stamps: &[i64], est: &[f64], sd: &[f64], col| {
                let tr = truth_at(stamps);
                let err: Vec<f64> = est
                    .iter()
                    .zip(&tr)
                    .map(|(e, x)| (e - x) * ARCSEC_PER_RAD)
                    .collect();
                let s3: Vec<f64> = sd.iter().map(|s| 3.0 * s * ARCSEC_PER_RAD).collect();
                let neg: Vec<f64> = s3.iter().map(|s| -s).collect();
                let mut p = panel(title, "delta error (arcsec)");
                p.bands.push(Band {
                    label: "+-3 sigma".into(),
                    color: col,
                    polygon: band(tt, &neg, &s3, COLUMNS),
                });
                p.lines.push(line("estimate - truth", col, tt, &err, 1));
                p
            };
            let a = mk(
                format!("{ch}: estimator error"),
                &t,
                &d.stamp,
                &c.delta,
                &c.delta_sd,
                BLUE,
            );
            let mut b = mk(
                format!("{ch}: plain nominal filter error"),
                &tn,
                &nom.stamp,
                &nom.delta,
                &nom.delta_sd,
                ORANGE,
            );
            if !d.has_nominal() {
                b.note = Some("no /ins_health/nominal: replay with --with-nominal".into());
            }
            vec![a, b]
        }
        Fig::Error => {
            let mk = |title: String, tt: &[f64], nu: &[f64], col| {
                let mut p = panel(title, "nu / sqrt(S) (1)");
                let n = tt.len();
                p.bands.push(Band {
                    label: "+-3 bounds".into(),
                    color: GREY,
                    polygon: band(tt, &vec![-3.0; n], &vec![3.0; n], COLUMNS),
                });
                p.lines.push(line("normalised innovation", col, tt, nu, 1));
                p.note =
                    Some("no /sim/truth in the bag: the estimation error needs the truth".into());
                p
            };
            vec![
                mk(format!("{ch}: estimator"), &t, &c.nu, BLUE),
                mk(format!("{ch}: plain nominal filter"), &tn, &nom.nu, ORANGE),
            ]
        }
        Fig::Ident => {
            let log = |v: &[f64]| v.iter().map(|x| x.log10()).collect::<Vec<f64>>();
            let n = t.len();
            let last = d.last.channels.get(k);
            let mk =
                |title: String, unit: &str, v: &[Vec<f64>; 3], nominal: f64, truth: Option<f64>| {
                    let mut p = panel(title, unit);
                    p.log_y = true;
                    p.bands.push(Band {
                        label: "95 % interval".into(),
                        color: BLUE,
                        polygon: band(&t, &log(&v[1]), &log(&v[2]), COLUMNS),
                    });
                    p.lines.push(line("identified", BLUE, &t, &log(&v[0]), 2));
                    p.lines
                        .push(line("nominal", ORANGE, &t, &vec![nominal.log10(); n], 2));
                    if let Some(tv) = truth {
                        p.lines
                            .push(line("true", GREEN_, &t, &vec![tv.log10(); n], 2));
                    }
                    p
                };
            let tm = d.true_model.map(|m| m[k]);
            vec![
                mk(
                    format!("{ch}: tau_w"),
                    "tau_w (s, log)",
                    &c.tau,
                    last.map_or(f64::NAN, |l| l.tau_w_nominal),
                    tm.map(|m| m.0),
                ),
                mk(
                    format!("{ch}: sigma_w"),
                    "sigma_w (deg/h, log)",
                    &c.sigma_dh,
                    last.map_or(f64::NAN, |l| l.sigma_w_nominal / DEG_PER_HOUR),
                    tm.map(|m| m.1),
                ),
            ]
        }
        Fig::Stats => {
            let last = d.last.channels.get(k);
            let n = t.len();
            let log = |v: &[f64]| v.iter().map(|x| x.max(1e-3).log10()).collect::<Vec<f64>>();
            let mut a = panel(format!("{ch}: GLR statistic"), "GLR (1, log)");
            a.log_y = true;
            a.lines.push(line("GLR", BLUE, &t, &log(&c.glr), 1));
            a.lines.push(line(
                "threshold",
                RED_,
                &t,
                &vec![last.map_or(f64::NAN, |l| l.glr_threshold).max(1e-3).log10(); n],
                2,
            ));
            let mut b = panel(format!("{ch}: block NIS"), "block NIS (1)");
            b.lines.push(line("block NIS", PURPLE, &t, &c.nis, 1));
            b.lines.push(line(
                "threshold",
                RED_,
                &t,
                &vec![last.map_or(f64::NAN, |l| l.nis_threshold); n],
                2,
            ));
            vec![a, b]
        }
    }
}

fn draw_fig<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    d: &Data,
    fig: Fig,
    k: usize,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (xl, ts) = d.time_unit();
    let x_max = d.t.last().copied().unwrap_or(1.0) / ts;
    let panels = lines_for(d, fig, k);
    if fig == Fig::Stats {
        let (top, bottom) = root.split_vertically(SIZE.1 * 3 / 4);
        let halves = top.split_evenly((1, 2));
        for (a, p) in halves.iter().zip(&panels) {
            draw_panel(a, p, x_max)?;
        }
        let t = scaled(&d.t, ts);
        draw_levels(&bottom, &t, &d.ch[k].level, x_max, xl)?;
    } else {
        let halves = root.split_evenly((1, 2));
        for (a, p) in halves.iter().zip(&panels) {
            draw_panel(a, p, x_max)?;
        }
    }
    root.present()
}

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The font is shipped in the `dejavu` crate and known to parse.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

fn render(d: &Data, fig: Fig, k: usize, dir: &Path) -> Result<[PathBuf; 2], ReportError> {
    let stem = fig.stem(k);
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    let err = |p: &Path, e: String| ReportError::Write {
        path: p.to_path_buf(),
        message: e,
    };
    {
        let root = BitMapBackend::new(&png, SIZE).into_drawing_area();
        draw_fig(&root, d, fig, k).map_err(|e| err(&png, e.to_string()))?;
    }
    {
        let root = SVGBackend::new(&svg, SIZE).into_drawing_area();
        draw_fig(&root, d, fig, k).map_err(|e| err(&svg, e.to_string()))?;
    }
    Ok([png, svg])
}

// ---------------------------------------------------------------------------------------
// index.html

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A span with the exact value in `data-value` and a rounded one shown.
fn span(key: &str, v: f64, shown: &str) -> String {
    format!(
        "<span data-key=\"{key}\" data-value=\"{v:e}\">{}</span>",
        esc(shown)
    )
}

/// A table cell with the exact value in `data-value` and a rounded one shown.
fn cell(key: &str, v: f64, shown: &str) -> String {
    format!(
        "<td data-key=\"{key}\" data-value=\"{v:e}\">{}</td>",
        esc(shown)
    )
}

fn index_html(d: &Data, title: &str) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\"/>\n\
         <title>ins-health report</title>\n<style>\n\
         body {{ font-family: sans-serif; margin: 1.5em; max-width: 1450px; }}\n\
         table {{ border-collapse: collapse; margin: 1em 0; }}\n\
         td, th {{ border: 1px solid #bbb; padding: 0.3em 0.6em; text-align: right; }}\n\
         th {{ background: #eee; }}\n img {{ max-width: 100%; border: 1px solid #ddd; }}\n\
         figure {{ margin: 1.5em 0; }}\n .note {{ color: #a00; }}\n\
         </style>\n</head>\n<body>\n<h1>ins-health report</h1>\n<p>Results bag: <code>{}</code>; \
         {} state messages over {:.2} h, {} plain nominal filter messages, {} truth messages.</p>\n",
        esc(title),
        d.t.len(),
        d.t.last().copied().unwrap_or(0.0) / 3600.0,
        d.nominal_count,
        d.truth_count
    );
    if !d.has_nominal() {
        h.push_str("<p class=\"note\">No /ins_health/nominal topic: replay with <code>--with-nominal</code> to compare with the plain nominal filter.</p>\n");
    }
    if !d.has_truth() {
        h.push_str("<p class=\"note\">No /sim/truth topic: the estimation error cannot be drawn; the error figures show the normalised innovations instead.</p>\n");
    }
    h.push_str("<h2>Final identified values</h2>\n<table id=\"summary\">\n<tr><th>channel</th><th>level</th>\
        <th>sigma_w (deg/h)</th><th>95 % interval (deg/h)</th><th>tau_w (s)</th><th>95 % interval (s)</th>\
        <th>nominal sigma_w (deg/h)</th><th>nominal tau_w (s)</th><th>GLR</th><th>block NIS</th>\
        <th>flags</th><th>message</th></tr>\n");
    let levels = ["OK", "WARN", "ERROR", "STALE"];
    for c in &d.last.channels {
        let dh = |v: f64| v / DEG_PER_HOUR;
        let mut flags = Vec::new();
        for (on, name) in [
            (c.model_mismatch, "model mismatch"),
            (c.output_inconsistent, "output inconsistent"),
            (c.param_at_edge, "parameter at edge"),
            (c.stale, "stale"),
        ] {
            if on {
                flags.push(name);
            }
        }
        let _ = writeln!(
            h,
            "<tr data-axis=\"{}\"><td>{}</td><td data-key=\"level\" data-value=\"{}\">{}</td>{}<td>{} .. {}</td>{}<td>{} .. {}</td>{}{}{}{}<td>{}</td><td style=\"text-align:left\">{}</td></tr>",
            esc(&c.axis),
            esc(&c.axis),
            c.level,
            levels.get(usize::from(c.level)).unwrap_or(&"?"),
            cell(
                "sigma_w_deg_h",
                dh(c.sigma_w),
                &format!("{:.4}", dh(c.sigma_w))
            ),
            span(
                "sigma_w_lo_deg_h",
                dh(c.sigma_w_lo),
                &format!("{:.4}", dh(c.sigma_w_lo))
            ),
            span(
                "sigma_w_hi_deg_h",
                dh(c.sigma_w_hi),
                &format!("{:.4}", dh(c.sigma_w_hi))
            ),
            cell("tau_w_s", c.tau_w, &format!("{:.0}", c.tau_w)),
            span("tau_w_lo_s", c.tau_w_lo, &format!("{:.0}", c.tau_w_lo)),
            span("tau_w_hi_s", c.tau_w_hi, &format!("{:.0}", c.tau_w_hi)),
            cell(
                "sigma_w_nominal_deg_h",
                dh(c.sigma_w_nominal),
                &format!("{:.4}", dh(c.sigma_w_nominal))
            ),
            cell(
                "tau_w_nominal_s",
                c.tau_w_nominal,
                &format!("{:.0}", c.tau_w_nominal)
            ),
            cell("glr", c.glr, &format!("{:.1}", c.glr)),
            cell("nis_block", c.nis_block, &format!("{:.2}", c.nis_block)),
            esc(&flags.join(", ")),
            esc(&c.message),
        );
    }
    h.push_str("</table>\n<h2>Input samples</h2>\n<table id=\"inputs\">\n<tr><th>input</th><th>accepted</th><th>rejected</th>\
        <th>non-finite</th><th>duplicate</th><th>backwards</th><th>out of buffer</th><th>INS gap</th>\
        <th>outlier</th><th>overflow</th><th>decode error</th></tr>\n");
    let i = &d.last.inputs;
    for (name, n) in [("ins", &i.ins), ("aid", &i.aid)] {
        let rejected = n.non_finite
            + n.duplicate
            + n.backwards
            + n.out_of_buffer
            + n.ins_gap
            + n.outlier
            + n.overflow
            + n.decode_error;
        let _ = write!(h, "<tr data-input=\"{name}\"><td>{name}</td>");
        for (k, v) in [
            ("accepted", n.accepted),
            ("rejected", rejected),
            ("non_finite", n.non_finite),
            ("duplicate", n.duplicate),
            ("backwards", n.backwards),
            ("out_of_buffer", n.out_of_buffer),
            ("ins_gap", n.ins_gap),
            ("outlier", n.outlier),
            ("overflow", n.overflow),
            ("decode_error", n.decode_error),
        ] {
            let _ = write!(h, "<td data-key=\"{k}\" data-value=\"{v}\">{v}</td>");
        }
        h.push_str("</tr>\n");
    }
    let _ = writeln!(
        h,
        "</table>\n<p>Filter resets: {}, INS gaps: {}.</p>",
        i.resets, i.gaps
    );
    for (k, axis) in AXES.iter().enumerate() {
        let _ = writeln!(h, "<h2>{axis} channel</h2>");
        for fig in Fig::ALL {
            let stem = fig.stem(k);
            let _ = writeln!(
                h,
                "<figure><a href=\"{stem}.svg\"><img src=\"{stem}.png\" alt=\"{stem}\" width=\"{}\" height=\"{}\"/></a>\
                 <figcaption>{} (<a href=\"{stem}.svg\">SVG</a>)</figcaption></figure>",
                SIZE.0,
                SIZE.1,
                esc(&fig.caption(d, k))
            );
        }
    }
    // The browser check reads the title: every image must have loaded.
    h.push_str(
        "<script>\nwindow.addEventListener('load', function () {\n\
         var imgs = Array.prototype.slice.call(document.images);\n\
         var bad = imgs.filter(function (i) { return !i.complete || i.naturalWidth === 0; });\n\
         document.title = bad.length === 0 ? 'report-ok ' + imgs.length + ' images'\n\
           : 'report-broken ' + bad.map(function (i) { return i.getAttribute('src'); }).join(' ');\n\
         });\n</script>\n</body>\n</html>\n",
    );
    h
}

/// Writes the report of the results bag `results` into `dir` (created if missing):
/// `index.html` and, per channel, the figures as PNG and SVG.
///
/// # Errors
/// [`ReportError::Open`] when the bag cannot be read, [`ReportError::NoStates`] when it
/// has no `/ins_health/state` message, [`ReportError::Write`] when a file cannot be
/// written.
pub fn report(results: &Path, dir: &Path) -> Result<ReportSummary, ReportError> {
    let started = std::time::Instant::now();
    let d = Data::load(results)?;
    std::fs::create_dir_all(dir).map_err(|e| ReportError::Write {
        path: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    register_font();
    let jobs: Vec<(Fig, usize)> = (0..2).flat_map(|k| Fig::ALL.map(|f| (f, k))).collect();
    let files: Vec<[PathBuf; 2]> = jobs
        .par_iter()
        .map(|&(f, k)| render(&d, f, k, dir))
        .collect::<Result<_, _>>()?;
    let index = dir.join("index.html");
    let html = index_html(&d, &results.display().to_string());
    // The page script has no '<' or '&', so the page is well-formed XML too.
    std::fs::write(&index, html).map_err(|e| ReportError::Write {
        path: index.clone(),
        message: e.to_string(),
    })?;
    Ok(ReportSummary {
        index,
        figures: files.into_iter().flatten().collect(),
        states: d.t.len(),
        nominal: d.nominal_count,
        truth: d.truth_count,
        skipped: d.skipped,
        elapsed_s: started.elapsed().as_secs_f64(),
    })
}
