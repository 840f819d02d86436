//! `ins-health evaluate --scenario strapdown`: the estimator on the strapdown
//! simulator, which integrates the navigation equations of a real strapdown INS (turns,
//! Earth rate, Coriolis, WGS-84, GNSS latency) and shares no code with the error
//! models.
//!
//! Per run it measures what an operator and an integrator would judge the estimator
//! by: how often the velocity, tilt and azimuth errors are inside their predicted
//! 3 sigma; the RMS tilt error against a clairvoyant coupled filter (the true drift
//! model); how the level spent its time and how often it changed; when the health flags
//! rose; how many aid samples were gated; the identified drift model and aid latency.

use rayon::prelude::*;

use crate::estimation::coupled::kinematics::enu_from_ned;
use crate::estimation::coupled::model::{PE, PN, PU, VE, VN};
use crate::estimation::estimator::{Estimator, Event, Update};
use crate::estimation::health::Level;
use crate::estimation::model::GyroModel;
use crate::estimation::params::{ErrorModel, EstimatorParams};
use crate::estimation::units::{DEG_PER_HOUR, ns_to_s};
use crate::sim::StrapdownInputs;
use crate::sim::strapdown::{self, Event as SimEvent, TruthSample};

/// Figures start after this, s (the first aid updates and the alignment).
pub const SETTLE_S: f64 = 600.0;

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct StrapdownScenario {
    /// The flight, the IMU and the GNSS.
    pub sim: strapdown::SimConfig,
    /// The estimator's parameters.
    pub params: EstimatorParams,
    /// Which INS outputs the estimator is given.
    pub inputs: StrapdownInputs,
}

impl StrapdownScenario {
    /// The reference flight: 55 deg N, 10 km, turns banked 15-30 deg, a
    /// 1 deg/h / 3600 s unit, 1 mrad initial azimuth error, GNSS 0.1 m/s at 10 Hz; the
    /// coupled model with a nominal model equal to the truth; the INS position given,
    /// the attitude from the flight.
    pub fn reference(hours: f64, seed: u64) -> Self {
        let mut sim = strapdown::SimConfig::reference();
        sim.duration_s = hours * 3600.0;
        sim.seed = seed;
        let mut s = Self {
            sim,
            params: EstimatorParams {
                error_model: ErrorModel::Coupled,
                ..EstimatorParams::default()
            },
            inputs: StrapdownInputs {
                imu: false,
                position: true,
            },
        };
        s.set_truth(GyroModel {
            tau: 3600.0,
            sigma: DEG_PER_HOUR,
        });
        s
    }

    /// The true gyro drift of every axis, and the nominal model equal to it.
    pub fn set_truth(&mut self, g: GyroModel) {
        self.sim.imu.gyro_gm_sigma_rad_s = [g.sigma; 3];
        self.sim.imu.gyro_gm_tau_s = [g.tau; 3];
        self.params.sigma_w_nominal = g.sigma;
        self.params.tau_w_nominal = g.tau;
    }

    /// The true drift model (the first axis's).
    pub fn truth(&self) -> GyroModel {
        GyroModel {
            tau: self.sim.imu.gyro_gm_tau_s[0],
            sigma: self.sim.imu.gyro_gm_sigma_rad_s[0],
        }
    }

    /// The clairvoyant filter: the coupled model with a box that holds only the truth.
    fn clairvoyant(&self) -> EstimatorParams {
        let g = self.truth();
        EstimatorParams {
            tau_w_min: g.tau * (1.0 - 1e-9),
            tau_w_max: g.tau * (1.0 + 1e-9),
            sigma_w_min: g.sigma * (1.0 - 1e-9),
            sigma_w_max: g.sigma * (1.0 + 1e-9),
            tau_w_cells: 3,
            sigma_w_cells: 3,
            tau_w_nominal: g.tau,
            sigma_w_nominal: g.sigma,
            ..self.params.clone()
        }
    }
}

