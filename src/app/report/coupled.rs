//! The report of a coupled-model results bag (`error_model: coupled`): what that model
//! estimates, one figure per group of states, and one line per thing the bag lacks.
//!
//! Figures: attitude (tilt east, tilt north, azimuth), velocity and latitude, aid
//! latency, gyro (drifts; turn-on biases when the states carry them), accelerometer
//! (errors; turn-on biases likewise), identification (`tau_w`, `sigma_w`, `q_w`) and
//! statistics (GLR, block NIS, edge statistic, normalised innovations, levels). The
//! estimates are drawn with their +-3 sigma band; with the strapdown simulator's
//! `/sim/truth` the true values are drawn on them, and for the navigation states a
//! second row draws estimate - truth against the band. A panel is drawn only when its
//! series has a finite value: what cannot be drawn is said in a line instead.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::{COUPLED_LEN, CoupledTruth, Data};
use super::figures::{line, log_identified};
use super::plot::{
    BLUE, Band, DrawResult, GREEN_, GREY, ORANGE, PURPLE, Panel, RED_, band, draw_level_rows,
    draw_panel, scaled,
};
use super::{ARCSEC_PER_RAD, AXES, COLUMNS, SIZE};
use crate::estimation::coupled::model::published::{ACC, BIAS, GYR, LAT, PE, PN, PU, VE, VN};
use crate::estimation::units::{DEG_PER_HOUR, MILLI_G, MILLIRAD};

mod statistics;

/// First gyro turn-on bias (body x, rad/s), appended after the 13 entries of the first
/// layout; then y, z.
pub(super) const GYRO_BIAS: usize = BIAS;

/// Height of one row of panels, px.
const ROW_H: u32 = 400;
/// Height of the level chart: caption and time axis, px, and one band per level, px.
const LEVELS_H: u32 = 110;
const LEVEL_H: u32 = 50;
/// (deg/h)^2/h per rad^2/s^3: the unit `q_w` is drawn in.
const Q_UNIT: f64 = 3600.0 / (DEG_PER_HOUR * DEG_PER_HOUR);
/// Milliseconds per second.
const MS_PER_S: f64 = 1e3;

/// One entry of the coupled state as drawn.
#[derive(Debug, Clone, Copy)]
struct Entry {
    index: usize,
    /// Panel title.
    name: &'static str,
    /// Symbol and unit for the y axis.
    unit: &'static str,
    /// Drawn unit per SI unit.
    scale: f64,
}

const fn entry(index: usize, name: &'static str, unit: &'static str, scale: f64) -> Entry {
    Entry {
        index,
        name,
        unit,
        scale,
    }
}

const ATTITUDE: [Entry; 3] = [
    entry(PE, "tilt east phi_E", "phi_E (arcsec)", ARCSEC_PER_RAD),
    entry(PN, "tilt north phi_N", "phi_N (arcsec)", ARCSEC_PER_RAD),
    entry(PU, "azimuth phi_U", "phi_U (mrad)", 1.0 / MILLIRAD),
];
const VELOCITY: [Entry; 3] = [
    entry(VE, "velocity error east dV_E", "dV_E (m/s)", 1.0),
    entry(VN, "velocity error north dV_N", "dV_N (m/s)", 1.0),
    entry(LAT, "latitude error dL", "dL (arcsec)", ARCSEC_PER_RAD),
];
const GYRO_DRIFT: [Entry; 3] = [
    entry(GYR, "gyro drift x", "eps_x (deg/h)", 1.0 / DEG_PER_HOUR),
    entry(GYR + 1, "gyro drift y", "eps_y (deg/h)", 1.0 / DEG_PER_HOUR),
    entry(GYR + 2, "gyro drift z", "eps_z (deg/h)", 1.0 / DEG_PER_HOUR),
];
const GYRO_TURN_ON: [Entry; 3] = [
    entry(
        GYRO_BIAS,
        "gyro turn-on bias x",
        "b_g,x (deg/h)",
        1.0 / DEG_PER_HOUR,
    ),
    entry(
        GYRO_BIAS + 1,
        "gyro turn-on bias y",
        "b_g,y (deg/h)",
        1.0 / DEG_PER_HOUR,
    ),
    entry(
        GYRO_BIAS + 2,
        "gyro turn-on bias z",
        "b_g,z (deg/h)",
        1.0 / DEG_PER_HOUR,
    ),
];
const ACCEL_ERROR: [Entry; 3] = [
    entry(ACC, "accelerometer error x", "nabla_x (mg)", 1.0 / MILLI_G),
    entry(
        ACC + 1,
        "accelerometer error y",
        "nabla_y (mg)",
        1.0 / MILLI_G,
    ),
    entry(
        ACC + 2,
        "accelerometer error z",
        "nabla_z (mg)",
        1.0 / MILLI_G,
    ),
];

