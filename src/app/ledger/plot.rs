//! `ledger plot`: a unit's history as figures (PNG and SVG) and an `index.html`, with
//! the plotting stack of `report`.
//!
//! Per channel one figure of four panels over the flights (in start order): `tau_w`,
//! `sigma_w` and `q_w`, each the flight's own identification and the combination of the
//! flights up to it, with their 95 % intervals, on log axes; and the trend test's
//! statistic against its threshold. The page has the figures, the combination and the
//! trend verdict, and a table of the flights with exact values in `data-*` attributes.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{LedgerCmdError, UnitHistory};
use crate::app::report::html::{SCRIPT, cell, esc, head};
use crate::app::report::plot::{
    BLUE, Band, DrawResult, GREY, Line, ORANGE, PURPLE, Panel, RED_, band, draw_panel,
};
use crate::app::report::{png_file, register_font};
use crate::estimation::surface::Identification;
use crate::estimation::units::DEG_PER_HOUR;
use crate::ledger::{CHANNELS, combine};

/// Figure size, px: four panels.
const SIZE: (u32, u32) = (1400, 1000);

/// Columns of an interval band: many more than flights.
const BAND_COLUMNS: usize = 1000;

/// `q_w` shown in (deg/h)^2/h: rad^2/s^3 per unit.
const Q_UNIT: f64 = DEG_PER_HOUR * DEG_PER_HOUR / 3600.0;

/// What [`plot`] wrote.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PlotSummary {
    /// The `index.html`.
    pub index: PathBuf,
    /// The figures (PNG and SVG per channel).
    pub figures: Vec<PathBuf>,
    /// Flights of the unit.
    pub flights: usize,
}

/// One channel's series over the flights that have it: the flight's number (1 = the
/// first in start order), its identification, the combination up to it, its trend
/// test (none for the first).
struct Series {
    x: Vec<f64>,
    own: Vec<Identification>,
    combined: Vec<Option<Identification>>,
    trend: Vec<Option<(f64, f64)>>,
    nominal: (f64, f64),
    changed_at: Option<(f64, String)>,
}

impl Series {
    fn of(h: &UnitHistory, k: usize, half_life_h: f64) -> Self {
        let name = CHANNELS[k];
        let grid = h.flights.last().map(|f| f.grid);
        let mut s = Series {
            x: Vec::new(),
            own: Vec::new(),
            combined: Vec::new(),
            trend: Vec::new(),
            nominal: grid.map_or((f64::NAN, f64::NAN), |g| (g.nominal_tau, g.nominal_sigma)),
            changed_at: None,
        };
        for (i, f) in h.flights.iter().enumerate() {
            let Some(c) = f.channel(name) else { continue };
            let n = (i + 1) as f64;
            s.x.push(n);
            s.own.push(c.identification);
            s.combined.push(
                grid.and_then(|g| combine(&h.flights[..=i], name, &g, half_life_h))
                    .map(|c| c.identification),
            );
            let test = h.trend[k].tests.iter().find(|t| t.flight_id == f.flight_id);
            s.trend.push(test.map(|t| (t.statistic, t.threshold)));
            if h.trend[k].changed_at.as_deref() == Some(f.flight_id.as_str()) {
                s.changed_at = Some((n, f.flight_id.clone()));
            }
        }
        s
    }

    /// The panel of one parameter: `get` gives (value, lo, hi) in the shown unit.
    fn parameter(
        &self,
        title: &str,
        unit: &str,
        nominal: f64,
        get: impl Fn(&Identification) -> (f64, f64, f64),
    ) -> Panel {
        let lg = |v: f64| if v > 0.0 { v.log10() } else { f64::NAN };
        let columns = |ids: &[Option<Identification>]| {
            let (mut x, mut v, mut lo, mut hi) = (vec![], vec![], vec![], vec![]);
            for (&n, id) in self.x.iter().zip(ids) {
                if let Some(id) = id {
                    let (a, b, c) = get(id);
                    x.push(n);
                    v.push(lg(a));
                    lo.push(lg(b));
                    hi.push(lg(c));
                }
            }
            (x, v, lo, hi)
        };
        let own: Vec<Option<Identification>> = self.own.iter().copied().map(Some).collect();
        let mut lines = Vec::new();
        let mut bands = Vec::new();
        for (label, color, ids, width) in [
            ("flight", BLUE, own.as_slice(), 2),
            (
                "combined up to the flight",
                ORANGE,
                self.combined.as_slice(),
                3,
            ),
        ] {
            let (x, v, lo, hi) = columns(ids);
            bands.push(Band {
                label: format!("{label}: 95 % interval"),
                color,
                // One column per flight (the envelope's columns split the flights' span).
                polygon: band(&x, &lo, &hi, BAND_COLUMNS),
            });
            lines.push(Line {
                label: label.to_string(),
                color,
                points: x.iter().copied().zip(v).collect(),
                width,
                markers: true,
            });
        }
        if nominal > 0.0 && !self.x.is_empty() {
            let (a, b) = (0.0, self.x.last().copied().unwrap_or(1.0) + 0.5);
            lines.push(Line {
                label: "nominal".into(),
                color: GREY,
                points: vec![(a, nominal.log10()), (b, nominal.log10())],
                width: 1,
                markers: false,
            });
        }
        Panel {
            title: title.to_string(),
            x_label: "flight".into(),
            y_label: unit.to_string(),
            log_y: true,
            lines,
            bands,
            note: None,
            snap_zero: false,
        }
    }

