//! `ins-health evaluate`: the paper's experiment as numbers.
//!
//! On the same simulated data three filters run side by side: the estimator (bank,
//! M1-M6), the plain filter with the nominal model (the paper's M1-M4 alone, Figs. 3-4)
//! and a clairvoyant filter with the true parameters (the limit). Per run and channel
//! it measures the tilt error against the predicted SD, the NEES, the identified model
//! at 1 h, 2 h and the end, and when the health flags rise. [`summarise`] aggregates
//! Monte Carlo runs; the acceptance tests and the README's table are built on it.

pub mod health;
pub mod strapdown;

use nalgebra::{Matrix4, Vector4};
use rayon::prelude::*;

use crate::estimation::estimator::{Estimator, Event, Input, Update};
use crate::estimation::kalman::FixedFilter;
use crate::estimation::model::{DELTA, GyroModel};
use crate::estimation::units::{DEG_PER_HOUR, NS_PER_S, ns_to_s};
use crate::params::EstimatorParams;
use crate::sim::{SimConfig, SimEvent, Simulator, Truth};

/// Metrics start "after 2 h" at this time, s.
pub(crate) const SETTLED_AFTER: f64 = 7200.0;

/// NEES is sampled every this many seconds for the Monte Carlo mean.
pub const NEES_PERIOD: f64 = 1.0;

/// The filters compared.
pub const FILTERS: [&str; 3] = ["estimator", "nominal", "clairvoyant"];

/// One filter's figures on one channel of one run.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct FilterRun {
    /// Samples with |delta - deltahat| > 3 sigma, whole run.
    pub outside_all: u64,
    /// Samples, whole run.
    pub samples_all: u64,
    /// Samples with |delta - deltahat| > 3 sigma after 2 h.
    pub outside_settled: u64,
    /// Samples after 2 h.
    pub samples_settled: u64,
    /// Sum of (delta - deltahat)^2 after 2 h, rad^2.
    pub sq_err_settled: f64,
    /// NEES (4 states) every [`NEES_PERIOD`].
    #[serde(skip)]
    pub nees: Vec<f64>,
}

impl FilterRun {
    fn record(
        &mut self,
        t: f64,
        truth: &Vector4<f64>,
        x: &Vector4<f64>,
        p: &Matrix4<f64>,
        nees_due: bool,
    ) {
        let e = truth - x;
        let sd = p[(DELTA, DELTA)].max(0.0).sqrt();
        let outside = e[DELTA].abs() > 3.0 * sd;
        self.samples_all += 1;
        self.outside_all += u64::from(outside);
        if t >= SETTLED_AFTER {
            self.samples_settled += 1;
            self.outside_settled += u64::from(outside);
            self.sq_err_settled += e[DELTA] * e[DELTA];
        }
        if nees_due {
            // P in SI spans 1e-2 .. 1e-16: scale to unit diagonal before inverting.
            let d = Vector4::from_fn(|i, _| p[(i, i)].max(f64::MIN_POSITIVE).sqrt());
            let pn = Matrix4::from_fn(|i, j| p[(i, j)] / (d[i] * d[j]));
            let en = Vector4::from_fn(|i, _| e[i] / d[i]);
            let nees = pn
                .cholesky()
                .map(|c| en.dot(&c.solve(&en)))
                .unwrap_or(f64::INFINITY);
            self.nees.push(nees);
        }
    }
}

/// The identified model at a moment, relative to the truth.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct IdentAt {
    /// Time, s.
    pub t: f64,
    /// q_hat / q_true.
    pub q_ratio: f64,
    /// sigma_hat / sigma_true.
    pub sigma_ratio: f64,
    /// tau_hat / tau_true.
    pub tau_ratio: f64,
    /// The interval contains the true tau and sigma.
    pub interval_contains_truth: bool,
}

/// Everything measured on one channel of one run.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ChannelRun {
    /// Per filter, in [`FILTERS`] order.
    pub filters: [FilterRun; 3],
    /// Identification at 1 h, 2 h and at the end.
    pub ident: Vec<IdentAt>,
    /// First time the mismatch flag rose, s.
    pub mismatch_at: Option<f64>,
    /// First time the block-NIS flag rose, s.
    pub nis_raised_at: Option<f64>,
    /// Times the block-NIS flag rose.
    pub nis_raises: u64,
    /// Largest GLR statistic seen.
    pub glr_max: f64,
    /// When it was largest, s.
    pub glr_max_at: f64,
}

