//! Deterministic-by-seed aircraft flight profile: the true trajectory.
//!
//! Three independent channels, each a sequence of segments planned when the
//! previous one ends, each with its own random stream:
//!
//! - lateral: straight legs (bank 0) and coordinated turns (roll-in, steady
//!   bank, roll-out);
//! - speed: holds and speed changes;
//! - vertical: level flight and climbs/descents toward a target altitude
//!   drawn within +-`altitude_band_m` of `altitude_m`.
//!
//! Every transition is a cosine ramp, so the rate starts and ends at zero
//! (smooth onset) and its peak is the rate limit:
//!
//! ```text
//! x(t) = x0 + (x1 - x0) (1 - cos(pi tau)) / 2,   tau = (t - t0) / T in [0, 1]
//! max |dx/dt| = pi |x1 - x0| / (2 T)   =>   T = pi |x1 - x0| / (2 rate_max)
//! ```
//!
//! Kinematics (no wind, no sideslip; speed V (m/s), climb rate w (m/s, up),
//! heading = track psi, flight-path angle gamma, bank phi, angle of attack
//! alpha, pitch theta = gamma + alpha):
//!
//! ```text
//! gamma    = asin(w / V)
//! V^n      = V [cos gamma cos psi, cos gamma sin psi, -sin gamma]
//! C_b^n    = Rz(psi) Ry(theta) Rx(phi)                        (body FRD)
//! dpsi/dt  = sin phi (g cos theta + V dgamma/dt cos alpha - dV/dt sin alpha)
//!            / (V cos gamma cos phi)
//! ```
//!
//! The turn rate is the one that makes the body-y component of the
//! *kinematic* specific force (dV^n/dt - g^n) zero (coordinated turn; it
//! reduces to g tan(phi) / V in level flight). The residual lateral specific
//! force is the Coriolis and transport term (2 w_ie + w_en) x V^n, below
//! 0.05 m/s^2 at 235 m/s. Heading is integrated by the trapezoidal rule,
//! position from V^n by `earth::position_update`. A turn rolls out when the
//! heading turned so far plus the estimated heading change of the roll-out
//! ((g/V) T int_0^1 tan(bank s(tau)) dtau, Simpson) reaches the drawn
//! heading change, which is so met to about a degree.

use super::earth::{Local, Position, position_update};
use super::imu::rng_stream;
use super::mechanization::NavState;
use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::f64::consts::{PI, TAU};

/// Flight profile configuration. Angles in rad, heading clockwise from north.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ProfileConfig {
    /// Initial geodetic latitude (rad).
    pub lat_rad: f64,
    /// Initial longitude (rad).
    pub lon_rad: f64,
    /// Initial and reference height above the ellipsoid (m).
    pub altitude_m: f64,
    /// Initial heading (rad); None = drawn uniformly in [0, 2 pi).
    pub initial_heading: Option<f64>,
    /// Initial speed (m/s); None = drawn uniformly in `speed_range_m_s`.
    pub initial_speed_m_s: Option<f64>,
    /// One straight level leg at constant speed for the whole flight
    /// (overrides `turns`, `speed_changes`, `climbs`). Speed 0 = stationary.
    pub straight_and_level: bool,
    /// Coordinated turns between legs.
    pub turns: bool,
    /// Speed changes.
    pub speed_changes: bool,
    /// Climbs and descents.
    pub climbs: bool,
    /// Speed range (m/s).
    pub speed_range_m_s: [f64; 2],
    /// Range of the straight-leg durations (s).
    pub leg_duration_s: [f64; 2],
    /// Range of the steady bank magnitude in turns (rad).
    pub bank_range_rad: [f64; 2],
    /// Peak roll rate during roll-in and roll-out (rad/s).
    pub roll_rate_max_rad_s: f64,
    /// Range of the heading change per turn (rad); left or right at random.
    pub turn_angle_range_rad: [f64; 2],
    /// Range of the durations between speed changes (s).
    pub speed_hold_s: [f64; 2],
    /// Peak longitudinal acceleration of a speed change (m/s^2); each change
    /// draws its peak in [0.3, 1] times this.
    pub accel_max_m_s2: f64,
    /// Peak climb/descent rate (m/s); each manoeuvre draws [0.3, 1] times this.
    pub vertical_speed_max_m_s: f64,
    /// Peak vertical acceleration of the climb-rate ramps (m/s^2).
    pub vertical_accel_max_m_s2: f64,
    /// Target altitudes are drawn within +- this of `altitude_m` (m).
    pub altitude_band_m: f64,
    /// Range of the durations of level flight between climbs (s).
    pub level_hold_s: [f64; 2],
    /// Constant angle of attack (rad): pitch = flight-path angle + this.
    pub angle_of_attack_rad: f64,
}