/// The figures of one run (after [`SETTLE_S`] unless said).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StrapdownRun {
    /// Seed.
    pub seed: u64,
    /// Duration, s.
    pub duration: f64,
    /// Fraction of truth samples with the error within 3 sigma: dV_E, dV_N, phi_E,
    /// phi_N, phi_U.
    pub within_3sigma: [f64; 5],
    /// The same of the clairvoyant coupled filter.
    pub within_3sigma_clairvoyant: [f64; 5],
    /// RMS tilt error (phi_E, phi_N) after 1 h, rad: the estimator.
    pub rms_tilt_after_1h: f64,
    /// The same of the clairvoyant coupled filter, rad.
    pub rms_tilt_clairvoyant_after_1h: f64,
    /// Fraction of the time at each overall level (OK, WARN, ERROR, STALE).
    pub level_time: [f64; 4],
    /// Changes of the overall level.
    pub level_changes: u64,
    /// When the model-mismatch flag first rose (either channel), s from the start.
    pub mismatch_at: Option<f64>,
    /// Times the output-inconsistent flag rose (either channel).
    pub nis_raises: u64,
    /// When the parameter-at-edge flag first rose, s.
    pub edge_at: Option<f64>,
    /// Fraction of the aid samples gated as outliers (whole run).
    pub aid_gated: f64,
    /// Largest GLR statistic.
    pub glr_max: f64,
    /// Identified q over the true q at 1 h (NaN for shorter runs).
    pub q_ratio_1h: f64,
    /// Identified q, sigma, tau over the truth at the end.
    pub ratios_end: [f64; 3],
    /// The identified interval holds the truth at the end.
    pub interval_holds_truth: bool,
    /// Identified aid latency at 30 min and at the end, s; the true one.
    pub latency: [f64; 3],
    /// Wall time, s.
    pub wall_s: f64,
}

/// Accumulates the time spent at each level and the changes.
#[derive(Debug, Default)]
struct Levels {
    time: [f64; 4],
    changes: u64,
    last: Option<(f64, Level)>,
}

impl Levels {
    fn at(&mut self, t: f64, level: Level) {
        if t < SETTLE_S {
            return;
        }
        if let Some((t0, l0)) = self.last {
            self.time[l0.as_u8() as usize] += t - t0;
            self.changes += u64::from(l0 != level);
        }
        self.last = Some((t, level));
    }

    fn fractions(&self) -> [f64; 4] {
        let total: f64 = self.time.iter().sum();
        self.time.map(|x| if total > 0.0 { x / total } else { 0.0 })
    }
}

/// The truth in the coupled state's terms: `[dV_E, dV_N, phi_E, phi_N, phi_U]`.
fn truth_enu(t: &TruthSample) -> [f64; 5] {
    let dv = t.velocity_error_ned;
    let phi = enu_from_ned() * t.attitude_error_ned;
    [dv.y, dv.x, phi.x, phi.y, phi.z]
}