/// One simulated flight.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Run {
    /// Seed.
    pub seed: u64,
    /// Duration, s.
    pub duration: f64,
    /// East, north.
    pub channels: [ChannelRun; 2],
    /// Wall time of the run, s.
    pub wall_s: f64,
}

/// What to evaluate.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Truth.
    pub sim: SimConfig,
    /// Estimator parameters (their nominal model is the "nominal" filter's).
    pub params: EstimatorParams,
}

impl Scenario {
    /// The paper's experiment: truth 1 deg/h, 3600 s; nominal 0.01 deg/h, 360 s.
    pub fn paper(hours: f64, seed: u64) -> Self {
        let params = EstimatorParams {
            error_model: crate::params::ErrorModel::Paper,
            tau_w_nominal: 360.0,
            sigma_w_nominal: 0.01 * DEG_PER_HOUR,
            ..EstimatorParams::default()
        };
        Self {
            sim: SimConfig::paper(hours * 3600.0, seed),
            params,
        }
    }

    /// The paper's truth with a nominal model equal to it (no mismatch).
    pub fn matched(hours: f64, seed: u64) -> Self {
        let mut s = Self::paper(hours, seed);
        s.params.tau_w_nominal = s.sim.gyro.tau;
        s.params.sigma_w_nominal = s.sim.gyro.sigma;
        s
    }
}

/// Runs one flight of `scenario`.
pub(crate) fn run(scenario: &Scenario) -> Run {
    let started = std::time::Instant::now();
    let p = &scenario.params;
    let sim = Simulator::new(scenario.sim.clone());
    let truth_gyro = scenario.sim.gyro;
    let nominal = p.nominal_gyro();
    let fixed = |g| FixedFilter::reference(p, g);
    let mut plain = [fixed(nominal), fixed(nominal)];
    let mut clair = [fixed(truth_gyro), fixed(truth_gyro)];
    let mut est = Estimator::new(p);
    let mut out = Run {
        seed: scenario.sim.seed,
        duration: scenario.sim.duration,
        ..Run::default()
    };
    let start_ns = scenario.sim.start_ns;
    let nees_every = (NEES_PERIOD * NS_PER_S) as i64;
    let mut next_nees = start_ns;
    let mut marks = vec![3600.0, 7200.0];
    marks.retain(|&m| m < scenario.sim.duration);
    let mut prev_nis = [false; 2];
    let mut pending_truth: Option<Truth> = None;
    let mut last_update: Option<Update> = None;
    for ev in sim {
        let input = match ev {
            SimEvent::Ins(s) => Input::Ins(s),
            SimEvent::Aid(s, truth) => {
                pending_truth = Some(truth);
                Input::Aid(s)
            }
        };
        for e in est.push(input) {
            let Event::Update(u) = e else { continue };
            let Some(truth) = pending_truth.filter(|t| t.stamp_ns == u.stamp_ns) else {
                continue;
            };
            let t = ns_to_s(u.stamp_ns - start_ns);
            let nees_due = u.stamp_ns >= next_nees;
            if nees_due {
                next_nees += nees_every;
            }
            let ident_due = marks.first().is_some_and(|&m| t >= m);
            for k in 0..2 {
                let tr = if k == 0 { truth.east } else { truth.north };
                let c = &u.channels[k];
                let o = &mut out.channels[k];
                o.filters[0].record(t, &tr, &c.state_vector(), &c.covariance_matrix(), nees_due);
                for (f, bank) in [(1, &mut plain[k]), (2, &mut clair[k])] {
                    // Same z and r as the estimator used.
                    let _ = bank.step(u.stamp_ns, c.observation, c.observation_variance);
                    let (x, pp) = bank.estimate();
                    o.filters[f].record(t, &tr, &x, &pp, nees_due);
                }
                if c.glr > o.glr_max {
                    o.glr_max = c.glr;
                    o.glr_max_at = t;
                }
                if c.flags.model_mismatch && o.mismatch_at.is_none() {
                    o.mismatch_at = Some(t);
                }
                if c.flags.output_inconsistent && !prev_nis[k] {
                    o.nis_raises += 1;
                    o.nis_raised_at.get_or_insert(t);
                }
                prev_nis[k] = c.flags.output_inconsistent;
                if ident_due {
                    o.ident.push(ident_at(t, &u, k, truth_gyro));
                }
            }
            if ident_due {
                marks.remove(0);
            }
            last_update = Some(*u);
        }
    }
    if let Some(u) = last_update {
        let t = ns_to_s(u.stamp_ns - start_ns);
        for k in 0..2 {
            out.channels[k].ident.push(ident_at(t, &u, k, truth_gyro));
        }
    }
    out.wall_s = started.elapsed().as_secs_f64();
    out
}

