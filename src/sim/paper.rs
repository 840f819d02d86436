//! Truth simulator of the paper's experiment.
//!
//! Two independent horizontal error channels (east, north), each following the paper's
//! model (eqs. 4-10) with the *true* gyro drift, propagated exactly at the INS rate
//! with [`LoopModel::discretize_si`] and a Cholesky factor of the process noise. A
//! vehicle flies a plausible profile (straight legs, coordinated turns, speed and
//! altitude changes) so that the velocities look like a real flight; the INS reports
//! truth plus its velocity error `dV`, the aid truth plus white noise. Everything is
//! deterministic by seed (ChaCha8; the profile and each channel draw from their own
//! streams, so changing one parameter does not reshuffle the others).

use nalgebra::{Matrix4, Vector4};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::estimation::estimator::{Input, VelocitySample};
use crate::estimation::model::{GyroModel, LoopModel};
use crate::estimation::params::Frame;
use crate::estimation::units::{DEG_PER_HOUR, MILLI_G, MILLIRAD};

/// Scenario of a simulation (SI).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SimConfig {
    /// Length of the flight, s.
    pub duration: f64,
    /// Seed of every random stream.
    pub seed: u64,
    /// Stamp of the first sample, ns since the epoch.
    pub start_ns: i64,
    /// INS output rate, Hz.
    pub ins_rate: f64,
    /// Aid output rate, Hz (INS rate divisible by it keeps stamps aligned).
    pub aid_rate: f64,
    /// Loop model of the truth (g, R, accelerometer error).
    pub model: LoopModel,
    /// True gyro drift.
    pub gyro: GyroModel,
    /// Aid velocity noise SD, m/s.
    pub aid_sigma: f64,
    /// Initial velocity error SD, m/s.
    pub initial_velocity_sigma: f64,
    /// Initial tilt SD, rad.
    pub initial_tilt_sigma: f64,
    /// Mean ground speed of the profile, m/s.
    pub cruise_speed: f64,
    /// A change of the true drift model in flight (a unit that degrades): from `at`
    /// seconds on, the drift follows `gyro` (continuing from its value then).
    pub gyro_change: Option<GyroChange>,
}

/// A change of the true gyro-drift model in flight.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GyroChange {
    /// Time of the change from the start, s.
    pub at: f64,
    /// The drift model from then on.
    pub gyro: GyroModel,
}

impl SimConfig {
    /// The paper's experiment: true drift 1 deg/h, 3600 s; accelerometer 0.1 mg,
    /// 1200 s; aid 0.1 m/s at 10 Hz; INS at 50 Hz.
    pub fn paper(duration: f64, seed: u64) -> Self {
        Self {
            duration,
            seed,
            start_ns: 1_760_000_000_000_000_000,
            ins_rate: 50.0,
            aid_rate: 10.0,
            model: LoopModel {
                gravity: 9.80665,
                earth_radius: 6.371e6,
                accel_sigma: 0.1 * MILLI_G,
                accel_tau: 1200.0,
            },
            gyro: GyroModel {
                tau: 3600.0,
                sigma: DEG_PER_HOUR,
            },
            aid_sigma: 0.1,
            initial_velocity_sigma: 0.3,
            initial_tilt_sigma: 0.3 * MILLIRAD,
            cruise_speed: 200.0,
            gyro_change: None,
        }
    }
}

/// The true error state of both channels at a sample time, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// Stamp, ns.
    pub stamp_ns: i64,
    /// East channel `[dV, delta, da, dw]`.
    pub east: Vector4<f64>,
    /// North channel.
    pub north: Vector4<f64>,
}

/// One output of the simulator, in stamp order (an INS sample before an aid sample
/// of the same stamp).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimEvent {
    /// INS velocity, ENU.
    Ins(VelocitySample),
    /// Aid velocity, ENU, and the truth at its stamp.
    Aid(VelocitySample, Truth),
}

impl SimEvent {
    /// The estimator input this event is (the truth stays with the event).
    pub fn input(&self) -> Input {
        match *self {
            SimEvent::Ins(s) => Input::Ins(s),
            SimEvent::Aid(s, _) => Input::Aid(s),
        }
    }

    #[cfg(test)]
    /// The topic (absolute, the default names) and the sample: what a bag or the live
    /// node would carry.
    pub(crate) fn on_default_topic(&self) -> (&'static str, VelocitySample) {
        match *self {
            SimEvent::Ins(s) => ("/ins/velocity", s),
            SimEvent::Aid(s, _) => ("/aid/velocity", s),
        }
    }
}

/// Vehicle profile: heading, speed and climb rate follow a sequence of manoeuvres.
#[derive(Debug, Clone)]
struct Profile {
    rng: ChaCha8Rng,
    heading: f64,
    speed: f64,
    climb: f64,
    turn_rate: f64,
    accel: f64,
    target_heading: f64,
    target_speed: f64,
    target_climb: f64,
    leg_left: f64,
    cruise: f64,
}

