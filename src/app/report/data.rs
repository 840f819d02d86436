//! The results bag read into time series: every `/ins_health/state`, and
//! `/ins_health/nominal` and `/sim/truth` when present.

use std::collections::HashMap;
use std::path::Path;

use super::ReportError;
use crate::estimation::units::{DEG_PER_HOUR, ns_to_s};
use crate::io::bag::BagReader;
use crate::io::msgs::{self, InsHealth, NominalEstimate, SimTruth};
use crate::io::topics;

/// One channel's time series (all messages, SI except where noted).
#[derive(Debug, Default, Clone)]
pub(super) struct Chan {
    pub(super) delta: Vec<f64>,
    pub(super) delta_sd: Vec<f64>,
    pub(super) nu: Vec<f64>,
    pub(super) tau: [Vec<f64>; 3],
    pub(super) sigma_dh: [Vec<f64>; 3],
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

#[derive(Debug, Default, Clone)]
pub(super) struct Data {
    pub(super) t: Vec<f64>,
    pub(super) stamp: Vec<i64>,
    pub(super) ch: [Chan; 2],
    pub(super) nominal: [Nominal; 2],
    pub(super) truth: [HashMap<i64, f64>; 2],
    pub(super) true_model: Option<[(f64, f64); 2]>,
    pub(super) last: InsHealth,
    pub(super) hours: bool,
    pub(super) truth_count: usize,
    pub(super) nominal_count: usize,
    pub(super) skipped: usize,
}

impl Data {
    pub(super) fn load(path: &Path) -> Result<Self, ReportError> {
        let reader = BagReader::open_recover(path).map_err(ReportError::Open)?;
        let mut d = Data::default();
        let mut t0: Option<i64> = None;
        for m in reader.messages() {
            match &*m.topic {
                topics::STATE_IN_BAG => {
                    let Ok(h) = InsHealth::from_cdr(&m.data) else {
                        d.skipped += 1;
                        continue;
                    };
                    if h.channels.len() < 2 {
                        d.skipped += 1;
                        continue;
                    }
                    let stamp = h.header.stamp.as_nanos();
                    let t0 = *t0.get_or_insert(stamp);
                    d.t.push(ns_to_s(stamp - t0));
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
                topics::NOMINAL => {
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
                topics::TRUTH => {
                    let Ok(tr) = SimTruth::from_cdr(&m.data) else {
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
            n.t = n.stamp.iter().map(|&s| ns_to_s(s - t0)).collect();
        }
        d.hours = d.t.last().is_some_and(|&t| t > 3.0 * 3600.0);
        Ok(d)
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

// ---------------------------------------------------------------------------------------
// decimation