fn ident_at(t: f64, u: &Update, k: usize, truth: GyroModel) -> IdentAt {
    let id = &u.channels[k].identification;
    IdentAt {
        t,
        q_ratio: id.q / truth.q(),
        sigma_ratio: id.sigma / truth.sigma,
        tau_ratio: id.tau / truth.tau,
        interval_contains_truth: (id.tau_lo..=id.tau_hi).contains(&truth.tau)
            && (id.sigma_lo..=id.sigma_hi).contains(&truth.sigma),
    }
}

/// Runs `runs` flights with seeds `seed, seed + 1, ...` on all cores.
pub fn monte_carlo(make: impl Fn(u64) -> Scenario + Sync, seed: u64, runs: usize) -> Vec<Run> {
    (0..runs as u64)
        .into_par_iter()
        .map(|i| run(&make(seed + i)))
        .collect()
}

/// Chi-square quantile by the Wilson-Hilferty approximation (relative error < 1e-3 for
/// dof >= 10), for the NEES band: `z` is the standard normal quantile.
pub(crate) fn chi2_quantile(dof: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * dof);
    dof * (1.0 - a + z * a.sqrt()).powi(3)
}

/// Aggregate figures of one filter over the runs and channels.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FilterSummary {
    /// Name.
    pub name: String,
    /// Fraction of samples outside 3 sigma, whole runs.
    pub outside_all: f64,
    /// Fraction outside 3 sigma after 2 h.
    pub outside_settled: f64,
    /// RMS tilt error after 2 h over all runs, rad.
    pub rms_settled: f64,
    /// Fraction of time after 2 h that the Monte Carlo mean NEES lies in the band
    /// (averaged over the channels).
    pub nees_in_band: f64,
    /// Median of the Monte Carlo mean NEES after 2 h.
    pub nees_median: f64,
}

/// Median and 16-84 % range of a ratio.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Spread {
    /// Median.
    pub median: f64,
    /// 16th percentile.
    pub p16: f64,
    /// 84th percentile.
    pub p84: f64,
}

fn spread(mut v: Vec<f64>) -> Spread {
    if v.is_empty() {
        return Spread::default();
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    Spread {
        median: q(0.5),
        p16: q(0.16),
        p84: q(0.84),
    }
}

/// Identification figures at one mark.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IdentSummary {
    /// Time, s.
    pub t: f64,
    /// q_hat / q.
    pub q: Spread,
    /// sigma_hat / sigma.
    pub sigma: Spread,
    /// tau_hat / tau.
    pub tau: Spread,
    /// Fraction of channel-runs with q within x2.
    pub q_within_2x: f64,
    /// Fraction with sigma within x2.
    pub sigma_within_2x: f64,
    /// Fraction whose interval holds the true tau and sigma.
    pub interval_coverage: f64,
}