impl Profile {
    fn new(seed: u64, cruise: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5052_4f46_494c_4500);
        let heading = rng.random_range(0.0..std::f64::consts::TAU);
        let mut p = Self {
            rng,
            heading,
            speed: cruise,
            climb: 0.0,
            turn_rate: 0.0,
            accel: 0.0,
            target_heading: heading,
            target_speed: cruise,
            target_climb: 0.0,
            leg_left: 0.0,
            cruise,
        };
        p.next_leg();
        p
    }

    fn next_leg(&mut self) {
        self.leg_left = self.rng.random_range(300.0..1200.0);
        self.target_heading = self.heading + self.rng.random_range(-2.5..2.5);
        self.target_speed = self.cruise * self.rng.random_range(0.75..1.25);
        self.target_climb = [-5.0, 0.0, 0.0, 5.0][self.rng.random_range(0..4)];
    }

    /// Advances by `dt` s; returns the ENU velocity, m/s.
    fn step(&mut self, dt: f64) -> [f64; 3] {
        self.leg_left -= dt;
        if self.leg_left <= 0.0 {
            self.next_leg();
        }
        // Rate-one coordinated turn (3 deg/s) with a smooth roll-in, 1 m/s^2 speed
        // changes, climb rate changes at 0.5 m/s^2.
        let dh = self.target_heading - self.heading;
        let want_rate = (dh * 0.2).clamp(-0.0524, 0.0524);
        self.turn_rate += (want_rate - self.turn_rate).clamp(-0.01 * dt, 0.01 * dt);
        self.heading += self.turn_rate * dt;
        let want_accel = ((self.target_speed - self.speed) * 0.1).clamp(-1.0, 1.0);
        self.accel += (want_accel - self.accel).clamp(-0.5 * dt, 0.5 * dt);
        self.speed += self.accel * dt;
        self.climb += (self.target_climb - self.climb).clamp(-0.5 * dt, 0.5 * dt);
        [
            self.speed * self.heading.sin(),
            self.speed * self.heading.cos(),
            self.climb,
        ]
    }
}

/// One error channel's truth propagation.
#[derive(Debug, Clone)]
struct ChannelTruth {
    rng: ChaCha8Rng,
    x: Vector4<f64>,
}

impl ChannelTruth {
    fn new(cfg: &SimConfig, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        rng.set_stream(stream);
        let sd = [
            cfg.initial_velocity_sigma,
            cfg.initial_tilt_sigma,
            cfg.model.accel_sigma,
            cfg.gyro.sigma,
        ];
        let x = Vector4::from_fn(|i, _| sd[i] * normal(&mut rng));
        Self { rng, x }
    }

    fn step(&mut self, phi: &Matrix4<f64>, chol: &Matrix4<f64>) {
        let w = Vector4::from_fn(|_, _| normal(&mut self.rng));
        self.x = phi * self.x + chol * w;
    }
}