/// One figure: rows of panels, then level strips.
pub(super) struct Figure {
    /// File name without extension.
    pub(super) stem: &'static str,
    /// What the figure shows (the page's caption; the panels' titles follow it).
    pub(super) caption: String,
    pub(super) rows: Vec<Vec<Panel>>,
    /// Levels drawn under the panels: name and one level per state.
    pub(super) levels: Vec<(String, Vec<u8>)>,
}

impl Figure {
    /// Size in pixels: the paper figures' width, a row height per row.
    pub(super) fn size(&self) -> (u32, u32) {
        let rows = u32::try_from(self.rows.len()).unwrap_or(u32::MAX);
        let bands = u32::try_from(self.levels.len()).unwrap_or(u32::MAX);
        let levels = if bands == 0 {
            0
        } else {
            LEVELS_H + LEVEL_H.saturating_mul(bands)
        };
        (SIZE.0, ROW_H.saturating_mul(rows) + levels)
    }

    /// Every panel's title, row by row, then the levels'.
    pub(super) fn panel_titles(&self) -> Vec<String> {
        self.rows
            .iter()
            .flatten()
            .map(|p| p.title.clone())
            .chain(
                self.levels
                    .iter()
                    .map(|(c, _)| format!("health level, {c}")),
            )
            .collect()
    }
}

/// What the coupled report draws, and what it says it cannot.
pub(super) struct CoupledReport {
    pub(super) figures: Vec<Figure>,
    /// One line per thing the bag lacks (and what is therefore not drawn).
    pub(super) lacks: Vec<(&'static str, String)>,
}

/// The figures and "lacks" lines of a coupled-model bag.
pub(super) fn build(d: &Data) -> CoupledReport {
    let c = Ctx::new(d);
    let mut lacks = c.lacks();
    let mut figures = Vec::new();
    let mut push = |f: Option<Figure>| figures.extend(f);
    push(c.navigation(
        "attitude",
        "Attitude errors: tilt east and north, azimuth",
        &ATTITUDE,
        &mut lacks,
    ));
    push(c.navigation(
        "velocity",
        "Velocity errors and latitude error (1 arcsec of latitude is about 31 m)",
        &VELOCITY,
        &mut lacks,
    ));
    push(c.latency(&mut lacks));
    push(c.sensor(
        "gyro",
        "Gyro drifts (body axes, first-order Gauss-Markov)",
        &GYRO_DRIFT,
        Some(&GYRO_TURN_ON),
        &mut lacks,
    ));
    push(c.sensor(
        "accelerometer",
        // No separate accelerometer turn-on bias: the model's accelerometer errors carry
        // it (measured on the strapdown simulator, docs/validation.md).
        "Accelerometer errors (body axes, first-order Gauss-Markov; they carry the turn-on bias)",
        &ACCEL_ERROR,
        None,
        &mut lacks,
    ));
    push(c.identification(&mut lacks));
    push(c.statistics(&mut lacks));
    CoupledReport { figures, lacks }
}

/// The series on the plot's time axis, and the truth matched to the states' stamps.
struct Ctx<'a> {
    d: &'a Data,
    x_label: &'static str,
    t: Vec<f64>,
    /// The truth at each state's stamp (None where the bag has none).
    truth: Vec<Option<&'a CoupledTruth>>,
}

fn any_finite(v: &[f64]) -> bool {
    v.iter().any(|x| x.is_finite())
}

/// The two series are the same sample for sample (NaN equal to NaN).
fn same(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x == y || (x.is_nan() && y.is_nan()))
}

fn times(v: &[f64], s: f64) -> Vec<f64> {
    v.iter().map(|x| x * s).collect()
}

