//! The coupled report's identification and health-statistics figures.

use super::*;

impl Ctx<'_> {
    /// One identified parameter (log axis): east's, and north's where it differs; the
    /// nominal and the true value.
    fn ident_panel(
        &self,
        (title, unit): (&str, &str),
        v: [&[Vec<f64>; 3]; 2],
        nominal: f64,
        truth: Option<f64>,
    ) -> Option<Panel> {
        let log = |v: &[f64]| v.iter().map(|x| x.log10()).collect::<Vec<f64>>();
        if !any_finite(&log(&v[0][0])) {
            return None;
        }
        let (t, n) = (&self.t, self.t.len());
        let shared = same(&v[0][0], &v[1][0]);
        let label = if shared {
            "identified"
        } else {
            "identified, east"
        };
        let mut p = log_identified(self.panel(title, unit), t, v[0], label);
        if !shared {
            p.lines
                .push(line("identified, north", PURPLE, t, &log(&v[1][0]), 2));
        }
        if nominal.is_finite() {
            p.lines
                .push(line("nominal", ORANGE, t, &vec![nominal.log10(); n], 2));
        }
        if let Some(tv) = truth {
            p.lines
                .push(line("true", GREEN_, t, &vec![tv.log10(); n], 2));
        }
        Some(p)
    }

    /// `tau_w`, `sigma_w`, `q_w` with their 95 % intervals.
    pub(super) fn identification(&self, lacks: &mut Vec<(&'static str, String)>) -> Option<Figure> {
        let [e, n] = &self.d.ch;
        let last = self.d.last.channels.first();
        let nom = |f: fn(&crate::io::msgs::ChannelHealth) -> f64| last.map_or(f64::NAN, f);
        let (tau_n, sigma_n) = (nom(|c| c.tau_w_nominal), nom(|c| c.sigma_w_nominal));
        let tm = self.d.true_model.map(|m| m[0]);
        let q_dh: [[Vec<f64>; 3]; 2] = [e, n].map(|c| c.q.clone().map(|v| times(&v, Q_UNIT)));
        let shared = same(&e.tau[0], &n.tau[0]) && same(&e.sigma_dh[0], &n.sigma_dh[0]);
        let suffix = if shared { " (shared by the axes)" } else { "" };
        let panels = [
            (
                format!("tau_w{suffix}"),
                "tau_w (s, log)",
                [&e.tau, &n.tau],
                tau_n,
                tm.map(|m| m.0),
            ),
            (
                format!("sigma_w{suffix}"),
                "sigma_w (deg/h, log)",
                [&e.sigma_dh, &n.sigma_dh],
                sigma_n / DEG_PER_HOUR,
                tm.map(|m| m.1),
            ),
            (
                format!("q_w = 2 sigma_w^2 / tau_w{suffix}"),
                "q_w ((deg/h)^2/h, log)",
                [&q_dh[0], &q_dh[1]],
                2.0 * sigma_n * sigma_n / tau_n * Q_UNIT,
                tm.map(|(tau, s_dh)| 2.0 * s_dh * s_dh / tau * 3600.0),
            ),
        ];
        let mut row = Vec::new();
        for (title, unit, v, nominal, truth) in panels {
            match self.ident_panel((&title, unit), v, nominal, truth) {
                Some(p) => row.push(p),
                None => lacks.push(not_drawn(&title)),
            }
        }
        if row.is_empty() {
            return None;
        }
        Some(Figure {
            stem: "identification",
            caption: format!(
                "Identified gyro-drift model (correlation time tau_w, standard deviation sigma_w, driving-noise intensity q_w) with 95 % intervals, the nominal{} value",
                if tm.is_some() { " and the true" } else { "" }
            ),
            rows: vec![row],
            levels: Vec::new(),
        })
    }

    /// Both channels' `series` in `p`: one line when they are the same (the coupled
    /// model's joint statistics), else one per channel.
    fn per_channel(&self, p: &mut Panel, what: &str, series: [&[f64]; 2], width: u32) {
        if same(series[0], series[1]) {
            p.lines.push(line(
                &format!("{what} (joint: east = north)"),
                BLUE,
                &self.t,
                series[0],
                width,
            ));
        } else {
            for (k, (s, color)) in series.iter().zip([BLUE, PURPLE]).enumerate() {
                p.lines.push(line(
                    &format!("{what} {}", AXES[k]),
                    color,
                    &self.t,
                    s,
                    width,
                ));
            }
        }
    }

    /// GLR, block NIS, edge statistic and the normalised innovations; the levels.
    pub(super) fn statistics(&self, lacks: &mut Vec<(&'static str, String)>) -> Option<Figure> {
        let [e, n] = &self.d.ch;
        let last = self.d.last.channels.first();
        let n_t = self.t.len();
        let log = |v: &[f64]| v.iter().map(|x| x.max(1e-3).log10()).collect::<Vec<f64>>();
        let mut panels = Vec::new();

        if any_finite(&e.glr) || any_finite(&n.glr) {
            let mut p = self.panel("windowed GLR against its threshold", "GLR (1, log)");
            p.log_y = true;
            self.per_channel(&mut p, "GLR", [&log(&e.glr), &log(&n.glr)], 1);
            let th = last.map_or(f64::NAN, |l| l.glr_threshold);
            p.lines.push(line(
                "threshold",
                RED_,
                &self.t,
                &vec![th.max(1e-3).log10(); n_t],
                2,
            ));
            panels.push(p);
        } else {
            lacks.push(not_drawn("GLR"));
        }

        if any_finite(&e.nis) || any_finite(&n.nis) {
            let mut p = self.panel("block NIS against its raise threshold", "block NIS (1)");
            self.per_channel(&mut p, "block NIS", [&e.nis, &n.nis], 1);
            let th = last.map_or(f64::NAN, |l| l.nis_threshold);
            p.lines
                .push(line("raise threshold", RED_, &self.t, &vec![th; n_t], 2));
            panels.push(p);
        } else {
            lacks.push(not_drawn("block NIS"));
        }

        let edge = &self.d.coupled.edge;
        if any_finite(&edge[0]) || any_finite(&edge[1]) {
            let mut p = self.panel(
                "edge statistic (score test at the box's edge)",
                "edge statistic (chi-square(1))",
            );
            self.per_channel(&mut p, "edge statistic", [&edge[0], &edge[1]], 1);
            p.lines.push(line(
                "threshold",
                RED_,
                &self.t,
                &vec![self.d.last.edge_threshold; n_t],
                2,
            ));
            panels.push(p);
        } else {
            lacks.push(not_drawn("edge statistic"));
        }

        if any_finite(&e.nu) || any_finite(&n.nu) {
            let mut p = self.panel("normalised velocity innovations", "nu / sqrt(S) (1)");
            p.bands.push(Band {
                label: "+-3 bounds".into(),
                color: GREY,
                polygon: band(&self.t, &vec![-3.0; n_t], &vec![3.0; n_t], COLUMNS),
            });
            self.per_channel(&mut p, "innovation", [&e.nu, &n.nu], 1);
            panels.push(p);
        } else {
            lacks.push(not_drawn("normalised innovations"));
        }

        let levels = vec![
            ("overall".to_string(), self.d.coupled.level.clone()),
            ("east".to_string(), e.level.clone()),
            ("north".to_string(), n.level.clone()),
        ];
        let mut rows = Vec::new();
        let mut it = panels.into_iter();
        loop {
            let row: Vec<Panel> = it.by_ref().take(2).collect();
            if row.is_empty() {
                break;
            }
            rows.push(row);
        }
        Some(Figure {
            stem: "statistics",
            caption:
                "Health statistics with their thresholds; the levels over time (OK green, WARN yellow, ERROR red, STALE grey)"
                    .into(),
            rows,
            levels,
        })
    }
}
