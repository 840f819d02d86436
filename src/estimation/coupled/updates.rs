//! The coupled filter's updates: the aid samples of each `coupled_update_period`
//! averaged into one observation at their mean time, each sample gated on its own
//! first; the bank ([`super::bank`]) predicts and updates once a period.
//!
//! Why averaging carries the information: the error states change over minutes (the
//! Schuler period is 84 min; the fastest coupling, `f x phi_U` in a turn, moves `dV` by
//! a few cm/s in a second), so over one period the observation is linear in time to
//! within a few mm/s, and the mean of `n` samples `z_k = H_k x(t_k) + v_k` is
//!
//! ```text
//! z_mean = H_mean x(t_mean) + v_mean,   H_mean = [1 on dV_i, a_mean,i on dt_aid],
//! var(v_mean) = sum r_k / n^2
//! ```
//!
//! to second order in `t_k - t_mean` (the first order cancels at the mean time; the
//! latency row is linear in the acceleration, whose mean it takes). This is the
//! "measurement pre-averaging" of integrated navigation (Maybeck, *Stochastic Models,
//! Estimation and Control*, vol. 1, 1979, sect. 6.9 on data compression; Groves 2013,
//! sect. 14.3.3 on update rates). The bank's cost, one 16-state prediction and two
//! scalar updates per cell, is then paid once a period instead of once a sample.
//!
//! What each sample still gets on its own: the flight step (specific force, attitude,
//! latitude from every INS pair), and the gate: its innovation against the selected
//! cell's state predicted to the sample's time, so that one wild aid sample is dropped
//! (and counted) without spoiling its period's mean.
//!
//! The flight state of a prediction from `t_mean` of one period to the next is the
//! time-weighted mean of the samples' flight steps over that interval (each step held
//! over its own interval), so a turn's specific force enters over the time it lasted.
//! The output (mixture) is predicted from `t_mean` to the period's last sample, the
//! stamp it is published with.

use nalgebra::Vector3;

use super::bank::{ChannelSteps, CoupledBank, CoupledConfig, Mixture};
use super::kinematics::{FlightStep, Kinematics, NavSample};
use super::model::{self, DT, Flight, Mat, SCALE, State, VE, VN};
use crate::estimation::kalman::Innovation;
use crate::estimation::units::ns_to_s;

/// Largest number of aid samples one period averages (a 10 s period at 100 Hz is
/// 1000); beyond it the period closes early. Bounds the memory whatever the input.
pub const MAX_SAMPLES_PER_UPDATE: usize = 4096;

/// One aid sample as the coupled filter takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AidSample {
    /// The aid stamp (the output's time base), ns.
    pub stamp_ns: i64,
    /// What the INS says at the compared time (`t_ns` = stamp minus the compensated
    /// latency).
    pub nav: NavSample,
    /// `z = V_INS - V_aid`, east and north, m/s.
    pub z: [f64; 2],
    /// Its noise variances, (m/s)^2.
    pub r: [f64; 2],
}

/// What became of one aid sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fate {
    /// Taken into the current period's mean (accepted or not when the period closes).
    Held,
    /// Beyond the gate against the selected cell's prediction.
    Gated,
    /// No latitude is known yet (no INS position, no site latitude).
    NoLatitude,
}

/// One update of the bank: a period's mean observation.
#[derive(Debug, Clone, PartialEq)]
pub struct Update {
    /// Stamp of the period's last aid sample (the output's), ns.
    pub stamp_ns: i64,
    /// The mean observation, m/s, and its variance, (m/s)^2.
    pub z: [f64; 2],
    /// Variances.
    pub r: [f64; 2],
    /// Per channel, the selected cell's innovation of the mean and whether it passed.
    pub steps: ChannelSteps,
    /// The stamps of the aid samples averaged.
    pub samples: Vec<i64>,
}