impl Default for ProfileConfig {
    /// The reference flight: 55 deg N, 10 deg E, 10 km, 180-235 m/s, legs
    /// 120-300 s, turns banked 15-30 deg at up to 5 deg/s of roll rate,
    /// 30-180 deg per turn, speed changes up to 1 m/s^2, climbs up to
    /// 10 m/s within +-500 m.
    fn default() -> Self {
        Self {
            lat_rad: 55f64.to_radians(),
            lon_rad: 10f64.to_radians(),
            altitude_m: 10_000.0,
            initial_heading: None,
            initial_speed_m_s: None,
            straight_and_level: false,
            turns: true,
            speed_changes: true,
            climbs: true,
            speed_range_m_s: [180.0, 235.0],
            leg_duration_s: [120.0, 300.0],
            bank_range_rad: [15f64.to_radians(), 30f64.to_radians()],
            roll_rate_max_rad_s: 5f64.to_radians(),
            turn_angle_range_rad: [30f64.to_radians(), 180f64.to_radians()],
            speed_hold_s: [60.0, 300.0],
            accel_max_m_s2: 1.0,
            vertical_speed_max_m_s: 10.0,
            vertical_accel_max_m_s2: 0.3,
            altitude_band_m: 500.0,
            level_hold_s: [60.0, 300.0],
            angle_of_attack_rad: 0.0,
        }
    }
}

impl ProfileConfig {
    /// A vehicle at rest (speed 0, level, heading `heading_rad`) at the given
    /// position: for textbook error responses.
    #[must_use]
    pub fn stationary(lat_rad: f64, altitude_m: f64, heading_rad: f64) -> Self {
        Self {
            lat_rad,
            altitude_m,
            initial_heading: Some(heading_rad),
            initial_speed_m_s: Some(0.0),
            straight_and_level: true,
            ..Self::default()
        }
    }

    /// Checks the ranges.
    ///
    /// # Errors
    /// A message naming the first offending field.
    pub fn validate(&self) -> Result<(), String> {
        let range = |name: &str, r: &[f64; 2], lo: f64, hi: f64| {
            if r[0].is_finite() && r[1].is_finite() && lo <= r[0] && r[0] <= r[1] && r[1] <= hi {
                Ok(())
            } else {
                Err(format!(
                    "profile.{name} must satisfy {lo} <= min <= max <= {hi}, got {r:?}"
                ))
            }
        };
        let positive = |name: &str, x: f64| {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                Err(format!("profile.{name} must be finite and > 0, got {x}"))
            }
        };
        if !(self.lat_rad.is_finite() && self.lat_rad.abs() <= 85f64.to_radians()) {
            return Err(format!(
                "profile.lat_rad must be within +-85 deg, got {}",
                self.lat_rad
            ));
        }
        if !self.lon_rad.is_finite() {
            return Err("profile.lon_rad must be finite".into());
        }
        if !(self.altitude_m.is_finite() && (-1000.0..=50_000.0).contains(&self.altitude_m)) {
            return Err(format!(
                "profile.altitude_m must be in [-1000, 50000], got {}",
                self.altitude_m
            ));
        }
        if let Some(h) = self.initial_heading
            && !h.is_finite()
        {
            return Err("profile.initial_heading must be finite".into());
        }
        if !(self.angle_of_attack_rad.is_finite() && self.angle_of_attack_rad.abs() <= 0.3) {
            return Err("profile.angle_of_attack_rad must be within +-0.3 rad".into());
        }
        if self.straight_and_level {
            if let Some(v) = self.initial_speed_m_s {
                if !(v.is_finite() && (0.0..=1000.0).contains(&v)) {
                    return Err(format!(
                        "profile.initial_speed_m_s must be in [0, 1000], got {v}"
                    ));
                }
                return Ok(());
            }
            return range("speed_range_m_s", &self.speed_range_m_s, 0.0, 1000.0);
        }
        // Manoeuvring flight needs a positive speed (turn rate ~ g tan(bank) / V).
        range("speed_range_m_s", &self.speed_range_m_s, 10.0, 1000.0)?;
        if let Some(v) = self.initial_speed_m_s
            && !(v.is_finite() && (10.0..=1000.0).contains(&v))
        {
            return Err(format!(
                "profile.initial_speed_m_s must be in [10, 1000], got {v}"
            ));
        }
        range("leg_duration_s", &self.leg_duration_s, 1.0, 1e7)?;
        if self.turns {
            range(
                "bank_range_rad",
                &self.bank_range_rad,
                1e-3,
                60f64.to_radians(),
            )?;
            positive("roll_rate_max_rad_s", self.roll_rate_max_rad_s)?;
            range(
                "turn_angle_range_rad",
                &self.turn_angle_range_rad,
                1e-3,
                2.0 * TAU,
            )?;
        }
        if self.speed_changes {
            range("speed_hold_s", &self.speed_hold_s, 1.0, 1e7)?;
            positive("accel_max_m_s2", self.accel_max_m_s2)?;
        }
        if self.climbs {
            range("level_hold_s", &self.level_hold_s, 1.0, 1e7)?;
            positive("vertical_speed_max_m_s", self.vertical_speed_max_m_s)?;
            positive("vertical_accel_max_m_s2", self.vertical_accel_max_m_s2)?;
            if !(self.altitude_band_m.is_finite() && self.altitude_band_m >= 0.0) {
                return Err("profile.altitude_band_m must be finite and >= 0".into());
            }
            if self.vertical_speed_max_m_s >= self.speed_range_m_s[0] {
                return Err(
                    "profile.vertical_speed_max_m_s must be below the minimum speed".into(),
                );
            }
        }
        Ok(())
    }
}