fn normal(rng: &mut impl Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// Lower Cholesky factor of a PSD matrix, tolerating exact zeros on the diagonal
/// (the dV and delta rows of Qd are near-singular for short steps).
fn psd_cholesky(q: &Matrix4<f64>) -> Matrix4<f64> {
    let mut l = Matrix4::zeros();
    for j in 0..4 {
        let mut d = q[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        let d = d.max(0.0).sqrt();
        l[(j, j)] = d;
        for i in j + 1..4 {
            let mut s = q[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = if d > 0.0 { s / d } else { 0.0 };
        }
    }
    l
}

/// Deterministic simulator; iterate it for the samples in stamp order.
#[derive(Debug, Clone)]
pub struct Simulator {
    cfg: SimConfig,
    profile: Profile,
    channels: [ChannelTruth; 2],
    noise: ChaCha8Rng,
    phi: Matrix4<f64>,
    chol: Matrix4<f64>,
    k: u64,
    n_ins: u64,
    aid_every: u64,
    pending_aid: Option<SimEvent>,
}

impl Simulator {
    /// A simulator of `cfg`.
    ///
    /// # Panics
    /// Never for a validated configuration; rates must be positive and finite and the
    /// aid rate must not exceed the INS rate (the CLI checks these).
    pub fn new(cfg: SimConfig) -> Self {
        let dt = 1.0 / cfg.ins_rate;
        let (phi, q) = cfg.model.discretize_si(cfg.gyro, dt);
        let mut noise = ChaCha8Rng::seed_from_u64(cfg.seed);
        noise.set_stream(3);
        let aid_every = (cfg.ins_rate / cfg.aid_rate).round().max(1.0) as u64;
        Self {
            profile: Profile::new(cfg.seed, cfg.cruise_speed),
            channels: [ChannelTruth::new(&cfg, 1), ChannelTruth::new(&cfg, 2)],
            noise,
            phi,
            chol: psd_cholesky(&q),
            k: 0,
            n_ins: (cfg.duration * cfg.ins_rate).floor() as u64 + 1,
            aid_every,
            pending_aid: None,
            cfg,
        }
    }

    fn stamp(&self, k: u64) -> i64 {
        self.cfg.start_ns + (k as f64 * 1e9 / self.cfg.ins_rate).round() as i64
    }
}

impl Iterator for Simulator {
    type Item = SimEvent;

    fn next(&mut self) -> Option<SimEvent> {
        if let Some(e) = self.pending_aid.take() {
            return Some(e);
        }
        if self.k >= self.n_ins {
            return None;
        }
        let k = self.k;
        if let Some(change) = self.cfg.gyro_change
            && k == (change.at * self.cfg.ins_rate).ceil().max(1.0) as u64
        {
            let (phi, q) = self
                .cfg
                .model
                .discretize_si(change.gyro, 1.0 / self.cfg.ins_rate);
            self.phi = phi;
            self.chol = psd_cholesky(&q);
        }
        if k > 0 {
            let dt = 1.0 / self.cfg.ins_rate;
            for c in &mut self.channels {
                c.step(&self.phi, &self.chol);
            }
            self.profile.step(dt);
        } else {
            self.profile.step(0.0);
        }
        let v = [
            self.profile.speed * self.profile.heading.sin(),
            self.profile.speed * self.profile.heading.cos(),
            self.profile.climb,
        ];
        let stamp_ns = self.stamp(k);
        let [east, north] = [self.channels[0].x, self.channels[1].x];
        let ins = VelocitySample {
            stamp_ns,
            velocity: [v[0] + east[0], v[1] + north[0], v[2]],
            frame: Frame::Enu,
            variance: None,
        };
        if k.is_multiple_of(self.aid_every) {
            let s = self.cfg.aid_sigma;
            let mut n = || s * normal(&mut self.noise);
            let aid = VelocitySample {
                stamp_ns,
                velocity: [v[0] + n(), v[1] + n(), v[2] + n()],
                frame: Frame::Enu,
                variance: None,
            };
            self.pending_aid = Some(SimEvent::Aid(
                aid,
                Truth {
                    stamp_ns,
                    east,
                    north,
                },
            ));
        }
        self.k += 1;
        Some(SimEvent::Ins(ins))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_by_seed_and_ordered() {
        let a: Vec<_> = Simulator::new(SimConfig::paper(60.0, 7)).collect();
        let b: Vec<_> = Simulator::new(SimConfig::paper(60.0, 7)).collect();
        let c: Vec<_> = Simulator::new(SimConfig::paper(60.0, 8)).collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
        let n_ins = a.iter().filter(|e| matches!(e, SimEvent::Ins(_))).count();
        let n_aid = a.len() - n_ins;
        assert_eq!(n_ins, 3001);
        assert_eq!(n_aid, 601);
        let stamps: Vec<i64> = a
            .iter()
            .map(|e| match e {
                SimEvent::Ins(s) | SimEvent::Aid(s, _) => s.stamp_ns,
            })
            .collect();
        assert!(stamps.windows(2).all(|w| w[0] <= w[1]));
    }

    #[test]
    fn profile_looks_like_a_flight() {
        let mut p = Profile::new(1, 200.0);
        let (mut vmin, mut vmax, mut turned) = (f64::MAX, 0.0_f64, 0.0_f64);
        let h0 = p.heading;
        for _ in 0..(3 * 3600 * 50) {
            let v = p.step(0.02);
            let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
            vmin = vmin.min(speed);
            vmax = vmax.max(speed);
            turned = turned.max((p.heading - h0).abs());
            assert!(p.turn_rate.abs() <= 0.0525);
        }
        assert!(vmin > 140.0 && vmax < 260.0, "{vmin} {vmax}");
        assert!(vmax - vmin > 20.0);
        assert!(turned > 1.0);
    }

    /// The simulated drift has the configured standard deviation and correlation.
    #[test]
    fn drift_statistics_match_the_truth_model() {
        let mut cfg = SimConfig::paper(40.0 * 3600.0, 3);
        cfg.ins_rate = 1.0;
        cfg.aid_rate = 1.0;
        let dw: Vec<f64> = Simulator::new(cfg.clone())
            .filter_map(|e| match e {
                SimEvent::Aid(_, t) => Some(t.east[3]),
                _ => None,
            })
            .collect();
        let n = dw.len() as f64;
        let var = dw.iter().map(|v| v * v).sum::<f64>() / n;
        let sd = var.sqrt() / DEG_PER_HOUR;
        assert!((0.6..1.4).contains(&sd), "sd {sd} deg/h");
        let lag = 3600;
        let cov = dw.iter().zip(&dw[lag..]).map(|(a, b)| a * b).sum::<f64>() / (n - lag as f64);
        let rho = cov / var;
        assert!((0.1..0.6).contains(&rho), "rho(1 tau) {rho}, want ~0.37");
    }
}