/// What one aid sample did: an update it closed (an earlier period, or its own), and
/// its own fate. An earlier period comes first: its samples are older.
#[derive(Debug, Clone, PartialEq)]
pub struct Pushed {
    /// A period that closed before this sample was taken (a gap ended it).
    pub before: Option<Update>,
    /// This sample's fate.
    pub fate: Fate,
    /// The period this sample closed.
    pub after: Option<Update>,
}

/// The running sums of one period.
#[derive(Debug, Clone, Default)]
struct Window {
    /// Filter time of the first sample, ns.
    t0: i64,
    /// Sum of `t_k - t0`, ns.
    dt_sum: i128,
    z: [f64; 2],
    r: [f64; 2],
    acc: [f64; 2],
    stamps: Vec<i64>,
    /// Filter time of the last sample, ns.
    last_t: i64,
}

impl Window {
    fn len(&self) -> usize {
        self.stamps.len()
    }
}

/// A flight step held over `[t0, t1]` (filter time, ns).
#[derive(Debug, Clone, Copy)]
struct Segment {
    t0: i64,
    t1: i64,
    flight: Flight,
    from_imu: bool,
}

/// The selected cell's state and covariance (internal units), predicted sample by
/// sample, for the gate.
#[derive(Debug, Clone)]
struct Predictor {
    x: State,
    p: Mat,
    t_ns: i64,
    tau: f64,
}

/// The coupled bank with its update cadence.
#[derive(Debug, Clone)]
pub struct CoupledFilter {
    bank: CoupledBank,
    kinematics: Kinematics,
    period_ns: i64,
    gate: f64,
    window: Window,
    /// Flight steps since the last update time.
    segments: Vec<Segment>,
    /// Filter time of the last update (the mean of its period), ns.
    update_t: Option<i64>,
    /// Filter time of the last sample, ns.
    last_t: Option<i64>,
    predictor: Option<Predictor>,
    /// The step from the last update to the last sample of its period (the output).
    output_step: Option<FlightStep>,
    last_flight: Option<FlightStep>,
}

impl CoupledFilter {
    /// A filter at the initial state: `cfg` the bank, `site` the latitude (rad) and
    /// height (m) used until the INS gives a position (none: wait for one),
    /// `period` (s) the update period (0: every sample), `gate` the innovation gate.
    pub fn new(cfg: CoupledConfig, site: (Option<f64>, f64), period: f64, gate: f64) -> Self {
        Self {
            kinematics: Kinematics::new(cfg.model.terms, site),
            bank: CoupledBank::new(cfg),
            period_ns: crate::estimation::units::s_to_ns(period),
            gate,
            window: Window::default(),
            segments: Vec::new(),
            update_t: None,
            last_t: None,
            predictor: None,
            output_step: None,
            last_flight: None,
        }
    }

    /// The bank.
    pub fn bank(&self) -> &CoupledBank {
        &self.bank
    }

    /// The bank, mutably (renormalising its likelihoods).
    pub fn bank_mut(&mut self) -> &mut CoupledBank {
        &mut self.bank
    }

    /// The flight step of the last sample (attitude, and whether it came from the IMU).
    pub fn last_flight(&self) -> Option<&FlightStep> {
        self.last_flight.as_ref()
    }

    /// Whether a latitude is known (from the INS or the site).
    pub fn has_latitude(&self) -> bool {
        self.kinematics.has_position()
    }