/// Stream numbers of the profile channels.
mod stream {
    pub const LATERAL: u64 = 1;
    pub const SPEED: u64 = 2;
    pub const VERTICAL: u64 = 3;
    pub const INITIAL: u64 = 4;
}

/// Minimum duration of a roll ramp (s).
const MIN_ROLL_S: f64 = 1.0;
/// Minimum duration of a speed ramp (s).
const MIN_SPEED_RAMP_S: f64 = 10.0;
/// Minimum duration of a climb-rate ramp (s).
const MIN_VERTICAL_RAMP_S: f64 = 5.0;
/// Smallest altitude change worth a climb (m).
const MIN_CLIMB_M: f64 = 50.0;
/// Smallest speed change worth a ramp (m/s).
const MIN_SPEED_CHANGE_M_S: f64 = 1.0;

/// Cosine ramp from `x0` to `x0 + dx` over [`t0`, `t0 + dur`].
#[derive(Clone, Copy, Debug, PartialEq)]
struct Ramp {
    t0: f64,
    dur: f64,
    x0: f64,
    dx: f64,
}

impl Ramp {
    /// The ramp from `x0` to `x1` starting at `t0` (s) whose peak rate is
    /// `rate_max`, lasting at least `min_dur` (s).
    fn new(t0: f64, x0: f64, x1: f64, rate_max: f64, min_dur: f64) -> Self {
        let dx = x1 - x0;
        Self {
            t0,
            dur: (PI * dx.abs() / (2.0 * rate_max)).max(min_dur),
            x0,
            dx,
        }
    }

    fn end(&self) -> f64 {
        self.t0 + self.dur
    }

    fn x1(&self) -> f64 {
        self.x0 + self.dx
    }

    /// Value and rate at `t` (s).
    fn eval(&self, t: f64) -> (f64, f64) {
        let tau = (t - self.t0) / self.dur;
        if tau <= 0.0 {
            (self.x0, 0.0)
        } else if tau >= 1.0 {
            (self.x1(), 0.0)
        } else {
            let (s, c) = (PI * tau).sin_cos();
            (
                self.x0 + 0.5 * self.dx * (1.0 - c),
                0.5 * PI * self.dx / self.dur * s,
            )
        }
    }
}