    fn trend_panel(&self) -> Panel {
        let (mut stat, mut thr) = (Vec::new(), Vec::new());
        for (&n, t) in self.x.iter().zip(&self.trend) {
            if let Some((s, h)) = t {
                stat.push((n, *s));
                thr.push((n, *h));
            }
        }
        let note = match &self.changed_at {
            Some((n, id)) => Some(format!(
                "drift model changed at flight {n:.0} ({})",
                short_id(id)
            )),
            None if stat.is_empty() => Some("one flight: no trend test yet".into()),
            None => None,
        };
        Panel {
            title: "trend: each flight against the flights before it".into(),
            x_label: "flight".into(),
            y_label: "LR (chi-square(2) when unchanged)".into(),
            log_y: false,
            lines: vec![
                Line {
                    label: "statistic".into(),
                    color: PURPLE,
                    points: stat,
                    width: 2,
                    markers: true,
                },
                Line {
                    label: "threshold".into(),
                    color: RED_,
                    points: thr,
                    width: 2,
                    markers: false,
                },
            ],
            bands: Vec::new(),
            note,
            snap_zero: true,
        }
    }

    fn panels(&self) -> [Panel; 4] {
        let (nominal_tau, nominal_sigma) = self.nominal;
        [
            self.parameter("tau_w", "s", nominal_tau, |i| (i.tau, i.tau_lo, i.tau_hi)),
            self.parameter("sigma_w", "deg/h", nominal_sigma / DEG_PER_HOUR, |i| {
                (
                    i.sigma / DEG_PER_HOUR,
                    i.sigma_lo / DEG_PER_HOUR,
                    i.sigma_hi / DEG_PER_HOUR,
                )
            }),
            self.parameter(
                "q_w = 2 sigma_w^2 / tau_w",
                "(deg/h)^2/h",
                2.0 * nominal_sigma * nominal_sigma / nominal_tau / Q_UNIT,
                |i| (i.q / Q_UNIT, i.q_lo / Q_UNIT, i.q_hi / Q_UNIT),
            ),
            self.trend_panel(),
        ]
    }
}

/// A flight id short enough for a figure: `sha256:` and 12 hex digits.
fn short_id(id: &str) -> String {
    match id.char_indices().nth(19) {
        Some((i, _)) => format!("{}...", &id[..i]),
        None => id.to_string(),
    }
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, panels: &[Panel]) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let x_max = panels
        .iter()
        .flat_map(|p| p.lines.iter().flat_map(|l| &l.points))
        .map(|p| p.0)
        .fold(1.0_f64, f64::max)
        + 0.5;
    for (area, p) in root.split_evenly((2, 2)).iter().zip(panels) {
        draw_panel(area, p, x_max)?;
    }
    root.present()
}

/// Writes `ledger plot` of `history` (combined with `half_life_h`) into `dir` (created
/// if missing).
///
/// # Errors
/// [`LedgerCmdError::Io`] when a file cannot be written.
pub fn plot(
    history: &UnitHistory,
    half_life_h: f64,
    dir: &Path,
) -> Result<PlotSummary, LedgerCmdError> {
    let io = |what: &'static str, path: &Path| {
        let path = path.to_path_buf();
        move |e: String| LedgerCmdError::Io {
            what,
            path,
            source: std::io::Error::other(e),
        }
    };
    std::fs::create_dir_all(dir).map_err(|e| io("creating", dir)(e.to_string()))?;
    register_font();
    let mut figures = Vec::new();
    for (k, name) in CHANNELS.iter().enumerate() {
        let panels = Series::of(history, k, half_life_h).panels();
        let png = dir.join(format!("ledger_{name}.png"));
        let svg = dir.join(format!("ledger_{name}.svg"));
        png_file(&png, SIZE, |root| {
            draw(root, &panels).map_err(|e| e.to_string())
        })
        .map_err(io("writing", &png))?;
        {
            let root = SVGBackend::new(&svg, SIZE).into_drawing_area();
            draw(&root, &panels).map_err(|e| io("writing", &svg)(e.to_string()))?;
        }
        figures.extend([png, svg]);
    }
    let index = dir.join("index.html");
    std::fs::write(&index, index_html(history))
        .map_err(|e| io("writing", &index)(e.to_string()))?;
    Ok(PlotSummary {
        index,
        figures,
        flights: history.flights.len(),
    })
}