impl<'a> Ctx<'a> {
    fn new(d: &'a Data) -> Self {
        let (x_label, ts) = d.time_unit();
        Self {
            d,
            x_label,
            t: scaled(&d.t, ts),
            truth: d.stamp.iter().map(|s| d.truth_coupled.get(s)).collect(),
        }
    }

    fn panel(&self, title: &str, y_label: &str) -> Panel {
        Panel {
            snap_zero: true,
            ..Panel::new(title.to_string(), self.x_label, y_label)
        }
    }

    /// The true value of entry `i` at each state (NaN where the truth lacks it).
    fn truth_of(&self, i: usize) -> Vec<f64> {
        self.truth
            .iter()
            .map(|t| t.and_then(|t| t.state.get(i).copied()).unwrap_or(f64::NAN))
            .collect()
    }

    /// The truth carries entry `i` at some state's stamp.
    fn truth_has(&self, i: usize) -> bool {
        self.truth.iter().flatten().any(|t| t.state.len() > i)
    }

    /// One line per thing the bag lacks that the report would otherwise draw.
    fn lacks(&self) -> Vec<(&'static str, String)> {
        let (d, c) = (self.d, &self.d.coupled);
        let mut l = Vec::new();
        if !d.has_truth() {
            l.push((
                "truth",
                "no truth topic (/sim/truth): errors against truth not drawn".to_string(),
            ));
        } else if d.truth_coupled.is_empty() {
            l.push((
                "truth",
                "/sim/truth carries no coupled state (not a strapdown simulation): errors against truth not drawn"
                    .to_string(),
            ));
        } else if self.truth.iter().all(Option::is_none) {
            l.push((
                "truth",
                "/sim/truth has no sample at the states' stamps: errors against truth not drawn"
                    .to_string(),
            ));
        }
        if !d.has_nominal() {
            l.push((
                "nominal",
                "no /ins_health/nominal: plain nominal filter not run (replay with --with-nominal to draw its tilt)"
                    .to_string(),
            ));
        }
        if c.len() < GYRO_BIAS + 3 {
            l.push((
                "gyro_bias",
                format!(
                    "coupled_state has {} entries, no gyro turn-on bias (entries 13-15): its panels not drawn",
                    c.len()
                ),
            ));
        }
        if c.short > 0 {
            l.push((
                "coupled_state",
                format!(
                    "{} of {} states have fewer than {COUPLED_LEN} coupled_state entries: left out of the coupled panels",
                    c.short,
                    d.t.len()
                ),
            ));
        }
        let inputs = &d.last.inputs;
        if inputs.imu.accepted == 0 {
            l.push((
                "imu",
                "no IMU input accepted (imu_topic): attitude and specific force from the INS velocity and the flight path"
                    .to_string(),
            ));
        }
        if inputs.position.accepted == 0 {
            l.push((
                "position",
                "no INS position accepted (position_topic): latitude and height from the site parameters"
                    .to_string(),
            ));
        }
        if d.other_model > 0 {
            l.push((
                "other_model",
                format!(
                    "{} states of another error model than the first state's skipped",
                    d.other_model
                ),
            ));
        }
        l
    }

    /// Entry `e`'s estimate with its +-3 sigma band, and its truth when the bag has it.
    fn estimate_panel(&self, e: Entry) -> Option<Panel> {
        let x = self.d.coupled.state(e.index)?;
        if !any_finite(x) {
            return None;
        }
        let sd = self.d.coupled.sigma(e.index);
        let x = times(x, e.scale);
        let hi: Vec<f64> = x
            .iter()
            .zip(&sd)
            .map(|(x, s)| x + 3.0 * s * e.scale)
            .collect();
        let lo: Vec<f64> = x
            .iter()
            .zip(&sd)
            .map(|(x, s)| x - 3.0 * s * e.scale)
            .collect();
        let mut p = self.panel(e.name, e.unit);
        if any_finite(&hi) {
            p.bands.push(Band {
                label: "estimate +-3 sigma".into(),
                color: BLUE,
                polygon: band(&self.t, &lo, &hi, COLUMNS),
            });
        }
        if self.truth_has(e.index) {
            let tr = times(&self.truth_of(e.index), e.scale);
            p.lines.push(line("true", GREY, &self.t, &tr, 1));
        }
        p.lines.push(line("estimate", BLUE, &self.t, &x, 2));
        Some(p)
    }