    /// One aid sample.
    pub fn push(&mut self, s: &AidSample) -> Pushed {
        let Some(fs) = self.kinematics.step(&s.nav) else {
            return Pushed {
                before: None,
                fate: Fate::NoLatitude,
                after: None,
            };
        };
        let t = s.nav.t_ns;
        if let Some(prev) = self.last_t
            && fs.dt > 0.0
        {
            self.segments.push(Segment {
                t0: prev,
                t1: t,
                flight: fs.flight,
                from_imu: fs.from_imu,
            });
        }
        let dt_prev = self.last_t.map_or(0, |p| t - p);
        self.last_t = Some(t);
        self.last_flight = Some(fs);
        // A period that the sample falls outside of closes first.
        let before = if self.window.len() > 0 && t >= self.window.t0 + self.period_ns.max(1) {
            self.close()
        } else {
            None
        };
        let fate = if self.passes_gate(s, &fs) {
            let w = &mut self.window;
            if w.len() == 0 {
                w.t0 = t;
            }
            w.dt_sum += i128::from(t - w.t0);
            for c in 0..2 {
                w.z[c] += s.z[c];
                w.r[c] += s.r[c];
                w.acc[c] += fs.acceleration[c];
            }
            w.stamps.push(s.stamp_ns);
            w.last_t = t;
            Fate::Held
        } else {
            Fate::Gated
        };
        // The sample completes its period when the next one would fall outside it.
        let full = self.window.len() > 0
            && (t + dt_prev >= self.window.t0 + self.period_ns
                || self.window.len() >= MAX_SAMPLES_PER_UPDATE);
        let after = if full { self.close() } else { None };
        Pushed {
            before,
            fate,
            after,
        }
    }

    /// The sample's innovation against the selected cell predicted to its time, within
    /// the gate on both channels (always true before the first update). The state is
    /// predicted sample by sample (second order in `A dt`); the innovation variance
    /// takes the covariance of the last update: over one period the aid noise
    /// (0.1 m/s) dominates what the covariance grows by (a few mm/s of `dV` in a turn).
    fn passes_gate(&mut self, s: &AidSample, fs: &FlightStep) -> bool {
        let Some(pred) = &mut self.predictor else {
            return true;
        };
        let dt = ns_to_s(s.nav.t_ns - pred.t_ns);
        if dt > 0.0 {
            let (velocity_error_ref, latitude_error_ref) = self.bank.velocity_latitude_error();
            let fs = FlightStep {
                attitude_error_ref: self.bank.attitude_error(),
                velocity_error_ref,
                latitude_error_ref,
                ..*fs
            };
            let (a, drive) = model::linearised_a(self.bank.model(), &fs);
            let a = model::with_drift_decay(&a, pred.tau);
            let ax = a * pred.x;
            pred.x += (ax + a * ax * (0.5 * dt)) * dt;
            // The drive is over the flight step; over this interval in proportion.
            let share = if fs.dt > 0.0 { dt / fs.dt } else { 0.0 };
            pred.x[VE] += drive[0] * share;
            pred.x[VN] += drive[1] * share;
            pred.t_ns = s.nav.t_ns;
        }
        (0..2).all(|c| {
            let (i, h_dt) = ([VE, VN][c], fs.acceleration[c] / SCALE[DT]);
            let p = &pred.p;
            let nu = s.z[c] - (pred.x[i] + h_dt * pred.x[DT]);
            let var = p[(i, i)] + 2.0 * h_dt * p[(i, DT)] + h_dt * h_dt * p[(DT, DT)] + s.r[c];
            var > 0.0 && nu * nu <= self.gate * self.gate * var
        })
    }

    /// Closes the current period: the bank steps with its mean.
    fn close(&mut self) -> Option<Update> {
        let w = std::mem::take(&mut self.window);
        let n = w.len();
        if n == 0 {
            return None;
        }
        #[allow(clippy::cast_precision_loss)]
        let nf = n as f64;
        // The mean time, rounded to ns (i128: a sum of up to 4096 offsets of hours).
        let mean_off = i64::try_from(w.dt_sum / i128::try_from(n).unwrap_or(1)).unwrap_or(0);
        let t_mean = w.t0 + mean_off;
        let z = [w.z[0] / nf, w.z[1] / nf];
        let r = [w.r[0] / (nf * nf), w.r[1] / (nf * nf)];
        let acc = [w.acc[0] / nf, w.acc[1] / nf];
        let fs = self.flight_between(self.update_t.unwrap_or(t_mean), t_mean, acc);
        let steps = self.bank.step(&fs, z, r, self.gate);
        self.update_t = Some(t_mean);
        self.output_step = Some(self.flight_between(t_mean, w.last_t, acc));
        // What the next prediction needs starts at this update.
        self.segments.retain(|s| s.t1 > t_mean);
        let (x, p, tau, _) = self.bank.selected_cell();
        self.predictor = Some(Predictor {
            x,
            p,
            t_ns: t_mean,
            tau,
        });
        let missing = Innovation {
            nu: f64::NAN,
            s: f64::NAN,
        };
        Some(Update {
            stamp_ns: w.stamps.last().copied().unwrap_or(0),
            z,
            r,
            steps: steps.unwrap_or([(missing, false); 2]),
            samples: w.stamps,
        })
    }