/// The page: the verdicts, the figures, the combination and the flights.
fn index_html(h: &UnitHistory) -> String {
    let mut s = head(&format!("ins-health ledger: unit {}", h.hardware_id));
    let _ = writeln!(
        s,
        "<p>{} flight(s), {:.1} aid hours. Each flight's own identification and the \
         combination of the flights up to it (the sum of their likelihood surfaces), with \
         95 % intervals; the trend test compares each flight with the flights before it.</p>",
        h.flights.len(),
        h.flights.iter().map(|f| f.aid_hours).sum::<f64>()
    );
    s.push_str(
        "<table id=\"combined\">\n<tr><th>channel</th><th>flights</th><th>hours</th>\
         <th>tau_w (s)</th><th>95 % (s)</th><th>sigma_w (deg/h)</th><th>95 % (deg/h)</th>\
         <th>q_w ((deg/h)^2/h)</th><th>drift model changed</th></tr>\n",
    );
    for (k, name) in CHANNELS.iter().enumerate() {
        let changed = h.trend[k].changed_at.as_deref().unwrap_or("no");
        let _ = match &h.combined[k] {
            Some(c) => {
                let id = &c.identification;
                writeln!(
                    s,
                    "<tr data-channel=\"{name}\"><td>{name}</td><td>{}</td><td>{:.1}</td>{}<td>{:.0} .. {:.0}</td>{}<td>{:.4} .. {:.4}</td>{}<td data-key=\"drift_model_changed\">{}</td></tr>",
                    c.flights,
                    c.hours,
                    cell("tau_w_s", id.tau, &format!("{:.0}", id.tau)),
                    id.tau_lo,
                    id.tau_hi,
                    cell(
                        "sigma_w_deg_h",
                        id.sigma / DEG_PER_HOUR,
                        &format!("{:.4}", id.sigma / DEG_PER_HOUR)
                    ),
                    id.sigma_lo / DEG_PER_HOUR,
                    id.sigma_hi / DEG_PER_HOUR,
                    cell("q_w", id.q / Q_UNIT, &format!("{:.4}", id.q / Q_UNIT)),
                    esc(changed)
                )
            }
            None => writeln!(
                s,
                "<tr data-channel=\"{name}\"><td>{name}</td><td colspan=\"8\">no compatible flight</td></tr>"
            ),
        };
    }
    s.push_str("</table>\n");
    for name in CHANNELS {
        let stem = format!("ledger_{name}");
        let _ = writeln!(
            s,
            "<h2>{name} channel</h2>\n<figure data-figure=\"{stem}\"><a href=\"{stem}.svg\"><img src=\"{stem}.png\" alt=\"{stem}\" width=\"{}\" height=\"{}\"/></a>\
             <figcaption>{name} channel: tau_w, sigma_w, q_w per flight and combined, with 95 % intervals (log axes); the trend statistic against its threshold (<a href=\"{stem}.svg\">SVG</a>)</figcaption></figure>",
            SIZE.0, SIZE.1
        );
    }
    s.push_str(
        "<h2>Flights</h2>\n<table id=\"flights\">\n<tr><th>#</th><th>flight</th><th>hours</th>\
         <th>channel</th><th>tau_w (s)</th><th>sigma_w (deg/h)</th><th>q_w ((deg/h)^2/h)</th>\
         <th>trend statistic</th><th>threshold</th></tr>\n",
    );
    for (i, f) in h.flights.iter().enumerate() {
        for (k, name) in CHANNELS.iter().enumerate() {
            let Some(c) = f.channel(name) else { continue };
            let id = &c.identification;
            let t = h.trend[k].tests.iter().find(|t| t.flight_id == f.flight_id);
            let (stat, thr) = t.map_or(
                (String::from("<td></td>"), String::from("<td></td>")),
                |t| {
                    (
                        cell(
                            "trend_statistic",
                            t.statistic,
                            &format!("{:.2}", t.statistic),
                        ),
                        cell(
                            "trend_threshold",
                            t.threshold,
                            &format!("{:.2}", t.threshold),
                        ),
                    )
                },
            );
            let _ = writeln!(
                s,
                "<tr data-flight=\"{}\" data-channel=\"{name}\"><td>{}</td><td style=\"text-align:left\">{}</td><td>{:.2}</td><td>{name}</td>{}{}{}{stat}{thr}</tr>",
                esc(&f.flight_id),
                i + 1,
                esc(&f.flight_id),
                f.aid_hours,
                cell("tau_w_s", id.tau, &format!("{:.0}", id.tau)),
                cell(
                    "sigma_w_deg_h",
                    id.sigma / DEG_PER_HOUR,
                    &format!("{:.4}", id.sigma / DEG_PER_HOUR)
                ),
                cell("q_w", id.q / Q_UNIT, &format!("{:.4}", id.q / Q_UNIT)),
            );
        }
    }
    s.push_str("</table>\n");
    s.push_str(SCRIPT);
    s
}