    /// Entry `e`'s estimate - truth with the +-3 sigma band about zero.
    fn error_panel(&self, e: Entry) -> Option<Panel> {
        let x = self.d.coupled.state(e.index)?;
        let tr = self.truth_of(e.index);
        let err: Vec<f64> = x.iter().zip(&tr).map(|(x, t)| (x - t) * e.scale).collect();
        if !any_finite(&err) {
            return None;
        }
        let s3: Vec<f64> = times(&self.d.coupled.sigma(e.index), 3.0 * e.scale);
        let neg: Vec<f64> = s3.iter().map(|s| -s).collect();
        let mut p = self.panel(&format!("{}: estimate - truth", e.name), e.unit);
        p.bands.push(Band {
            label: "+-3 sigma".into(),
            color: BLUE,
            polygon: band(&self.t, &neg, &s3, COLUMNS),
        });
        p.lines
            .push(line("estimate - truth", BLUE, &self.t, &err, 1));
        Some(p)
    }

    /// The plain nominal filter's tilt about `index` (PE or PN): the paper's channel
    /// tilt is east `delta = phi_N`, north `delta = -phi_E` (`channel_map`).
    fn nominal_tilt(&self, p: &mut Panel, index: usize) {
        let (k, sign) = match index {
            PE => (1, -1.0),
            PN => (0, 1.0),
            _ => return,
        };
        let n = &self.d.nominal[k];
        if n.delta.is_empty() {
            return;
        }
        let (_, ts) = self.d.time_unit();
        let y = times(&n.delta, sign * ARCSEC_PER_RAD);
        p.lines.push(line(
            &format!("plain nominal filter ({} channel)", AXES[k]),
            ORANGE,
            &scaled(&n.t, ts),
            &y,
            1,
        ));
    }