/// Everything over a Monte Carlo set.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    /// Runs.
    pub runs: usize,
    /// Hours per run.
    pub hours: f64,
    /// NEES band for the Monte Carlo mean, 95 %.
    pub nees_band: [f64; 2],
    /// Per filter.
    pub filters: Vec<FilterSummary>,
    /// At 1 h, 2 h, end.
    pub ident: Vec<IdentSummary>,
    /// Channel-runs in which the mismatch flag rose.
    pub mismatch_flagged: usize,
    /// Channel-runs.
    pub channel_runs: usize,
    /// Time to the mismatch flag: median, max, s.
    pub mismatch_time_median: Option<f64>,
    /// Largest time to the mismatch flag, s.
    pub mismatch_time_max: Option<f64>,
    /// Runs in which the overall mismatch flag (either channel) rose.
    pub runs_flagged: usize,
    /// Time to the overall mismatch flag: median over the flagged runs, s.
    pub run_mismatch_time_median: Option<f64>,
    /// Largest time to the overall mismatch flag, s.
    pub run_mismatch_time_max: Option<f64>,
    /// Largest GLR statistic over all channel-runs.
    pub glr_max: f64,
    /// Time to the first block-NIS flag: median, s.
    pub nis_time_median: Option<f64>,
    /// Block-NIS raises per flight hour, both channels counted.
    pub nis_raises_per_hour: f64,
    /// Wall time per run, mean, s.
    pub wall_per_run: f64,
}

