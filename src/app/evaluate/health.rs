//! The health levels as an operator sees them: how a flight's overall level spends its
//! time, how often it changes, when the flags rise, and how often each test crosses
//! its threshold (the false-alarm rate the budget promises), on the paper's simulator
//! and on the strapdown simulator.
//!
//! [`HealthWatch`] follows the updates of one flight; [`HealthScenario`] is a flight
//! (a healthy unit, a degrading one, one outside the box) on either simulator;
//! [`summarise`] gives the level-occupancy table of the README (`tests/health.rs`).

use rayon::prelude::*;

use crate::estimation::estimator::{Estimator, Event, Input, Update};
use crate::estimation::health::{Alarms, Level};
use crate::estimation::model::GyroModel;
use crate::estimation::params::{ErrorModel, EstimatorParams};
use crate::estimation::units::{DEG_PER_HOUR, ns_to_s};
use crate::sim::strapdown::{self, imu::GmChangeMode};
use crate::sim::{GyroChange, SimConfig, SimEvent, Simulator, StrapdownInputs};

/// Figures start after this, s (the first aid updates and the alignment).
pub const SETTLE_S: f64 = 600.0;

/// One point of a flight's statistics (for calibrating the thresholds).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct SeriesPoint {
    /// Time from the start, s.
    pub t: f64,
    /// Normalised windowed GLR per channel.
    pub glr: [f64; 2],
    /// GLR since start per channel.
    pub glr_since_start: [f64; 2],
    /// Normalised edge statistic per channel.
    pub edge: [f64; 2],
}

/// The figures of one flight.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct HealthRun {
    /// Seed.
    pub seed: u64,
    /// Duration, s.
    pub duration: f64,
    /// Fraction of the time after [`SETTLE_S`] at each overall level (OK, WARN, ERROR,
    /// STALE).
    pub level_time: [f64; 4],
    /// Changes of the overall level after [`SETTLE_S`].
    pub level_changes: u64,
    /// Fraction of the time at OK between [`SETTLE_S`] and the drift change (NaN
    /// without one).
    pub ok_before_change: f64,
    /// Time from the drift change to the overall level's first WARN or worse after it,
    /// s (None: never; NaN-free).
    pub warn_after_change: Option<f64>,
    /// When a channel's model-mismatch flag first rose, s from the start.
    pub mismatch_at: Option<f64>,
    /// When a channel's GLR since start first crossed the same threshold (for
    /// comparison: the flag uses the windowed GLR), s.
    pub glr_since_start_at: Option<f64>,
    /// When a channel's parameter-at-edge flag first rose, s.
    pub edge_at: Option<f64>,
    /// When a channel's output-inconsistent flag first rose, s.
    pub inconsistent_at: Option<f64>,
    /// Threshold crossings of each test per channel, whole flight.
    pub alarms: [Alarms; 2],
    /// The statistics once a second (when asked for).
    pub series: Vec<SeriesPoint>,
    /// Wall time, s.
    pub wall_s: f64,
}

impl HealthRun {
    /// Flight hours after [`SETTLE_S`].
    pub fn watched_hours(&self) -> f64 {
        (self.duration - SETTLE_S).max(0.0) / 3600.0
    }
}

/// Follows the updates of one flight.
#[derive(Debug, Clone)]
pub struct HealthWatch {
    run: HealthRun,
    change_at: Option<f64>,
    glr_threshold: f64,
    record: bool,
    time: [f64; 4],
    before: [f64; 2],
    last: Option<(f64, Level)>,
    next_point: f64,
}

impl HealthWatch {
    /// A watch of a flight whose drift changes at `change_at` (s), if it does;
    /// `glr_threshold` is the estimator's; `record` keeps the statistics' series.
    pub fn new(change_at: Option<f64>, glr_threshold: f64, record: bool) -> Self {
        Self {
            run: HealthRun::default(),
            change_at,
            glr_threshold,
            record,
            time: [0.0; 4],
            before: [0.0; 2],
            last: None,
            next_point: 0.0,
        }
    }

