//! The four figures of a channel and the panels each is made of: the paper's Figs. 3-6
//! (tilt and its estimates; the estimation error with its +-3 sigma band, or the
//! normalised innovations without a truth), the identification, and the statistics.

use super::data::Data;
use super::plot::{
    BLUE, Band, GREEN_, GREY, Line, ORANGE, PURPLE, Panel, RED_, band, decimate, scaled,
};
use super::{ARCSEC_PER_RAD, AXES, COLUMNS};
use crate::estimation::units::DEG_PER_HOUR;
use plotters::style::RGBColor;

/// Which figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Fig {
    Delta,
    Error,
    Ident,
    Stats,
}

const NO_NOMINAL: &str = "no /ins_health/nominal: replay with --with-nominal";

impl Fig {
    pub(super) const ALL: [Fig; 4] = [Fig::Delta, Fig::Error, Fig::Ident, Fig::Stats];

    pub(super) fn stem(self, k: usize) -> String {
        let n = match self {
            Fig::Delta => "delta",
            Fig::Error => "error",
            Fig::Ident => "identification",
            Fig::Stats => "statistics",
        };
        format!("{n}_{}", AXES[k])
    }

    pub(super) fn caption(self, d: &Data, k: usize) -> String {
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

    /// The two panels of this figure for channel `k`.
    pub(super) fn panels(self, d: &Data, k: usize) -> Vec<Panel> {
        let c = Ctx::new(d, k);
        match self {
            Fig::Delta => c.delta(),
            Fig::Error if d.has_truth() => c.error(),
            Fig::Error => c.innovations(),
            Fig::Ident => c.identification(),
            Fig::Stats => c.statistics(),
        }
    }
}

/// One channel's series on the plot's time axis.
struct Ctx<'a> {
    d: &'a Data,
    k: usize,
    x_label: &'static str,
    /// Times of the estimator's states and of the nominal filter's estimates.
    t: Vec<f64>,
    tn: Vec<f64>,
}

fn arcsec(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| x * ARCSEC_PER_RAD).collect()
}

pub(super) fn line(label: &str, color: RGBColor, t: &[f64], y: &[f64], width: u32) -> Line {
    Line {
        label: label.to_string(),
        color,
        points: decimate(t, y, COLUMNS),
        width,
        markers: false,
    }
}

/// `p` on a log axis with an identified parameter `v` (estimate, low, high) as a line
/// named `label` inside its 95 % band.
pub(super) fn log_identified(mut p: Panel, t: &[f64], v: &[Vec<f64>; 3], label: &str) -> Panel {
    let log = |v: &[f64]| v.iter().map(|x| x.log10()).collect::<Vec<f64>>();
    p.log_y = true;
    p.bands.push(Band {
        label: "95 % interval".into(),
        color: BLUE,
        polygon: band(t, &log(&v[1]), &log(&v[2]), COLUMNS),
    });
    p.lines.push(line(label, BLUE, t, &log(&v[0]), 2));
    p
}

impl<'a> Ctx<'a> {
    fn new(d: &'a Data, k: usize) -> Self {
        let (x_label, ts) = d.time_unit();
        Self {
            d,
            k,
            x_label,
            t: scaled(&d.t, ts),
            tn: scaled(&d.nominal[k].t, ts),
        }
    }

    fn panel(&self, title: String, y_label: &str) -> Panel {
        Panel::new(title, self.x_label, y_label)
    }

    fn title(&self, what: &str) -> String {
        format!("{}: {what}", AXES[self.k])
    }

    /// The true tilt at each stamp (NaN where the bag has no truth for it).
    fn truth_at(&self, stamps: &[i64]) -> Vec<f64> {
        let truth = &self.d.truth[self.k];
        stamps
            .iter()
            .map(|s| truth.get(s).copied().unwrap_or(f64::NAN))
            .collect()
    }

    /// Paper Figs. 3 and 5: the tilt and its estimates.
    fn delta(&self) -> Vec<Panel> {
        let (d, c, nom) = (self.d, &self.d.ch[self.k], &self.d.nominal[self.k]);
        let truth = arcsec(&self.truth_at(&d.stamp));
        let mut a = self.panel(self.title("estimator"), "delta (arcsec)");
        let mut b = self.panel(self.title("plain nominal filter"), "delta (arcsec)");
        if d.has_truth() {
            a.lines.push(line("true delta", GREY, &self.t, &truth, 1));
            b.lines.push(line("true delta", GREY, &self.t, &truth, 1));
        }
        a.lines
            .push(line("estimate", BLUE, &self.t, &arcsec(&c.delta), 2));
        if d.has_nominal() {
            b.lines
                .push(line("estimate", ORANGE, &self.tn, &arcsec(&nom.delta), 2));
        } else {
            b.note = Some(NO_NOMINAL.into());
        }
        vec![a, b]
    }