    /// The time-weighted mean flight over `[t0, t1]` (filter time, ns) of the segments,
    /// as one step of `t1 - t0` with the horizontal acceleration `acc` (the latency
    /// row's). With no segment there (the first update) the last sample's flight.
    fn flight_between(&self, t0: i64, t1: i64, acc: [f64; 2]) -> FlightStep {
        let mut sum = Flight {
            velocity: Vector3::zeros(),
            specific_force: Vector3::zeros(),
            attitude: nalgebra::Matrix3::zeros(),
            latitude: 0.0,
            height: 0.0,
        };
        let mut total = 0.0;
        let mut from_imu = false;
        for s in &self.segments {
            let (a, b) = (s.t0.max(t0), s.t1.min(t1));
            if b <= a {
                continue;
            }
            let w = ns_to_s(b - a);
            sum.velocity += s.flight.velocity * w;
            sum.specific_force += s.flight.specific_force * w;
            sum.attitude += s.flight.attitude * w;
            sum.latitude += s.flight.latitude * w;
            sum.height += s.flight.height * w;
            total += w;
            from_imu |= s.from_imu;
        }
        let last = self.last_flight.unwrap_or(FlightStep {
            dt: 0.0,
            flight: sum,
            acceleration: [0.0; 2],
            from_imu: false,
            attitude_error_ref: Vector3::zeros(),
            velocity_error_ref: Vector3::zeros(),
            latitude_error_ref: 0.0,
        });
        let dt = ns_to_s(t1 - t0).max(0.0);
        let flight = if total > 0.0 {
            Flight {
                velocity: sum.velocity / total,
                specific_force: sum.specific_force / total,
                attitude: sum.attitude / total,
                latitude: sum.latitude / total,
                height: sum.height / total,
            }
        } else {
            from_imu = last.from_imu;
            last.flight
        };
        let (velocity_error_ref, latitude_error_ref) = self.bank.velocity_latitude_error();
        FlightStep {
            dt,
            flight,
            acceleration: acc,
            from_imu,
            attitude_error_ref: self.bank.attitude_error(),
            velocity_error_ref,
            latitude_error_ref,
        }
    }

    /// The mixture estimate at the last update, predicted to the last sample of its
    /// period (the published stamp), SI.
    pub fn output(&self) -> Mixture {
        let m = self.bank.mixture(0);
        let Some(fs) = self.output_step.filter(|f| f.dt > 0.0) else {
            return m;
        };
        let (_, _, tau, sigma2) = self.bank.selected_cell();
        let (a, drive) = model::linearised_a(self.bank.model(), &fs);
        let d = model::discretize(&a, &model::q_fixed(self.bank.model()), tau, fs.dt);
        let to = |x: &State| State::from_fn(|i, _| x[i] * SCALE[i]);
        let mut x = d.phi * to(&m.x);
        x[VE] += drive[0];
        x[VN] += drive[1];
        let p_int = Mat::from_fn(|i, j| m.p[(i, j)] * SCALE[i] * SCALE[j]);
        let p = d.phi * p_int * d.phi.transpose() + d.qd_fixed + d.qd_drift * sigma2;
        Mixture {
            x: State::from_fn(|i, _| x[i] / SCALE[i]),
            p: Mat::from_fn(|i, j| 0.5 * (p[(i, j)] + p[(j, i)]) / (SCALE[i] * SCALE[j])),
        }
    }
}