    /// An update at `t` s from the start.
    pub fn update(&mut self, t: f64, u: &Update) {
        let r = &mut self.run;
        let flags = u.channels.map(|c| c.flags);
        let first = |at: &mut Option<f64>, raised: bool| {
            if raised && at.is_none() {
                *at = Some(t);
            }
        };
        first(&mut r.mismatch_at, flags.iter().any(|f| f.model_mismatch));
        first(&mut r.edge_at, flags.iter().any(|f| f.param_at_edge));
        first(
            &mut r.inconsistent_at,
            flags.iter().any(|f| f.output_inconsistent),
        );
        first(
            &mut r.glr_since_start_at,
            u.channels
                .iter()
                .any(|c| c.glr_since_start > self.glr_threshold),
        );
        r.alarms = u.channels.map(|c| c.alarms);
        if let Some(c) = self.change_at
            && t >= c
            && u.level >= Level::Warn
            && r.warn_after_change.is_none()
        {
            r.warn_after_change = Some(t - c);
        }
        if self.record && t >= self.next_point {
            self.next_point = t.floor() + 1.0;
            r.series.push(SeriesPoint {
                t,
                glr: u.channels.map(|c| c.glr),
                glr_since_start: u.channels.map(|c| c.glr_since_start),
                edge: u.channels.map(|c| c.edge_statistic),
            });
        }
        if t < SETTLE_S {
            return;
        }
        if let Some((t0, l0)) = self.last {
            let dt = t - t0;
            self.time[l0.as_u8() as usize] += dt;
            r.level_changes += u64::from(l0 != u.level);
            if self.change_at.is_some_and(|c| t <= c) {
                self.before[0] += dt;
                if l0 == Level::Ok {
                    self.before[1] += dt;
                }
            }
        }
        self.last = Some((t, u.level));
    }

    /// The figures, for a flight of `seed` and `duration` s.
    pub fn finish(mut self, seed: u64, duration: f64) -> HealthRun {
        let total: f64 = self.time.iter().sum();
        self.run.level_time = self.time.map(|x| if total > 0.0 { x / total } else { 0.0 });
        self.run.ok_before_change = match self.change_at {
            Some(_) if self.before[0] > 0.0 => self.before[1] / self.before[0],
            _ => f64::NAN,
        };
        self.run.seed = seed;
        self.run.duration = duration;
        self.run
    }
}

/// Where a flight's data come from.
#[derive(Debug, Clone)]
pub enum Source {
    /// The paper's model (two channels of eqs. 4-10).
    Paper(SimConfig),
    /// The strapdown simulator, with the INS outputs the estimator is given.
    Strapdown(Box<strapdown::SimConfig>, StrapdownInputs),
}

/// One flight to watch.
#[derive(Debug, Clone)]
pub struct HealthScenario {
    /// The data.
    pub source: Source,
    /// The estimator's parameters.
    pub params: EstimatorParams,
    /// When the true drift model changes, s (None: it does not).
    pub change_at: Option<f64>,
    /// Keep the statistics' series.
    pub record: bool,
}

/// The paper's simulator with a faster INS (10 Hz is plenty for the loop) and `truth`.
fn paper_sim(truth: GyroModel, aid_rate: f64, hours: f64, seed: u64) -> SimConfig {
    let mut sim = SimConfig::paper(hours * 3600.0, seed);
    sim.ins_rate = 10.0;
    sim.aid_rate = aid_rate;
    sim.gyro = truth;
    sim
}

fn nominal(params: EstimatorParams, g: GyroModel) -> EstimatorParams {
    EstimatorParams {
        tau_w_nominal: g.tau,
        sigma_w_nominal: g.sigma,
        ..params
    }
}