    /// The navigation states `entries`: estimates; estimate - truth below when the truth
    /// carries them.
    fn navigation(
        &self,
        stem: &'static str,
        what: &str,
        entries: &[Entry],
        lacks: &mut Vec<(&'static str, String)>,
    ) -> Option<Figure> {
        let mut top = Vec::new();
        for &e in entries {
            match self.estimate_panel(e) {
                Some(mut p) => {
                    if self.d.has_nominal() {
                        self.nominal_tilt(&mut p, e.index);
                    }
                    top.push(p);
                }
                None => lacks.push(not_drawn(e.name)),
            }
        }
        if top.is_empty() {
            return None;
        }
        let errors: Vec<Panel> = entries
            .iter()
            .filter(|e| self.truth_has(e.index))
            .filter_map(|&e| self.error_panel(e))
            .collect();
        let mut caption = format!("{what}: estimate with its +-3 sigma band");
        if !errors.is_empty() {
            caption.push_str(", the true value, and below estimate - truth against the band");
        }
        if self.d.has_nominal() && entries.iter().any(|e| e.index == PE) {
            caption.push_str("; the plain nominal filter's tilt (the paper's model per channel)");
        }
        let mut rows = vec![top];
        if !errors.is_empty() {
            rows.push(errors);
        }
        Some(Figure {
            stem,
            caption,
            rows,
            levels: Vec::new(),
        })
    }

    /// The aid latency: identified (compensated + `coupled_state[12]`) with its 95 %
    /// interval, compensated, true.
    fn latency(&self, lacks: &mut Vec<(&'static str, String)>) -> Option<Figure> {
        let [comp, id, lo, hi] = &self.d.coupled.latency;
        if !any_finite(id) {
            lacks.push(not_drawn("aid latency"));
            return None;
        }
        let ms = |v: &[f64]| times(v, MS_PER_S);
        let mut p = self.panel("aid latency", "aid latency (ms)");
        p.bands.push(Band {
            label: "95 % interval".into(),
            color: BLUE,
            polygon: band(&self.t, &ms(lo), &ms(hi), COLUMNS),
        });
        p.lines
            .push(line("compensated", ORANGE, &self.t, &ms(comp), 2));
        let truth: Vec<f64> = self
            .truth
            .iter()
            .map(|t| t.map_or(f64::NAN, |t| t.aid_latency * MS_PER_S))
            .collect();
        let has_truth = any_finite(&truth);
        if has_truth {
            p.lines.push(line("true", GREEN_, &self.t, &truth, 2));
        }
        p.lines.push(line("identified", BLUE, &self.t, &ms(id), 2));
        Some(Figure {
            stem: "latency",
            caption: format!(
                "Aid latency: compensated (parameter aid_latency), identified with its 95 % interval{}",
                if has_truth { ", true" } else { "" }
            ),
            rows: vec![vec![p]],
            levels: Vec::new(),
        })
    }

    /// A sensor's errors (`main`) and, when the states carry them, its turn-on biases.
    fn sensor(
        &self,
        stem: &'static str,
        what: &str,
        main: &[Entry; 3],
        turn_on: Option<&[Entry; 3]>,
        lacks: &mut Vec<(&'static str, String)>,
    ) -> Option<Figure> {
        // The biases drawn only when the states carry them.
        let turn_on = turn_on.filter(|b| self.d.coupled.len() >= b[0].index + 3);
        // A truth of the newer layout carries the turn-on bias apart (its drift entries
        // are the Gauss-Markov part); an older one only the whole error.
        let truth_splits = turn_on.is_some_and(|b| self.truth_has(b[0].index));
        let mut top = Vec::new();
        for (k, &e) in main.iter().enumerate() {
            let Some(mut p) = self.estimate_panel(e) else {
                lacks.push(not_drawn(e.name));
                continue;
            };
            // A truth of the whole sensor error: with a turn-on bias estimated the
            // comparable estimate is their sum.
            if !truth_splits
                && let Some(b) = turn_on.map(|b| b[k])
                && let (Some(x), Some(bias)) =
                    (self.d.coupled.state(e.index), self.d.coupled.state(b.index))
            {
                let sum: Vec<f64> = x.iter().zip(bias).map(|(x, b)| (x + b) * e.scale).collect();
                p.lines
                    .push(line("estimate + turn-on bias", PURPLE, &self.t, &sum, 1));
            }
            top.push(p);
        }
        let mut rows = Vec::new();
        if !top.is_empty() {
            rows.push(top);
        }
        let mut caption = format!("{what}: estimate with its +-3 sigma band");
        if let Some(turn_on) = turn_on {
            let bottom: Vec<Panel> = turn_on
                .iter()
                .filter_map(|&b| {
                    let p = self.estimate_panel(b);
                    if p.is_none() {
                        lacks.push(not_drawn(b.name));
                    }
                    p
                })
                .collect();
            if !bottom.is_empty() {
                caption.push_str("; below the turn-on biases (random constants)");
                rows.push(bottom);
            }
        }
        if rows.is_empty() {
            return None;
        }
        if truth_splits {
            caption.push_str("; the true values from the simulation");
        } else if self.truth_has(main[0].index) {
            caption.push_str("; the true error (all its terms) from the simulation");
        }
        Some(Figure {
            stem,
            caption,
            rows,
            levels: Vec::new(),
        })
    }
}

fn not_drawn(what: &str) -> (&'static str, String) {
    (
        "empty",
        format!("{what}: no finite value in the bag, not drawn"),
    )
}

/// Draws `f` on `root` (sized [`Figure::size`]).
pub(super) fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    d: &Data,
    f: &Figure,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (xl, ts) = d.time_unit();
    let x_max = d.t.last().copied().unwrap_or(1.0) / ts;
    let rows_h = ROW_H * u32::try_from(f.rows.len()).unwrap_or(0);
    let (top, bottom) = root.split_vertically(rows_h);
    if !f.rows.is_empty() {
        let rows = top.split_evenly((f.rows.len(), 1));
        for (area, row) in rows.iter().zip(&f.rows) {
            let cells = area.split_evenly((1, row.len().max(1)));
            for (a, p) in cells.iter().zip(row) {
                draw_panel(a, p, x_max)?;
            }
        }
    }
    if !f.levels.is_empty() {
        draw_level_rows(&bottom, &f.levels, &scaled(&d.t, ts), x_max, xl)?;
    }
    root.present()
}