/// Aggregates runs (all of the same scenario and length).
pub fn summarise(runs: &[Run]) -> Summary {
    let n = runs.len();
    let hours = runs.first().map_or(0.0, |r| r.duration / 3600.0);
    let nees_band = [
        chi2_quantile(4.0 * n as f64, -1.959_964) / n as f64,
        chi2_quantile(4.0 * n as f64, 1.959_964) / n as f64,
    ];
    let channel_runs: Vec<&ChannelRun> = runs.iter().flat_map(|r| r.channels.iter()).collect();
    let settled_index = (SETTLED_AFTER / NEES_PERIOD) as usize;
    let filters = FILTERS
        .iter()
        .enumerate()
        .map(|(f, name)| {
            let fr = || channel_runs.iter().map(|c| &c.filters[f]);
            let sum = |g: fn(&FilterRun) -> u64| fr().map(g).sum::<u64>() as f64;
            let sq: f64 = fr().map(|r| r.sq_err_settled).sum();
            let mut in_band = 0.0;
            let mut means_all = Vec::new();
            for k in 0..2 {
                let series: Vec<&Vec<f64>> = runs
                    .iter()
                    .map(|r| &r.channels[k].filters[f].nees)
                    .collect();
                let len = series.iter().map(|s| s.len()).min().unwrap_or(0);
                let means: Vec<f64> = (settled_index.min(len)..len)
                    .map(|i| series.iter().map(|s| s[i]).sum::<f64>() / n as f64)
                    .collect();
                let inside = means
                    .iter()
                    .filter(|&&m| m >= nees_band[0] && m <= nees_band[1])
                    .count();
                in_band += inside as f64 / means.len().max(1) as f64 / 2.0;
                means_all.extend(means);
            }
            FilterSummary {
                name: (*name).into(),
                outside_all: sum(|r| r.outside_all) / sum(|r| r.samples_all).max(1.0),
                outside_settled: sum(|r| r.outside_settled) / sum(|r| r.samples_settled).max(1.0),
                rms_settled: (sq / sum(|r| r.samples_settled).max(1.0)).sqrt(),
                nees_in_band: in_band,
                nees_median: spread(means_all).median,
            }
        })
        .collect();
    let marks = channel_runs.first().map_or(0, |c| c.ident.len());
    let ident = (0..marks)
        .map(|m| {
            let at: Vec<&IdentAt> = channel_runs.iter().filter_map(|c| c.ident.get(m)).collect();
            let frac = |f: &dyn Fn(&IdentAt) -> bool| {
                at.iter().filter(|a| f(a)).count() as f64 / at.len().max(1) as f64
            };
            IdentSummary {
                t: at.first().map_or(0.0, |a| a.t),
                q: spread(at.iter().map(|a| a.q_ratio).collect()),
                sigma: spread(at.iter().map(|a| a.sigma_ratio).collect()),
                tau: spread(at.iter().map(|a| a.tau_ratio).collect()),
                q_within_2x: frac(&|a| (0.5..=2.0).contains(&a.q_ratio)),
                sigma_within_2x: frac(&|a| (0.5..=2.0).contains(&a.sigma_ratio)),
                interval_coverage: frac(&|a| a.interval_contains_truth),
            }
        })
        .collect();
    let times: Vec<f64> = channel_runs.iter().filter_map(|c| c.mismatch_at).collect();
    let run_times: Vec<f64> = runs
        .iter()
        .filter_map(|r| {
            r.channels
                .iter()
                .filter_map(|c| c.mismatch_at)
                .reduce(f64::min)
        })
        .collect();
    let nis_times: Vec<f64> = channel_runs
        .iter()
        .filter_map(|c| c.nis_raised_at)
        .collect();
    let flight_hours = n as f64 * hours;
    Summary {
        runs: n,
        hours,
        nees_band,
        filters,
        ident,
        mismatch_flagged: times.len(),
        channel_runs: channel_runs.len(),
        mismatch_time_median: (!times.is_empty()).then(|| spread(times.clone()).median),
        mismatch_time_max: times.iter().copied().reduce(f64::max),
        runs_flagged: run_times.len(),
        run_mismatch_time_median: (!run_times.is_empty()).then(|| spread(run_times.clone()).median),
        run_mismatch_time_max: run_times.iter().copied().reduce(f64::max),
        glr_max: channel_runs.iter().map(|c| c.glr_max).fold(0.0, f64::max),
        nis_time_median: (!nis_times.is_empty()).then(|| spread(nis_times).median),
        nis_raises_per_hour: channel_runs.iter().map(|c| c.nis_raises).sum::<u64>() as f64
            / flight_hours.max(1e-9),
        wall_per_run: runs.iter().map(|r| r.wall_s).sum::<f64>() / n.max(1) as f64,
    }
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} run(s) x {:.1} h, 2 channels; after 2 h means t >= 2 h; NEES band [{:.2}, {:.2}]",
            self.runs, self.hours, self.nees_band[0], self.nees_band[1]
        )?;
        writeln!(f)?;
        writeln!(
            f,
            "| filter | outside 3 sigma (all) | outside 3 sigma (after 2 h) | RMS delta after 2 h | NEES in band (after 2 h) | median NEES |"
        )?;
        writeln!(f, "|---|---|---|---|---|---|")?;
        let clair = self.filters.get(2).map_or(f64::NAN, |c| c.rms_settled);
        for s in &self.filters {
            writeln!(
                f,
                "| {} | {:.2}% | {:.2}% | {:.1} urad ({:.3}x) | {:.0}% | {:.2} |",
                s.name,
                100.0 * s.outside_all,
                100.0 * s.outside_settled,
                s.rms_settled * 1e6,
                s.rms_settled / clair,
                100.0 * s.nees_in_band,
                s.nees_median
            )?;
        }
        writeln!(f)?;
        writeln!(
            f,
            "| identification | q_hat/q median [16-84%] | sigma_hat/sigma | tau_hat/tau | q within x2 | sigma within x2 | interval holds truth |"
        )?;
        writeln!(f, "|---|---|---|---|---|---|---|")?;
        for i in &self.ident {
            let sp = |s: &Spread| format!("{:.2} [{:.2}-{:.2}]", s.median, s.p16, s.p84);
            writeln!(
                f,
                "| {:.1} h | {} | {} | {} | {:.0}% | {:.0}% | {:.0}% |",
                i.t / 3600.0,
                sp(&i.q),
                sp(&i.sigma),
                sp(&i.tau),
                100.0 * i.q_within_2x,
                100.0 * i.sigma_within_2x,
                100.0 * i.interval_coverage
            )?;
        }
        writeln!(f)?;
        let t = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.0} s"));
        writeln!(
            f,
            "model mismatch flagged in {}/{} runs (either channel; median {}, max {})",
            self.runs_flagged,
            self.runs,
            t(self.run_mismatch_time_median),
            t(self.run_mismatch_time_max),
        )?;
        writeln!(
            f,
            "model mismatch flagged in {}/{} channel-runs (median {}, max {}); largest GLR {:.2}",
            self.mismatch_flagged,
            self.channel_runs,
            t(self.mismatch_time_median),
            t(self.mismatch_time_max),
            self.glr_max
        )?;
        writeln!(
            f,
            "block NIS: first raise median {}; {:.4} raises per flight hour (both channels)",
            t(self.nis_time_median),
            self.nis_raises_per_hour
        )?;
        write!(f, "wall time per run {:.2} s", self.wall_per_run)
    }
}