/// The paper's 0.01 deg/h, 360 s (`config/paper_mismatch.yaml`'s nominal model).
pub const SMALL_DRIFT: GyroModel = GyroModel {
    tau: 360.0,
    sigma: 0.01 * DEG_PER_HOUR,
};

/// The paper's 1 deg/h, 3600 s.
pub const PAPER_DRIFT: GyroModel = GyroModel {
    tau: 3600.0,
    sigma: DEG_PER_HOUR,
};

impl HealthScenario {
    /// A healthy unit on the paper's model: the nominal model is the truth.
    pub fn healthy(truth: GyroModel, aid_rate: f64, hours: f64, seed: u64) -> Self {
        Self {
            source: Source::Paper(paper_sim(truth, aid_rate, hours, seed)),
            params: nominal(
                EstimatorParams {
                    error_model: ErrorModel::Paper,
                    ..EstimatorParams::default()
                },
                truth,
            ),
            change_at: None,
            record: false,
        }
    }

    /// A unit whose drift is `nominal` and is `truth` from the start (the paper's
    /// mismatch with [`SMALL_DRIFT`] and [`PAPER_DRIFT`]; a unit outside the box).
    pub fn mismatched(truth: GyroModel, nominal_model: GyroModel, hours: f64, seed: u64) -> Self {
        let mut s = Self::healthy(truth, 10.0, hours, seed);
        s.params = nominal(s.params, nominal_model);
        s
    }

    /// A unit that degrades in flight: its drift is the nominal [`SMALL_DRIFT`] for the
    /// first `change_at` s, then [`PAPER_DRIFT`] (x100 in sigma, x10 in tau).
    pub fn degrading(change_at: f64, hours: f64, seed: u64) -> Self {
        let mut s = Self::healthy(SMALL_DRIFT, 10.0, hours, seed);
        if let Source::Paper(sim) = &mut s.source {
            sim.gyro_change = Some(GyroChange {
                at: change_at,
                gyro: PAPER_DRIFT,
            });
        }
        s.change_at = Some(change_at);
        s
    }

    /// The same flights on the strapdown simulator (the reference flight, every gyro
    /// axis with the drift model, the coupled error model), the INS position given.
    pub fn strapdown(truth: GyroModel, aid_rate: f64, hours: f64, seed: u64) -> Self {
        let mut sim = strapdown::SimConfig::reference();
        sim.duration_s = hours * 3600.0;
        sim.seed = seed;
        sim.gnss_rate_hz = aid_rate;
        sim.ins_rate_hz = 10.0_f64.max(aid_rate);
        sim.output.truth = false;
        sim.imu.gyro_gm_sigma_rad_s = [truth.sigma; 3];
        sim.imu.gyro_gm_tau_s = [truth.tau; 3];
        Self {
            source: Source::Strapdown(
                Box::new(sim),
                StrapdownInputs {
                    imu: false,
                    position: true,
                },
            ),
            params: nominal(
                EstimatorParams {
                    error_model: ErrorModel::Coupled,
                    ..EstimatorParams::default()
                },
                truth,
            ),
            change_at: None,
            record: false,
        }
    }

    /// [`HealthScenario::degrading`] on the strapdown simulator.
    pub fn strapdown_degrading(change_at: f64, hours: f64, seed: u64) -> Self {
        let mut s = Self::strapdown(SMALL_DRIFT, 10.0, hours, seed);
        // The datasheet of the 0.01 deg/h unit it was (see `strapdown_mismatched`).
        s.params.gyro_bias_sigma = SMALL_DRIFT.sigma;
        if let Source::Strapdown(sim, _) = &mut s.source {
            sim.imu.gyro_change_at = Some(change_at);
            sim.imu.gyro_change_sigma_rad_s = [PAPER_DRIFT.sigma; 3];
            sim.imu.gyro_change_tau_s = [PAPER_DRIFT.tau; 3];
            sim.imu.gyro_change_mode = GmChangeMode::Continue;
        }
        s.change_at = Some(change_at);
        s
    }