/// Runs one flight.
///
/// # Panics
/// When the simulator refuses the scenario's configuration (a programming error of the
/// caller: the scenarios here are valid).
pub fn run(s: &StrapdownScenario) -> StrapdownRun {
    let started = std::time::Instant::now();
    let sim = strapdown::Simulator::new(s.sim.clone()).unwrap_or_else(|e| panic!("{e}"));
    let mut est = Estimator::new(&s.params);
    let mut clair = Estimator::new(&s.clairvoyant());
    let truth_gyro = s.truth();
    let start = s.sim.start_ns;
    let mut out = StrapdownRun {
        seed: s.sim.seed,
        duration: s.sim.duration_s,
        q_ratio_1h: f64::NAN,
        latency: [f64::NAN, f64::NAN, s.sim.gnss.latency_s],
        ..StrapdownRun::default()
    };
    let (mut inside, mut inside_clair, mut n) = ([0u64; 5], [0u64; 5], 0u64);
    let (mut sq, mut sq_clair, mut n_tilt) = (0.0, 0.0, 0u64);
    let mut levels = Levels::default();
    let mut last: Option<Box<Update>> = None;
    let mut last_clair: Option<Box<Update>> = None;
    let mut prev_nis = false;
    for ev in sim {
        if let SimEvent::Truth(t) = &ev {
            let (Some(u), Some(c)) = (&last, &last_clair) else {
                continue;
            };
            if u.stamp_ns != t.stamp_ns {
                continue;
            }
            let ts = ns_to_s(t.stamp_ns - start);
            if ts < SETTLE_S {
                continue;
            }
            let truth = truth_enu(t);
            let (Some(e), Some(ce)) = (&u.coupled, &c.coupled) else {
                continue;
            };
            for (k, i) in [VE, VN, PE, PN, PU].into_iter().enumerate() {
                inside[k] += u64::from((e.state[i] - truth[k]).abs() <= 3.0 * e.sigma[i]);
                inside_clair[k] += u64::from((ce.state[i] - truth[k]).abs() <= 3.0 * ce.sigma[i]);
            }
            n += 1;
            if ts >= 3600.0 {
                sq += (e.state[PE] - truth[2]).powi(2) + (e.state[PN] - truth[3]).powi(2);
                sq_clair += (ce.state[PE] - truth[2]).powi(2) + (ce.state[PN] - truth[3]).powi(2);
                n_tilt += 2;
            }
            continue;
        }
        for input in s.inputs.inputs(&ev) {
            for e in est.push(input) {
                let Event::Update(u) = e else { continue };
                let ts = ns_to_s(u.stamp_ns - start);
                levels.at(ts, u.level);
                let flags = u.channels.map(|c| c.flags);
                if flags.iter().any(|f| f.model_mismatch) && out.mismatch_at.is_none() {
                    out.mismatch_at = Some(ts);
                }
                if flags.iter().any(|f| f.param_at_edge) && out.edge_at.is_none() {
                    out.edge_at = Some(ts);
                }
                let nis = flags.iter().any(|f| f.output_inconsistent);
                out.nis_raises += u64::from(nis && !prev_nis);
                prev_nis = nis;
                out.glr_max = out.glr_max.max(u.channels[0].glr);
                let id = &u.channels[0].identification;
                if ts >= 3600.0 && out.q_ratio_1h.is_nan() {
                    out.q_ratio_1h = id.q / truth_gyro.q();
                }
                if let Some(c) = &u.coupled
                    && ts >= 1800.0
                    && out.latency[0].is_nan()
                {
                    out.latency[0] = c.latency;
                }
                last = Some(u);
            }
            for e in clair.push(input) {
                if let Event::Update(u) = e {
                    last_clair = Some(u);
                }
            }
        }
    }
    if let Some(u) = &last {
        let id = &u.channels[0].identification;
        out.ratios_end = [
            id.q / truth_gyro.q(),
            id.sigma / truth_gyro.sigma,
            id.tau / truth_gyro.tau,
        ];
        out.interval_holds_truth = (id.tau_lo..=id.tau_hi).contains(&truth_gyro.tau)
            && (id.sigma_lo..=id.sigma_hi).contains(&truth_gyro.sigma);
        out.latency[1] = u.coupled.map_or(f64::NAN, |c| c.latency);
        let a = &u.counters.aid;
        out.aid_gated = a.outlier as f64 / (a.accepted + a.outlier).max(1) as f64;
    }
    out.within_3sigma = inside.map(|i| i as f64 / n.max(1) as f64);
    out.within_3sigma_clairvoyant = inside_clair.map(|i| i as f64 / n.max(1) as f64);
    out.rms_tilt_after_1h = (sq / n_tilt.max(1) as f64).sqrt();
    out.rms_tilt_clairvoyant_after_1h = (sq_clair / n_tilt.max(1) as f64).sqrt();
    out.level_time = levels.fractions();
    out.level_changes = levels.changes;
    out.wall_s = started.elapsed().as_secs_f64();
    out
}

/// Runs `runs` flights with seeds `seed, seed + 1, ...` on all cores.
pub fn monte_carlo(
    make: impl Fn(u64) -> StrapdownScenario + Sync,
    seed: u64,
    runs: usize,
) -> Vec<StrapdownRun> {
    (0..runs as u64)
        .into_par_iter()
        .map(|i| run(&make(seed + i)))
        .collect()
}

