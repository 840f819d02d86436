//! The results bag read into time series: every `/ins_health/state`, and
//! `/ins_health/nominal` and `/sim/truth` when present. Which error model wrote the
//! states (`InsHealth.error_model`) decides which report is drawn.

use std::collections::HashMap;
use std::path::Path;

use super::ReportError;
use crate::estimation::units::{DEG_PER_HOUR, ns_to_s};
use crate::io::bag::BagReader;
use crate::io::msgs::{self, InsHealth, NominalEstimate, SimTruth};
use crate::io::topics;

/// The error model of a results bag's states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(super) enum Model {
    /// One Schuler loop per channel (the paper's); also bags older than the field.
    #[default]
    Paper,
    /// The navigation-frame error model of a strapdown INS.
    Coupled,
}

impl Model {
    /// From `InsHealth.error_model`: `"coupled"`, else the paper's (`"paper"`, or empty
    /// in a bag written before the field existed).
    pub(super) fn of(error_model: &str) -> Self {
        if error_model == "coupled" {
            Model::Coupled
        } else {
            Model::Paper
        }
    }
}

/// Entries of `coupled_state` as published (InsHealth.msg): indices 0..=12.
pub(super) const COUPLED_LEN: usize = 13;

/// One channel's time series (all messages, SI except where noted).
#[derive(Debug, Default, Clone)]
pub(super) struct Chan {
    pub(super) delta: Vec<f64>,
    pub(super) delta_sd: Vec<f64>,
    pub(super) nu: Vec<f64>,
    pub(super) tau: [Vec<f64>; 3],
    pub(super) sigma_dh: [Vec<f64>; 3],
    /// Drift driving-noise intensity q_w and its bounds, rad^2/s^3.
    pub(super) q: [Vec<f64>; 3],
    pub(super) glr: Vec<f64>,
    pub(super) nis: Vec<f64>,
    pub(super) level: Vec<u8>,
}

#[derive(Debug, Default, Clone)]
pub(super) struct Nominal {
    pub(super) t: Vec<f64>,
    pub(super) delta: Vec<f64>,
    pub(super) delta_sd: Vec<f64>,
    pub(super) nu: Vec<f64>,
    pub(super) stamp: Vec<i64>,
}

/// The coupled model's own series, one value per state (coupled bags only).
#[derive(Debug, Default, Clone)]
pub(super) struct Coupled {
    /// `coupled_state[i]` and `coupled_sigma[i]` as columns, one per entry, as long as
    /// the longest vector seen (NaN where a state has fewer entries). SI.
    pub(super) x: Vec<Vec<f64>>,
    pub(super) sd: Vec<Vec<f64>>,
    /// Aid latency: compensated, identified, 95 % bounds (s).
    pub(super) latency: [Vec<f64>; 4],
    /// Overall level.
    pub(super) level: Vec<u8>,
    /// Edge statistic per channel (chi-square(1)).
    pub(super) edge: [Vec<f64>; 2],
    /// States whose `coupled_state` has fewer than [`COUPLED_LEN`] entries.
    pub(super) short: usize,
}

impl Coupled {
    fn push(&mut self, h: &InsHealth) {
        let n = self.level.len();
        let len = h.coupled_state.len();
        if len < COUPLED_LEN {
            self.short += 1;
        }
        for cols in [&mut self.x, &mut self.sd] {
            while cols.len() < len {
                cols.push(vec![f64::NAN; n]);
            }
        }
        let at = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(f64::NAN);
        for (i, c) in self.x.iter_mut().enumerate() {
            c.push(at(&h.coupled_state, i));
        }
        for (i, c) in self.sd.iter_mut().enumerate() {
            c.push(at(&h.coupled_sigma, i));
        }
        for (v, x) in self.latency.iter_mut().zip([
            h.aid_latency_compensated,
            h.aid_latency,
            h.aid_latency_lo,
            h.aid_latency_hi,
        ]) {
            v.push(x);
        }
        for (k, v) in self.edge.iter_mut().enumerate() {
            v.push(at(&h.edge_statistic, k));
        }
        self.level.push(h.level);
    }

    /// Column `i` of the state, if any state had that entry.
    pub(super) fn state(&self, i: usize) -> Option<&[f64]> {
        self.x.get(i).map(Vec::as_slice)
    }

    /// Column `i` of the standard deviations (NaN-filled when the bag has none).
    pub(super) fn sigma(&self, i: usize) -> Vec<f64> {
        self.sd
            .get(i)
            .cloned()
            .unwrap_or_else(|| vec![f64::NAN; self.level.len()])
    }

    /// Entries that at least one state has.
    pub(super) fn len(&self) -> usize {
        self.x.len()
    }
}

/// The strapdown simulator's truth of the coupled state at one stamp.
#[derive(Debug, Clone)]
pub(super) struct CoupledTruth {
    /// In the order of `coupled_state` (SI).
    pub(super) state: Vec<f64>,
    /// True aid latency, s.
    pub(super) aid_latency: f64,
}