/// Heading change (rad, magnitude) of a roll ramp between 0 and `bank`
/// (rad) lasting `dur_s` at speed `v` (m/s) in level flight:
/// (g / V) T int_0^1 tan(bank s(tau)) dtau, by Simpson's rule.
fn ramp_heading_change(bank: f64, dur_s: f64, g: f64, v: f64) -> f64 {
    const N: u32 = 16;
    let integral: f64 = (0..=N)
        .map(|i| {
            let tau = f64::from(i) / f64::from(N);
            let w = if i == 0 || i == N {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            w * (bank.abs() * 0.5 * (1.0 - (PI * tau).cos())).tan()
        })
        .sum::<f64>()
        / (3.0 * f64::from(N));
    g / v * dur_s * integral
}

fn uniform(rng: &mut ChaCha8Rng, r: [f64; 2]) -> f64 {
    if r[1] > r[0] {
        rng.random_range(r[0]..r[1])
    } else {
        r[0]
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Lateral {
    Leg { end: f64 },
    RollIn { ramp: Ramp, target: f64 },
    Hold { bank: f64, target: f64 },
    RollOut { ramp: Ramp },
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Speed {
    Hold { end: f64, v: f64 },
    Change { ramp: Ramp },
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Vert {
    Level { end: f64 },
    Up { ramp: Ramp, hold_s: f64 },
    Steady { end: f64, w: f64 },
    Down { ramp: Ramp },
}

/// True state at one IMU step, with the profile's kinematic variables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrueState {
    /// Time since the start (s).
    pub t_s: f64,
    /// True attitude, velocity and position.
    pub nav: NavState,
    /// Speed |V^n| (m/s).
    pub speed_m_s: f64,
    /// Heading = track, in [0, 2 pi) (rad).
    pub heading_rad: f64,
    /// Flight-path angle, up positive (rad).
    pub flight_path_rad: f64,
    /// Bank (roll) angle, right wing down positive (rad).
    pub bank_rad: f64,
    /// Climb rate, up positive (m/s).
    pub climb_rate_m_s: f64,
    /// Whether a turn (roll-in, steady bank or roll-out) is in progress.
    pub turning: bool,
}

/// Iterator over the true states at t_k = k dt, k = 0, 1, 2, ... (endless).
#[derive(Clone, Debug)]
pub struct Profile {
    cfg: ProfileConfig,
    dt_s: f64,
    k: u64,
    lat_rng: ChaCha8Rng,
    spd_rng: ChaCha8Rng,
    vert_rng: ChaCha8Rng,
    lateral: Lateral,
    speed: Speed,
    vert: Vert,
    heading: f64,
    heading_rate: f64,
    /// Heading turned since the start of the current turn (rad, signed).
    turned: f64,
    prev: Option<TrueState>,
}

impl Profile {
    /// A profile at step `dt_s` (s). `cfg` should have passed
    /// [`ProfileConfig::validate`]; otherwise the output may contain NaN
    /// (but this does not panic).
    #[must_use]
    pub fn new(cfg: &ProfileConfig, dt_s: f64, seed: u64) -> Self {
        let mut init = rng_stream(seed, stream::INITIAL);
        let heading = match cfg.initial_heading {
            Some(h) => h.rem_euclid(TAU),
            None => init.random_range(0.0..TAU),
        };
        let speed0 = match cfg.initial_speed_m_s {
            Some(v) => v,
            None => uniform(&mut init, cfg.speed_range_m_s),
        };
        let mut lat_rng = rng_stream(seed, stream::LATERAL);
        let mut spd_rng = rng_stream(seed, stream::SPEED);
        let mut vert_rng = rng_stream(seed, stream::VERTICAL);
        let sl = cfg.straight_and_level;
        let lateral = Lateral::Leg {
            end: if sl || !cfg.turns {
                f64::INFINITY
            } else {
                uniform(&mut lat_rng, cfg.leg_duration_s)
            },
        };
        let speed = Speed::Hold {
            end: if sl || !cfg.speed_changes {
                f64::INFINITY
            } else {
                uniform(&mut spd_rng, cfg.speed_hold_s)
            },
            v: speed0,
        };
        let vert = Vert::Level {
            end: if sl || !cfg.climbs {
                f64::INFINITY
            } else {
                uniform(&mut vert_rng, cfg.level_hold_s)
            },
        };
        Self {
            cfg: cfg.clone(),
            dt_s,
            k: 0,
            lat_rng,
            spd_rng,
            vert_rng,
            lateral,
            speed,
            vert,
            heading,
            heading_rate: 0.0,
            turned: 0.0,
            prev: None,
        }
    }

    fn advance_lateral(&mut self, t: f64, v: f64, g: f64) {
        let c = &self.cfg;
        loop {
            let next = match self.lateral {
                Lateral::Leg { end } if t >= end => {
                    let sign = if self.lat_rng.random_bool(0.5) {
                        1.0
                    } else {
                        -1.0
                    };
                    let bank = uniform(&mut self.lat_rng, c.bank_range_rad);
                    let target = uniform(&mut self.lat_rng, c.turn_angle_range_rad);
                    self.turned = 0.0;
                    Lateral::RollIn {
                        ramp: Ramp::new(end, 0.0, sign * bank, c.roll_rate_max_rad_s, MIN_ROLL_S),
                        target,
                    }
                }
                Lateral::RollIn { ramp, target } if t >= ramp.end() => Lateral::Hold {
                    bank: ramp.x1(),
                    target,
                },
                Lateral::Hold { bank, target } => {
                    // Roll out when the heading turned so far plus the
                    // (estimated) heading change of the roll-out reaches the
                    // target; checked every step, so speed and climb changes
                    // during the turn are accounted for.
                    let ramp = Ramp::new(t, bank, 0.0, c.roll_rate_max_rad_s, MIN_ROLL_S);
                    if self.turned.abs() + ramp_heading_change(bank, ramp.dur, g, v) < target {
                        return;
                    }
                    Lateral::RollOut { ramp }
                }
                Lateral::RollOut { ramp } if t >= ramp.end() => Lateral::Leg {
                    end: ramp.end() + uniform(&mut self.lat_rng, c.leg_duration_s),
                },
                _ => return,
            };
            self.lateral = next;
        }
    }

    fn advance_speed(&mut self, t: f64) {
        let c = &self.cfg;
        loop {
            let next = match self.speed {
                Speed::Hold { end, v } if t >= end => {
                    let target = uniform(&mut self.spd_rng, c.speed_range_m_s);
                    let accel = c.accel_max_m_s2 * self.spd_rng.random_range(0.3..=1.0);
                    if (target - v).abs() < MIN_SPEED_CHANGE_M_S {
                        Speed::Hold {
                            end: end + uniform(&mut self.spd_rng, c.speed_hold_s),
                            v,
                        }
                    } else {
                        Speed::Change {
                            ramp: Ramp::new(end, v, target, accel, MIN_SPEED_RAMP_S),
                        }
                    }
                }
                Speed::Change { ramp } if t >= ramp.end() => Speed::Hold {
                    end: ramp.end() + uniform(&mut self.spd_rng, c.speed_hold_s),
                    v: ramp.x1(),
                },
                _ => return,
            };
            self.speed = next;
        }
    }

    fn advance_vertical(&mut self, t: f64, h: f64) {
        let c = &self.cfg;
        loop {
            let next = match self.vert {
                Vert::Level { end } if t >= end => {
                    let target = c.altitude_m
                        + uniform(&mut self.vert_rng, [-c.altitude_band_m, c.altitude_band_m]);
                    let peak = c.vertical_speed_max_m_s * self.vert_rng.random_range(0.3..=1.0);
                    let dh = target - h;
                    if dh.abs() < MIN_CLIMB_M {
                        Vert::Level {
                            end: end + uniform(&mut self.vert_rng, c.level_hold_s),
                        }
                    } else {
                        // A ramp to w and back climbs w T (two half ramps);
                        // lower the peak rate if that overshoots.
                        let a = c.vertical_accel_max_m_s2;
                        let ramp_s = |w: f64| (PI * w / (2.0 * a)).max(MIN_VERTICAL_RAMP_S);
                        let mut w = peak;
                        if w * ramp_s(w) > dh.abs() {
                            let wc = (2.0 * a * dh.abs() / PI).sqrt();
                            w = if PI * wc / (2.0 * a) >= MIN_VERTICAL_RAMP_S {
                                wc
                            } else {
                                dh.abs() / MIN_VERTICAL_RAMP_S
                            };
                        }
                        let hold_s = ((dh.abs() - w * ramp_s(w)) / w).max(0.0);
                        Vert::Up {
                            ramp: Ramp::new(end, 0.0, w.copysign(dh), a, MIN_VERTICAL_RAMP_S),
                            hold_s,
                        }
                    }
                }
                Vert::Up { ramp, hold_s } if t >= ramp.end() => Vert::Steady {
                    end: ramp.end() + hold_s,
                    w: ramp.x1(),
                },
                Vert::Steady { end, w } if t >= end => Vert::Down {
                    ramp: Ramp::new(end, w, 0.0, c.vertical_accel_max_m_s2, MIN_VERTICAL_RAMP_S),
                },
                Vert::Down { ramp } if t >= ramp.end() => Vert::Level {
                    end: ramp.end() + uniform(&mut self.vert_rng, c.level_hold_s),
                },
                _ => return,
            };
            self.vert = next;
        }
    }

    /// Bank and whether turning, at `t`.
    fn bank_at(&self, t: f64) -> (f64, bool) {
        match self.lateral {
            Lateral::Leg { .. } => (0.0, false),
            Lateral::RollIn { ramp, .. } | Lateral::RollOut { ramp } => (ramp.eval(t).0, true),
            Lateral::Hold { bank, .. } => (bank, true),
        }
    }

    /// Speed and its rate at `t`.
    fn speed_at(&self, t: f64) -> (f64, f64) {
        match self.speed {
            Speed::Hold { v, .. } => (v, 0.0),
            Speed::Change { ramp } => ramp.eval(t),
        }
    }

    /// Climb rate and its rate at `t`.
    fn climb_at(&self, t: f64) -> (f64, f64) {
        match self.vert {
            Vert::Level { .. } => (0.0, 0.0),
            Vert::Up { ramp, .. } | Vert::Down { ramp } => ramp.eval(t),
            Vert::Steady { w, .. } => (w, 0.0),
        }
    }
}

impl Iterator for Profile {
    type Item = TrueState;

    fn next(&mut self) -> Option<TrueState> {
        let t = self.k as f64 * self.dt_s;
        let (pos0, local0) = match &self.prev {
            Some(p) => (p.nav.pos, Local::new(p.nav.pos.lat_rad)),
            None => {
                let p = Position {
                    lat_rad: self.cfg.lat_rad,
                    lon_rad: self.cfg.lon_rad,
                    h_m: self.cfg.altitude_m,
                };
                (p, Local::new(p.lat_rad))
            }
        };
        let g = local0.gravity(pos0.h_m);
        let (v_prev, _) = self.speed_at(t);
        self.advance_speed(t);
        self.advance_vertical(t, pos0.h_m);
        self.advance_lateral(t, v_prev.max(1.0), g);
        let (bank, turning) = self.bank_at(t);
        let (v, v_dot) = self.speed_at(t);
        let (w, w_dot) = self.climb_at(t);
        let alpha = self.cfg.angle_of_attack_rad;
        let (gamma, gamma_dot) = if v > 0.0 {
            let gamma = (w / v).clamp(-1.0, 1.0).asin();
            (gamma, (w_dot * v - w * v_dot) / (v * v * gamma.cos()))
        } else {
            (0.0, 0.0)
        };
        let theta = gamma + alpha;
        let (sg, cg) = gamma.sin_cos();
        let heading_rate = if v > 0.0 {
            let (sp, cp) = bank.sin_cos();
            sp * (g * theta.cos() + v * gamma_dot * alpha.cos() - v_dot * alpha.sin())
                / (v * cg * cp)
        } else {
            0.0
        };
        if self.prev.is_some() {
            let dpsi = 0.5 * self.dt_s * (self.heading_rate + heading_rate);
            self.turned += dpsi;
            self.heading = (self.heading + dpsi).rem_euclid(TAU);
        }
        self.heading_rate = heading_rate;
        let (sh, ch) = self.heading.sin_cos();
        let vel = Vector3::new(v * cg * ch, v * cg * sh, -v * sg);
        let att = UnitQuaternion::from_euler_angles(bank, theta, self.heading);
        let pos = match &self.prev {
            Some(p) => position_update(&pos0, &local0, &p.nav.vel, &vel, self.dt_s),
            None => pos0,
        };
        let s = TrueState {
            t_s: t,
            nav: NavState { att, vel, pos },
            speed_m_s: v,
            heading_rad: self.heading,
            flight_path_rad: gamma,
            bank_rad: bank,
            climb_rate_m_s: w,
            turning,
        };
        self.prev = Some(s);
        self.k += 1;
        Some(s)
    }
}