/// The figures over the runs.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct StrapdownSummary {
    /// Runs.
    pub runs: usize,
    /// Flight hours in all.
    pub hours: f64,
    /// The smallest fraction within 3 sigma over the runs: dV_E, dV_N, phi_E, phi_N,
    /// phi_U.
    pub within_3sigma_min: [f64; 5],
    /// The share of the truth samples outside 3 sigma over all runs (same order).
    pub outside_3sigma_pooled: [f64; 5],
    /// The clairvoyant coupled filter's: the smallest fraction within 3 sigma over the
    /// runs, and the share outside pooled over them.
    pub clairvoyant_3sigma: ([f64; 5], [f64; 5]),
    /// The largest RMS tilt error after 1 h over the clairvoyant's, over the runs.
    pub rms_ratio_max: f64,
    /// The RMS tilt error after 1 h over all runs, rad: estimator, clairvoyant.
    pub rms_tilt: [f64; 2],
    /// The smallest fraction of time at OK after the first 10 min.
    pub ok_min: f64,
    /// Fraction of the time at OK, WARN, ERROR, STALE over all runs.
    pub level_time: [f64; 4],
    /// The most level changes per flight hour in a run.
    pub changes_per_hour_max: f64,
    /// Runs whose mismatch flag rose, and when (median, largest; s).
    pub mismatch: (usize, f64, f64),
    /// Output-inconsistent flags raised, over all runs.
    pub nis_raises: u64,
    /// Runs with the parameter-at-edge flag.
    pub edge_runs: usize,
    /// The largest fraction of aid samples gated in a run.
    pub aid_gated_max: f64,
    /// Runs with the identified q within x2 of the truth at 1 h.
    pub q_within_2_at_1h: usize,
    /// Runs whose identified interval holds the truth at the end.
    pub interval_holds_truth: usize,
    /// The largest error of the identified aid latency at 30 min and at the end, s.
    pub latency_error_max: [f64; 2],
}

fn max(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(f64::NEG_INFINITY, f64::max)
}

fn min(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(f64::INFINITY, f64::min)
}

/// The share outside 3 sigma over all runs' truth samples (after [`SETTLE_S`]), per
/// state: each run weighted by its samples.
fn pooled_outside(runs: &[StrapdownRun], within: fn(&StrapdownRun) -> [f64; 5]) -> [f64; 5] {
    let weight = |r: &StrapdownRun| (r.duration - SETTLE_S).max(0.0);
    let total: f64 = runs.iter().map(weight).sum();
    std::array::from_fn(|k| {
        runs.iter()
            .map(|r| (1.0 - within(r)[k]) * weight(r))
            .sum::<f64>()
            / total.max(f64::MIN_POSITIVE)
    })
}

/// Aggregates runs.
pub fn summarise(runs: &[StrapdownRun]) -> StrapdownSummary {
    let hours: f64 = runs.iter().map(|r| r.duration / 3600.0).sum();
    let mut mismatch: Vec<f64> = runs.iter().filter_map(|r| r.mismatch_at).collect();
    mismatch.sort_by(f64::total_cmp);
    let rms = |f: fn(&StrapdownRun) -> f64| {
        let s: f64 = runs.iter().map(|r| f(r).powi(2)).sum();
        (s / runs.len().max(1) as f64).sqrt()
    };
    let flown: Vec<f64> = runs
        .iter()
        .map(|r| (r.duration - SETTLE_S).max(0.0))
        .collect();
    let total: f64 = flown.iter().sum();
    StrapdownSummary {
        runs: runs.len(),
        hours,
        within_3sigma_min: std::array::from_fn(|k| min(runs.iter().map(|r| r.within_3sigma[k]))),
        outside_3sigma_pooled: pooled_outside(runs, |r| r.within_3sigma),
        clairvoyant_3sigma: (
            std::array::from_fn(|k| min(runs.iter().map(|r| r.within_3sigma_clairvoyant[k]))),
            pooled_outside(runs, |r| r.within_3sigma_clairvoyant),
        ),
        rms_ratio_max: max(runs
            .iter()
            .map(|r| r.rms_tilt_after_1h / r.rms_tilt_clairvoyant_after_1h)),
        rms_tilt: [
            rms(|r| r.rms_tilt_after_1h),
            rms(|r| r.rms_tilt_clairvoyant_after_1h),
        ],
        ok_min: min(runs.iter().map(|r| r.level_time[0])),
        level_time: std::array::from_fn(|k| {
            runs.iter()
                .zip(&flown)
                .map(|(r, f)| r.level_time[k] * f)
                .sum::<f64>()
                / total.max(f64::MIN_POSITIVE)
        }),
        changes_per_hour_max: max(runs
            .iter()
            .zip(&flown)
            .map(|(r, f)| r.level_changes as f64 / (f / 3600.0).max(f64::MIN_POSITIVE))),
        mismatch: (
            mismatch.len(),
            mismatch
                .get(mismatch.len() / 2)
                .copied()
                .unwrap_or(f64::NAN),
            mismatch.last().copied().unwrap_or(f64::NAN),
        ),
        nis_raises: runs.iter().map(|r| r.nis_raises).sum(),
        edge_runs: runs.iter().filter(|r| r.edge_at.is_some()).count(),
        aid_gated_max: max(runs.iter().map(|r| r.aid_gated)),
        q_within_2_at_1h: runs
            .iter()
            .filter(|r| (0.5..=2.0).contains(&r.q_ratio_1h))
            .count(),
        interval_holds_truth: runs.iter().filter(|r| r.interval_holds_truth).count(),
        latency_error_max: [
            max(runs.iter().map(|r| (r.latency[0] - r.latency[2]).abs())),
            max(runs.iter().map(|r| (r.latency[1] - r.latency[2]).abs())),
        ],
    }
}