#[derive(Debug, Default, Clone)]
pub(super) struct Data {
    pub(super) model: Model,
    pub(super) t: Vec<f64>,
    pub(super) stamp: Vec<i64>,
    pub(super) ch: [Chan; 2],
    pub(super) nominal: [Nominal; 2],
    pub(super) truth: [HashMap<i64, f64>; 2],
    pub(super) true_model: Option<[(f64, f64); 2]>,
    /// The coupled model's series (empty for the paper's).
    pub(super) coupled: Coupled,
    /// Truth of the coupled state by stamp (strapdown simulations only).
    pub(super) truth_coupled: HashMap<i64, CoupledTruth>,
    pub(super) last: InsHealth,
    pub(super) hours: bool,
    pub(super) truth_count: usize,
    pub(super) nominal_count: usize,
    pub(super) skipped: usize,
    /// States of another error model than the first state's, skipped.
    pub(super) other_model: usize,
    t0: Option<i64>,
}

impl Data {
    pub(super) fn load(path: &Path) -> Result<Self, ReportError> {
        let reader = BagReader::open_recover(path).map_err(ReportError::Open)?;
        let mut d = Data::default();
        for m in reader.messages() {
            match &*m.topic {
                topics::STATE_IN_BAG => match InsHealth::from_cdr(&m.data) {
                    Ok(h) => d.push_state(h),
                    Err(_) => d.skipped += 1,
                },
                topics::NOMINAL => match msgs::decode_cdr::<NominalEstimate>(&m.data) {
                    Ok(n) => d.push_nominal(&n),
                    Err(_) => d.skipped += 1,
                },
                topics::TRUTH => match SimTruth::from_cdr(&m.data) {
                    Ok(tr) => d.push_truth(tr),
                    Err(_) => d.skipped += 1,
                },
                _ => {}
            }
        }
        d.finish(path)
    }

    /// One `/ins_health/state`; the first one decides the model.
    pub(super) fn push_state(&mut self, h: InsHealth) {
        if h.channels.len() < 2 {
            self.skipped += 1;
            return;
        }
        let model = Model::of(&h.error_model);
        if self.t0.is_none() {
            self.model = model;
        } else if model != self.model {
            self.other_model += 1;
            return;
        }
        let stamp = h.header.stamp.as_nanos();
        let t0 = *self.t0.get_or_insert(stamp);
        self.t.push(ns_to_s(stamp - t0));
        self.stamp.push(stamp);
        for (c, s) in self.ch.iter_mut().zip(&h.channels) {
            c.delta.push(s.state[1]);
            c.delta_sd.push(s.covariance[5].max(0.0).sqrt());
            c.nu.push(s.innovation / s.innovation_sigma);
            for (v, x) in c.tau.iter_mut().zip([s.tau_w, s.tau_w_lo, s.tau_w_hi]) {
                v.push(x);
            }
            for (v, x) in c
                .sigma_dh
                .iter_mut()
                .zip([s.sigma_w, s.sigma_w_lo, s.sigma_w_hi])
            {
                v.push(x / DEG_PER_HOUR);
            }
            for (v, x) in c.q.iter_mut().zip([s.q_w, s.q_w_lo, s.q_w_hi]) {
                v.push(x);
            }
            c.glr.push(s.glr);
            c.nis.push(s.nis_block);
            c.level.push(s.level);
        }
        if self.model == Model::Coupled {
            self.coupled.push(&h);
        }
        self.last = h;
    }

    /// One `/ins_health/nominal`.
    pub(super) fn push_nominal(&mut self, n: &NominalEstimate) {
        self.nominal_count += 1;
        let stamp = n.header.stamp.as_nanos();
        for (c, s) in self.nominal.iter_mut().zip(&n.channels) {
            c.stamp.push(stamp);
            c.delta.push(s.state[1]);
            c.delta_sd.push(s.covariance[5].max(0.0).sqrt());
            c.nu.push(s.innovation / s.innovation_sigma);
        }
    }

    /// One `/sim/truth`.
    pub(super) fn push_truth(&mut self, tr: SimTruth) {
        self.truth_count += 1;
        let stamp = tr.header.stamp.as_nanos();
        for (c, s) in self.truth.iter_mut().zip(&tr.channels) {
            c.insert(stamp, s.state[1]);
        }
        if let [e, n, ..] = tr.channels.as_slice() {
            self.true_model = Some([
                (e.tau_w, e.sigma_w / DEG_PER_HOUR),
                (n.tau_w, n.sigma_w / DEG_PER_HOUR),
            ]);
        }
        if !tr.coupled_state.is_empty() {
            self.truth_coupled.insert(
                stamp,
                CoupledTruth {
                    state: tr.coupled_state,
                    aid_latency: tr.aid_latency,
                },
            );
        }
    }

    /// After the last message: the nominal filter's times, the time unit.
    pub(super) fn finish(mut self, path: &Path) -> Result<Self, ReportError> {
        let Some(t0) = self.t0 else {
            return Err(ReportError::NoStates {
                file: path.to_path_buf(),
            });
        };
        for n in &mut self.nominal {
            n.t = n.stamp.iter().map(|&s| ns_to_s(s - t0)).collect();
        }
        self.hours = self.t.last().is_some_and(|&t| t > 3.0 * 3600.0);
        Ok(self)
    }

    pub(super) fn time_unit(&self) -> (&'static str, f64) {
        if self.hours {
            ("time from start (h)", 3600.0)
        } else {
            ("time from start (min)", 60.0)
        }
    }

    pub(super) fn has_truth(&self) -> bool {
        self.truth_count > 0
    }

    pub(super) fn has_nominal(&self) -> bool {
        self.nominal_count > 0
    }
}