    /// The true drift model is `truth` from the start, the nominal `nominal_model`,
    /// on the strapdown simulator. The datasheet of the nominal unit gives its turn-on
    /// bias the nominal drift's size (`gyro_bias_sigma`): with a bias prior as large
    /// as a drift of long correlation time, its first minutes are a bias the datasheet
    /// allows and the mismatch comes later (`tests/strapdown.rs` measures that).
    pub fn strapdown_mismatched(
        truth: GyroModel,
        nominal_model: GyroModel,
        hours: f64,
        seed: u64,
    ) -> Self {
        let mut s = Self::strapdown(truth, 10.0, hours, seed);
        s.params = nominal(s.params, nominal_model);
        s.params.gyro_bias_sigma = nominal_model.sigma;
        s
    }
}

/// Runs one flight.
///
/// # Panics
/// When the strapdown simulator refuses the scenario's configuration (a programming
/// error of the caller: the scenarios here are valid).
pub fn run(s: &HealthScenario) -> HealthRun {
    let started = std::time::Instant::now();
    let mut est = Estimator::new(&s.params);
    let mut watch = HealthWatch::new(s.change_at, est.thresholds().glr, s.record);
    let mut feed = |start_ns: i64, input: Input| {
        for e in est.push(input) {
            if let Event::Update(u) = e {
                watch.update(ns_to_s(u.stamp_ns - start_ns), &u);
            }
        }
    };
    let (seed, duration) = match &s.source {
        Source::Paper(cfg) => {
            for ev in Simulator::new(cfg.clone()) {
                let input = match ev {
                    SimEvent::Ins(x) => Input::Ins(x),
                    SimEvent::Aid(x, _) => Input::Aid(x),
                };
                feed(cfg.start_ns, input);
            }
            (cfg.seed, cfg.duration)
        }
        Source::Strapdown(cfg, inputs) => {
            let sim = strapdown::Simulator::new((**cfg).clone()).unwrap_or_else(|e| panic!("{e}"));
            for ev in sim {
                for input in inputs.inputs(&ev) {
                    feed(cfg.start_ns, input);
                }
            }
            (cfg.seed, cfg.duration_s)
        }
    };
    let mut run = watch.finish(seed, duration);
    run.wall_s = started.elapsed().as_secs_f64();
    run
}

/// Runs `runs` flights of `make(seed)` with seeds `seed, seed + 1, ...` on all cores.
pub fn monte_carlo(
    make: impl Fn(u64) -> HealthScenario + Sync,
    seed: u64,
    runs: usize,
) -> Vec<HealthRun> {
    (0..runs as u64)
        .into_par_iter()
        .map(|i| run(&make(seed + i)))
        .collect()
}

/// The figures over several flights.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct HealthSummary {
    /// Flights.
    pub runs: usize,
    /// Channel-hours watched (after [`SETTLE_S`]).
    pub channel_hours: f64,
    /// The smallest fraction of time at OK in a flight.
    pub ok_min: f64,
    /// Fraction of the time at OK, WARN, ERROR, STALE over all flights.
    pub level_time: [f64; 4],
    /// The most level changes per hour in a flight.
    pub changes_per_hour_max: f64,
    /// Flights whose mismatch flag rose; the latest time it rose, s.
    pub mismatch: (usize, f64),
    /// Flights whose GLR since start crossed the threshold; the latest time, s.
    pub glr_since_start: (usize, f64),
    /// Flights whose edge flag rose; the latest time, s.
    pub edge: (usize, f64),
    /// Flights whose output-inconsistent flag rose.
    pub inconsistent: usize,
    /// The smallest fraction at OK before the drift change.
    pub ok_before_change_min: f64,
    /// Flights at WARN or worse after the change; the longest delay, s.
    pub warn_after_change: (usize, f64),
    /// Threshold crossings over all channels: mismatch, inconsistent, edge.
    pub alarms: [u64; 3],
}