impl std::fmt::Display for StrapdownSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let pct = |x: f64| 100.0 * x;
        writeln!(
            f,
            "strapdown simulator, {} runs, {:.1} flight hours (figures after the first 10 min)",
            self.runs, self.hours
        )?;
        let w = self.within_3sigma_min;
        writeln!(
            f,
            "  within 3 sigma (worst run): dV_E {:.2} %, dV_N {:.2} %, tilt E {:.2} %, tilt N {:.2} %, azimuth {:.2} %",
            pct(w[0]),
            pct(w[1]),
            pct(w[2]),
            pct(w[3]),
            pct(w[4])
        )?;
        let (cw, cp) = self.clairvoyant_3sigma;
        let o = self.outside_3sigma_pooled;
        writeln!(
            f,
            "  outside 3 sigma pooled: {:.2} / {:.2} / {:.2} / {:.2} / {:.2} %; the clairvoyant's within (worst run) {:.2} / {:.2} / {:.2} / {:.2} / {:.2} %, outside pooled {:.2} / {:.2} / {:.2} / {:.2} / {:.2} %",
            pct(o[0]),
            pct(o[1]),
            pct(o[2]),
            pct(o[3]),
            pct(o[4]),
            pct(cw[0]),
            pct(cw[1]),
            pct(cw[2]),
            pct(cw[3]),
            pct(cw[4]),
            pct(cp[0]),
            pct(cp[1]),
            pct(cp[2]),
            pct(cp[3]),
            pct(cp[4])
        )?;
        writeln!(
            f,
            "  RMS tilt error after 1 h: {:.1} urad (clairvoyant coupled filter {:.1} urad); worst run {:.3}x",
            self.rms_tilt[0] * 1e6,
            self.rms_tilt[1] * 1e6,
            self.rms_ratio_max
        )?;
        let l = self.level_time;
        writeln!(
            f,
            "  level: OK {:.2} %, WARN {:.2} %, ERROR {:.2} %, STALE {:.2} % (worst run OK {:.2} %); at most {:.2} changes per hour",
            pct(l[0]),
            pct(l[1]),
            pct(l[2]),
            pct(l[3]),
            pct(self.ok_min),
            self.changes_per_hour_max
        )?;
        let when = match self.mismatch {
            (0, _, _) => String::new(),
            (_, median, most) => format!(" (median {median:.0} s, at most {most:.0} s)"),
        };
        writeln!(
            f,
            "  flags: mismatch in {} of {} runs{when}; {} block-NIS raises; edge in {} runs",
            self.mismatch.0, self.runs, self.nis_raises, self.edge_runs
        )?;
        writeln!(
            f,
            "  aid samples gated: at most {:.3} % of a run",
            pct(self.aid_gated_max)
        )?;
        writeln!(
            f,
            "  identification: q within x2 at 1 h in {} of {} runs; interval holds the truth at the end in {}",
            self.q_within_2_at_1h, self.runs, self.interval_holds_truth
        )?;
        write!(
            f,
            "  aid latency: largest error {:.1} ms at 30 min, {:.1} ms at the end",
            self.latency_error_max[0] * 1e3,
            self.latency_error_max[1] * 1e3
        )
    }
}