    /// One filter's estimation error of the tilt with its +-3 sigma band.
    fn error_panel(
        &self,
        title: String,
        (t, stamps): (&[f64], &[i64]),
        (est, sd): (&[f64], &[f64]),
        color: RGBColor,
    ) -> Panel {
        let err: Vec<f64> = est
            .iter()
            .zip(&self.truth_at(stamps))
            .map(|(e, x)| (e - x) * ARCSEC_PER_RAD)
            .collect();
        let s3: Vec<f64> = sd.iter().map(|s| 3.0 * s * ARCSEC_PER_RAD).collect();
        let neg: Vec<f64> = s3.iter().map(|s| -s).collect();
        let mut p = self.panel(title, "delta error (arcsec)");
        p.bands.push(Band {
            label: "+-3 sigma".into(),
            color,
            polygon: band(t, &neg, &s3, COLUMNS),
        });
        p.lines.push(line("estimate - truth", color, t, &err, 1));
        p
    }

    /// Paper Figs. 4 and 6: the estimation error with its predicted band.
    fn error(&self) -> Vec<Panel> {
        let (d, c, nom) = (self.d, &self.d.ch[self.k], &self.d.nominal[self.k]);
        let a = self.error_panel(
            self.title("estimator error"),
            (&self.t, &d.stamp),
            (&c.delta, &c.delta_sd),
            BLUE,
        );
        let mut b = self.error_panel(
            self.title("plain nominal filter error"),
            (&self.tn, &nom.stamp),
            (&nom.delta, &nom.delta_sd),
            ORANGE,
        );
        if !d.has_nominal() {
            b.note = Some(NO_NOMINAL.into());
        }
        vec![a, b]
    }

    /// Without a truth: the normalised innovations against +-3.
    fn innovations(&self) -> Vec<Panel> {
        let (c, nom) = (&self.d.ch[self.k], &self.d.nominal[self.k]);
        let mk = |title: String, t: &[f64], nu: &[f64], color| {
            let mut p = self.panel(title, "nu / sqrt(S) (1)");
            let n = t.len();
            p.bands.push(Band {
                label: "+-3 bounds".into(),
                color: GREY,
                polygon: band(t, &vec![-3.0; n], &vec![3.0; n], COLUMNS),
            });
            p.lines.push(line("normalised innovation", color, t, nu, 1));
            p.note = Some("no /sim/truth in the bag: the estimation error needs the truth".into());
            p
        };
        vec![
            mk(self.title("estimator"), &self.t, &c.nu, BLUE),
            mk(
                self.title("plain nominal filter"),
                &self.tn,
                &nom.nu,
                ORANGE,
            ),
        ]
    }

    /// One identified parameter with its interval, the nominal and the true value
    /// (log axis).
    fn ident_panel(
        &self,
        (title, unit): (String, &str),
        v: &[Vec<f64>; 3],
        nominal: f64,
        truth: Option<f64>,
    ) -> Panel {
        let (t, n) = (&self.t, self.t.len());
        let mut p = log_identified(self.panel(title, unit), t, v, "identified");
        p.lines
            .push(line("nominal", ORANGE, t, &vec![nominal.log10(); n], 2));
        if let Some(tv) = truth {
            p.lines
                .push(line("true", GREEN_, t, &vec![tv.log10(); n], 2));
        }
        p
    }

    fn identification(&self) -> Vec<Panel> {
        let (c, k) = (&self.d.ch[self.k], self.k);
        let last = self.d.last.channels.get(k);
        let tm = self.d.true_model.map(|m| m[k]);
        vec![
            self.ident_panel(
                (self.title("tau_w"), "tau_w (s, log)"),
                &c.tau,
                last.map_or(f64::NAN, |l| l.tau_w_nominal),
                tm.map(|m| m.0),
            ),
            self.ident_panel(
                (self.title("sigma_w"), "sigma_w (deg/h, log)"),
                &c.sigma_dh,
                last.map_or(f64::NAN, |l| l.sigma_w_nominal / DEG_PER_HOUR),
                tm.map(|m| m.1),
            ),
        ]
    }

    /// The GLR (log axis) and the block NIS with their thresholds.
    fn statistics(&self) -> Vec<Panel> {
        let c = &self.d.ch[self.k];
        let last = self.d.last.channels.get(self.k);
        let (t, n) = (&self.t, self.t.len());
        let log = |v: &[f64]| v.iter().map(|x| x.max(1e-3).log10()).collect::<Vec<f64>>();
        let mut a = self.panel(self.title("GLR statistic"), "GLR (1, log)");
        a.log_y = true;
        a.lines.push(line("GLR", BLUE, t, &log(&c.glr), 1));
        let glr_threshold = last.map_or(f64::NAN, |l| l.glr_threshold);
        a.lines.push(line(
            "threshold",
            RED_,
            t,
            &vec![glr_threshold.max(1e-3).log10(); n],
            2,
        ));
        let mut b = self.panel(self.title("block NIS"), "block NIS (1)");
        b.lines.push(line("block NIS", PURPLE, t, &c.nis, 1));
        let nis_threshold = last.map_or(f64::NAN, |l| l.nis_threshold);
        b.lines
            .push(line("threshold", RED_, t, &vec![nis_threshold; n], 2));
        vec![a, b]
    }
}