impl HealthSummary {
    /// Crossings per channel-hour of each test (mismatch, inconsistent, edge).
    pub fn alarm_rates(&self) -> [f64; 3] {
        self.alarms
            .map(|n| n as f64 / self.channel_hours.max(f64::MIN_POSITIVE))
    }
}

fn latest(v: impl Iterator<Item = Option<f64>>) -> (usize, f64) {
    v.flatten().fold((0, f64::NAN), |(n, m), t| {
        (n + 1, if m.is_nan() { t } else { m.max(t) })
    })
}

/// Aggregates flights.
pub fn summarise(runs: &[HealthRun]) -> HealthSummary {
    let hours: Vec<f64> = runs.iter().map(HealthRun::watched_hours).collect();
    let total: f64 = hours.iter().sum();
    let min = |v: &mut dyn Iterator<Item = f64>| v.fold(f64::INFINITY, f64::min);
    HealthSummary {
        runs: runs.len(),
        channel_hours: 2.0 * total,
        ok_min: min(&mut runs.iter().map(|r| r.level_time[0])),
        level_time: std::array::from_fn(|k| {
            runs.iter()
                .zip(&hours)
                .map(|(r, h)| r.level_time[k] * h)
                .sum::<f64>()
                / total.max(f64::MIN_POSITIVE)
        }),
        changes_per_hour_max: runs
            .iter()
            .zip(&hours)
            .map(|(r, h)| r.level_changes as f64 / h.max(f64::MIN_POSITIVE))
            .fold(0.0, f64::max),
        mismatch: latest(runs.iter().map(|r| r.mismatch_at)),
        glr_since_start: latest(runs.iter().map(|r| r.glr_since_start_at)),
        edge: latest(runs.iter().map(|r| r.edge_at)),
        inconsistent: runs.iter().filter(|r| r.inconsistent_at.is_some()).count(),
        ok_before_change_min: min(&mut runs
            .iter()
            .map(|r| r.ok_before_change)
            .filter(|x| !x.is_nan())),
        warn_after_change: latest(runs.iter().map(|r| r.warn_after_change)),
        alarms: [
            runs.iter()
                .flat_map(|r| r.alarms)
                .map(|a| u64::from(a.mismatch))
                .sum(),
            runs.iter()
                .flat_map(|r| r.alarms)
                .map(|a| u64::from(a.inconsistent))
                .sum(),
            runs.iter()
                .flat_map(|r| r.alarms)
                .map(|a| u64::from(a.edge))
                .sum(),
        ],
    }
}

impl std::fmt::Display for HealthSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let pct = |x: f64| 100.0 * x;
        let l = self.level_time;
        write!(
            f,
            "{} flights, {:.0} channel-hours: OK {:.2} % (worst flight {:.2} %), WARN {:.2} %, ERROR {:.2} %, STALE {:.2} %; <= {:.2} level changes/h",
            self.runs,
            self.channel_hours,
            pct(l[0]),
            pct(self.ok_min),
            pct(l[1]),
            pct(l[2]),
            pct(l[3]),
            self.changes_per_hour_max
        )?;
        let [m, i, e] = self.alarms;
        write!(
            f,
            "; crossings mismatch {m}, inconsistent {i}, edge {e}; flags: mismatch {} (latest {:.0} s), edge {} (latest {:.0} s), inconsistent {}",
            self.mismatch.0, self.mismatch.1, self.edge.0, self.edge.1, self.inconsistent
        )?;
        if self.glr_since_start.0 > 0 {
            write!(
                f,
                "; GLR since start crossed in {} (latest {:.0} s)",
                self.glr_since_start.0, self.glr_since_start.1
            )?;
        }
        if !self.ok_before_change_min.is_infinite() {
            write!(
                f,
                "; OK before the change >= {:.2} %, WARN after it in {} flights (latest {:.0} s after)",
                pct(self.ok_before_change_min),
                self.warn_after_change.0,
                self.warn_after_change.1
            )?;
        }
        Ok(())
    }
}
