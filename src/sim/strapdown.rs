//! Strapdown INS simulator: an independent test bench for INS error models.
//!
//! It flies a deterministic-by-seed aircraft profile ([`profile`]), derives
//! the ideal IMU increments from the true trajectory by *inverse*
//! mechanization ([`mechanization::inverse_step`]), corrupts them with an
//! IMU error model ([`imu`]), and integrates the *full nonlinear* NED
//! strapdown equations ([`mechanization::forward_step`]) on a WGS-84 Earth
//! ([`earth`]). No linearised error model is used anywhere: with a perfect
//! IMU and no initial errors the INS reproduces the truth to rounding.
//!
//! Per IMU step k (t_k = k / imu_rate):
//!
//! ```text
//! truth(k)            = profile step
//! (dtheta, dv)_ideal  = inverse_step(truth(k-1), truth(k))
//! (dtheta, dv)_meas   = imu error model (bias, GM, ARW/VRW, scale factor)
//! ins(k)              = forward_step(ins(k-1), (dtheta, dv)_meas),
//!                       then V_D and h := truth (held vertical channel)
//! ```
//!
//! Conventions:
//!
//! - navigation frame NED (x north, y east, z down) at the position of the
//!   state it belongs to (true or computed); body frame FRD (x forward,
//!   y right wing, z down); Euler angles yaw-pitch-roll, C_b^n = Rz(psi)
//!   Ry(theta) Rx(phi); heading clockwise from north.
//! - attitude quaternions rotate body (FRD) into NED: `v_ned = q * v_body`
//!   (nalgebra `UnitQuaternion`, Hamilton product; scalar `q.w`, vector
//!   `q.i, q.j, q.k`; beware that nalgebra stores `q.coords` as [x, y, z, w]).
//! - attitude error phi (rad, NED): `C_b^n,ins = exp(-[phi x]) C_b^n,true
//!   ~ (I - [phi x]) C_b^n,true`. A computed heading larger than the true one
//!   by d gives phi = [0, 0, -d]; tilt errors are phi_N, phi_E. With this
//!   sign, dV/dt = f^n x phi + ... .
//! - velocity error dV = V_ins - V_true (NED components, m/s).
//! - vertical channel held: the INS down velocity and height are set to the
//!   true ones after every step (perfect baro/GNSS aiding), so
//!   dV_D = 0 and dh = 0.
//! - stamps are integer ns: `start_ns + round(k * 1e9 / imu_rate)`.
//!
//! References: P. D. Groves, *Principles of GNSS, Inertial, and Multisensor
//! Integrated Navigation Systems*, 2nd ed., 2013 (ch. 2 Earth model, ch. 5
//! NED mechanization, ch. 14 error propagation); D. H. Titterton and
//! J. L. Weston, *Strapdown Inertial Navigation Technology*, 2nd ed., 2004
//! (ch. 3, ch. 12); P. G. Savage, *Strapdown Analytics*, 2000.

pub mod earth;
pub mod gnss;
pub mod imu;
pub mod mechanization;
pub mod profile;
pub mod rotation;

#[cfg(test)]
mod tests;

use earth::{Earth, Local, wrap_pi};
use gnss::{GnssConfig, GnssModel};
use imu::{ImuErrorConfig, ImuErrorModel, rng_stream};
use mechanization::{
    NavState, Vertical, apply_attitude_error, attitude_error, forward_step, inverse_step,
};
use nalgebra::{UnitQuaternion, Vector3};
use profile::{Profile, ProfileConfig, TrueState};
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;
use std::collections::VecDeque;

/// One initial error: given or drawn from N(0, sd^2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum InitialError {
    /// This exact value.
    Fixed(f64),
    /// Drawn once from N(0, sd^2).
    Random {
        /// Standard deviation (unit of the field).
        sd: f64,
    },
}

impl InitialError {
    fn draw(self, seed: u64, stream: u64) -> f64 {
        match self {
            Self::Fixed(x) => x,
            Self::Random { sd } => {
                let n: f64 = StandardNormal.sample(&mut rng_stream(seed, stream));
                sd * n
            }
        }
    }

    fn is_valid(self) -> bool {
        match self {
            Self::Fixed(x) => x.is_finite(),
            Self::Random { sd } => sd.is_finite() && sd >= 0.0,
        }
    }
}

/// Initial INS errors (the INS starts at truth + these; position exact).
/// Attitude errors are components of phi (see the crate doc for the sign).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InitialErrorConfig {
    /// North velocity error (m/s).
    pub velocity_north_m_s: InitialError,
    /// East velocity error (m/s).
    pub velocity_east_m_s: InitialError,
    /// Tilt error phi_N (rad).
    pub tilt_north_rad: InitialError,
    /// Tilt error phi_E (rad).
    pub tilt_east_rad: InitialError,
    /// Azimuth error phi_D (rad); the computed heading is the true one
    /// minus phi_D.
    pub azimuth_rad: InitialError,
}

impl Default for InitialErrorConfig {
    /// Velocity N(0, 0.3^2) m/s per horizontal axis, tilts N(0, 0.3^2) mrad,
    /// azimuth phi_D = 1 mrad exactly.
    fn default() -> Self {
        Self {
            velocity_north_m_s: InitialError::Random { sd: 0.3 },
            velocity_east_m_s: InitialError::Random { sd: 0.3 },
            tilt_north_rad: InitialError::Random { sd: 0.3e-3 },
            tilt_east_rad: InitialError::Random { sd: 0.3e-3 },
            azimuth_rad: InitialError::Fixed(1e-3),
        }
    }
}

impl InitialErrorConfig {
    /// No initial error at all.
    #[must_use]
    pub fn none() -> Self {
        Self {
            velocity_north_m_s: InitialError::Fixed(0.0),
            velocity_east_m_s: InitialError::Fixed(0.0),
            tilt_north_rad: InitialError::Fixed(0.0),
            tilt_east_rad: InitialError::Fixed(0.0),
            azimuth_rad: InitialError::Fixed(0.0),
        }
    }
}

/// Which events are produced.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct OutputConfig {
    /// Emit [`Event::Ins`].
    pub ins: bool,
    /// Emit [`Event::Gnss`].
    pub gnss: bool,
    /// Emit [`Event::Truth`].
    pub truth: bool,
    /// Emit the truth at every `truth_every`-th GNSS epoch only (>= 1).
    pub truth_every: u32,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            ins: true,
            gnss: true,
            truth: true,
            truth_every: 1,
        }
    }
}

/// Complete simulation configuration.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SimConfig {
    /// Seed of every random stream.
    pub seed: u64,
    /// Stamp of t = 0 (ns).
    pub start_ns: i64,
    /// Simulated duration (s).
    pub duration_s: f64,
    /// IMU (and mechanization) rate (Hz).
    pub imu_rate_hz: f64,
    /// INS output rate (Hz); must divide the IMU rate.
    pub ins_rate_hz: f64,
    /// GNSS and truth rate (Hz); must divide the IMU rate.
    pub gnss_rate_hz: f64,
    /// Rotating Earth (true) or Omega_ie = 0 in the kinematics (false).
    pub earth_rotation: bool,
    /// Flight profile.
    pub profile: ProfileConfig,
    /// IMU errors.
    pub imu: ImuErrorConfig,
    /// Initial INS errors.
    pub initial: InitialErrorConfig,
    /// GNSS velocity.
    pub gnss: GnssConfig,
    /// Event selection.
    pub output: OutputConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self::reference()
    }
}

impl SimConfig {
    /// The reference scenario: 2 h at 55 deg N, 10 km, 180-235 m/s, turns
    /// banked 15-30 deg every 2-5 min, speed changes and climbs; IMU 100 Hz
    /// with the default "1 deg/h" errors ([`ImuErrorConfig::default`]);
    /// 1 mrad initial azimuth error; INS 50 Hz; GNSS velocity 10 Hz,
    /// 0.1 m/s; seed 1; start 1 760 000 000 s.
    #[must_use]
    pub fn reference() -> Self {
        Self {
            seed: 1,
            start_ns: 1_760_000_000_000_000_000,
            duration_s: 7200.0,
            imu_rate_hz: 100.0,
            ins_rate_hz: 50.0,
            gnss_rate_hz: 10.0,
            earth_rotation: true,
            profile: ProfileConfig::default(),
            imu: ImuErrorConfig::default(),
            initial: InitialErrorConfig::default(),
            gnss: GnssConfig::default(),
            output: OutputConfig::default(),
        }
    }

    /// The same scenario with a perfect IMU, no initial errors and perfect
    /// GNSS.
    #[must_use]
    pub fn error_free(mut self) -> Self {
        self.imu = ImuErrorConfig::none();
        self.initial = InitialErrorConfig::none();
        self.gnss = GnssConfig::perfect();
        self
    }

    /// Checks every field.
    ///
    /// # Errors
    /// A message naming the first offending field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 1e7) {
            return Err(format!(
                "duration_s must be in (0, 1e7], got {}",
                self.duration_s
            ));
        }
        if !(self.imu_rate_hz.is_finite() && (1.0..=10_000.0).contains(&self.imu_rate_hz)) {
            return Err(format!(
                "imu_rate_hz must be in [1, 10000], got {}",
                self.imu_rate_hz
            ));
        }
        decimation("ins_rate_hz", self.ins_rate_hz, self.imu_rate_hz)?;
        decimation("gnss_rate_hz", self.gnss_rate_hz, self.imu_rate_hz)?;
        let end_ns = self.start_ns as f64 + self.duration_s * 1e9;
        if end_ns.is_nan() || end_ns >= 0.999 * i64::MAX as f64 {
            return Err("start_ns + duration_s overflows i64 ns".into());
        }
        if (self.duration_s * self.imu_rate_hz).round() < 1.0 {
            return Err("duration_s is shorter than one IMU step".into());
        }
        if self.output.truth_every == 0 {
            return Err("output.truth_every must be >= 1".into());
        }
        let i = &self.initial;
        for (name, e) in [
            ("velocity_north_m_s", i.velocity_north_m_s),
            ("velocity_east_m_s", i.velocity_east_m_s),
            ("tilt_north_rad", i.tilt_north_rad),
            ("tilt_east_rad", i.tilt_east_rad),
            ("azimuth_rad", i.azimuth_rad),
        ] {
            if !e.is_valid() {
                return Err(format!(
                    "initial.{name} must be finite (sd >= 0), got {e:?}"
                ));
            }
        }
        self.profile.validate()?;
        self.imu.validate()?;
        self.gnss.validate()
    }
}

/// Checks that `rate` (Hz) is positive and divides `imu_rate` (Hz).
fn decimation(name: &str, rate: f64, imu_rate: f64) -> Result<u64, String> {
    if !(rate.is_finite() && rate > 0.0 && rate <= imu_rate) {
        return Err(format!("{name} must be in (0, imu_rate_hz], got {rate}"));
    }
    let ratio = imu_rate / rate;
    if (ratio - ratio.round()).abs() > 1e-9 * ratio {
        return Err(format!(
            "{name} = {rate} does not divide imu_rate_hz = {imu_rate}"
        ));
    }
    Ok(ratio.round() as u64)
}

/// INS output: what a real INS publishes.
#[derive(Clone, Debug, PartialEq)]
pub struct InsSample {
    /// Stamp (ns).
    pub stamp_ns: i64,
    /// Computed velocity NED (m/s).
    pub velocity_ned: Vector3<f64>,
    /// Computed attitude, body (FRD) -> NED.
    pub attitude: UnitQuaternion<f64>,
    /// Computed latitude (rad).
    pub lat_rad: f64,
    /// Computed longitude (rad).
    pub lon_rad: f64,
    /// Height (m) (held to the truth).
    pub height_m: f64,
    /// Measured specific force, body, averaged over the last output
    /// interval: sum(dv) / interval (m/s^2).
    pub specific_force_body: Vector3<f64>,
    /// Measured angular rate w_ib^b, body, averaged over the last output
    /// interval: sum(dtheta) / interval (rad/s).
    pub angular_rate_body: Vector3<f64>,
}

/// GNSS velocity measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct GnssSample {
    /// Stamp (ns), nominal measurement time.
    pub stamp_ns: i64,
    /// Measured velocity NED (m/s).
    pub velocity_ned: Vector3<f64>,
    /// Configured noise standard deviation per axis (m/s).
    pub velocity_sd_m_s: f64,
}

/// Truth and INS errors at a GNSS epoch (same stamp as the GNSS sample).
#[derive(Clone, Debug, PartialEq)]
pub struct TruthSample {
    /// Stamp (ns).
    pub stamp_ns: i64,
    /// True velocity NED (m/s).
    pub velocity_ned: Vector3<f64>,
    /// True attitude, body (FRD) -> NED.
    pub attitude: UnitQuaternion<f64>,
    /// True latitude (rad).
    pub lat_rad: f64,
    /// True longitude (rad).
    pub lon_rad: f64,
    /// True height (m).
    pub height_m: f64,
    /// INS velocity error dV = V_ins - V_true, NED (m/s).
    pub velocity_error_ned: Vector3<f64>,
    /// INS attitude error phi, NED (rad): C_ins = (I - [phi x]) C_true.
    pub attitude_error_ned: Vector3<f64>,
    /// INS position error, NED (m): [dL (R_N + h), dlambda (R_E + h) cos L, -dh].
    pub position_error_ned_m: Vector3<f64>,
    /// Gyro error of the last IMU interval, body (rad/s): bias + GM + scale
    /// factor x true rate (ARW excluded).
    pub gyro_error_body: Vector3<f64>,
    /// Gyro GM part alone, body (rad/s).
    pub gyro_gm_body: Vector3<f64>,
    /// Accelerometer error of the last IMU interval, body (m/s^2): bias +
    /// GM + scale factor x true specific force (VRW excluded).
    pub accel_error_body: Vector3<f64>,
    /// Accelerometer GM part alone, body (m/s^2).
    pub accel_gm_body: Vector3<f64>,
    /// Gyro GM sigma in force, per axis (rad/s).
    pub gyro_gm_sigma_rad_s: [f64; 3],
    /// Gyro GM tau in force, per axis (s).
    pub gyro_gm_tau_s: [f64; 3],
    /// GNSS latency (s).
    pub gnss_latency_s: f64,
    /// Whether the GNSS sample of this stamp is an outlier.
    pub gnss_outlier: bool,
    /// True specific force, NED, over the last IMU interval (m/s^2).
    pub specific_force_ned: Vector3<f64>,
    /// True specific force, body, over the last IMU interval (m/s^2).
    pub specific_force_body: Vector3<f64>,
    /// True angular rate w_ib^b, body, over the last IMU interval (rad/s).
    pub angular_rate_body: Vector3<f64>,
}

/// One output event. At equal stamps the order is Ins, Gnss, Truth.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// INS output.
    Ins(InsSample),
    /// GNSS velocity.
    Gnss(GnssSample),
    /// Truth and errors (boxed: it is large).
    Truth(Box<TruthSample>),
}

impl Event {
    /// Stamp of the event (ns).
    #[must_use]
    pub fn stamp_ns(&self) -> i64 {
        match self {
            Self::Ins(s) => s.stamp_ns,
            Self::Gnss(s) => s.stamp_ns,
            Self::Truth(s) => s.stamp_ns,
        }
    }
}

/// Error values drawn at the start of the run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrawnErrors {
    /// Constant gyro bias, body (rad/s).
    pub gyro_bias_body: Vector3<f64>,
    /// Constant accelerometer bias, body (m/s^2).
    pub accel_bias_body: Vector3<f64>,
    /// Initial velocity error dV, NED (m/s) (D = 0).
    pub velocity_error_ned: Vector3<f64>,
    /// Initial attitude error phi, NED (rad).
    pub attitude_error_ned: Vector3<f64>,
}

/// Stream numbers of the initial errors.
mod stream {
    pub const VEL_N: u64 = 70;
    pub const VEL_E: u64 = 71;
    pub const TILT_N: u64 = 72;
    pub const TILT_E: u64 = 73;
    pub const AZIMUTH: u64 = 74;
}

/// The simulator: an iterator over [`Event`]s in non-decreasing stamp order.
#[derive(Clone, Debug)]
pub struct Simulator {
    cfg: SimConfig,
    earth: Earth,
    dt_s: f64,
    n_steps: u64,
    ins_every: u64,
    gnss_every: u64,
    k: u64,
    profile: Profile,
    imu: ImuErrorModel,
    gnss: GnssModel,
    truth: TrueState,
    ins: NavState,
    sum_dtheta: Vector3<f64>,
    sum_dv: Vector3<f64>,
    /// True velocities of the last steps, newest last (for the latency).
    history: VecDeque<Vector3<f64>>,
    history_len: usize,
    pending: VecDeque<Event>,
    drawn: DrawnErrors,
}

impl Simulator {
    /// Validates `cfg` and sets the run up (draws the constant biases and
    /// the initial errors).
    ///
    /// # Errors
    /// The message of [`SimConfig::validate`].
    ///
    /// # Panics
    /// Never: every configuration that could make it fail is rejected by the
    /// validation.
    pub fn new(cfg: SimConfig) -> Result<Self, String> {
        cfg.validate()?;
        let dt_s = 1.0 / cfg.imu_rate_hz;
        let ins_every = decimation("ins_rate_hz", cfg.ins_rate_hz, cfg.imu_rate_hz)?;
        let gnss_every = decimation("gnss_rate_hz", cfg.gnss_rate_hz, cfg.imu_rate_hz)?;
        let earth = if cfg.earth_rotation {
            Earth::wgs84()
        } else {
            Earth::non_rotating()
        };
        let mut profile = Profile::new(&cfg.profile, dt_s, cfg.seed);
        let truth = profile
            .next()
            .ok_or_else(|| "the profile yielded no state".to_string())?;
        let imu = ImuErrorModel::new(&cfg.imu, cfg.seed, dt_s);
        let i = &cfg.initial;
        let dv0 = Vector3::new(
            i.velocity_north_m_s.draw(cfg.seed, stream::VEL_N),
            i.velocity_east_m_s.draw(cfg.seed, stream::VEL_E),
            0.0,
        );
        let phi0 = Vector3::new(
            i.tilt_north_rad.draw(cfg.seed, stream::TILT_N),
            i.tilt_east_rad.draw(cfg.seed, stream::TILT_E),
            i.azimuth_rad.draw(cfg.seed, stream::AZIMUTH),
        );
        let ins = NavState {
            att: apply_attitude_error(&truth.nav.att, &phi0),
            vel: truth.nav.vel + dv0,
            pos: truth.nav.pos,
        };
        let history_len = (cfg.gnss.latency_s * cfg.imu_rate_hz).ceil() as usize + 2;
        let mut history = VecDeque::with_capacity(history_len + 1);
        history.push_back(truth.nav.vel);
        let drawn = DrawnErrors {
            gyro_bias_body: imu.gyro_bias(),
            accel_bias_body: imu.accel_bias(),
            velocity_error_ned: dv0,
            attitude_error_ned: phi0,
        };
        Ok(Self {
            n_steps: (cfg.duration_s * cfg.imu_rate_hz).round() as u64,
            gnss: GnssModel::new(&cfg.gnss, cfg.seed),
            cfg,
            earth,
            dt_s,
            ins_every,
            gnss_every,
            k: 0,
            profile,
            imu,
            truth,
            ins,
            sum_dtheta: Vector3::zeros(),
            sum_dv: Vector3::zeros(),
            history,
            history_len,
            pending: VecDeque::with_capacity(4),
            drawn,
        })
    }

    /// The configuration of this run.
    #[must_use]
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// The constant biases and initial errors drawn for this run.
    #[must_use]
    pub fn drawn_errors(&self) -> &DrawnErrors {
        &self.drawn
    }

    /// Only the truth, at every `every`-th GNSS epoch (`every` >= 1; 0 is
    /// taken as 1): INS and GNSS events are not even built.
    pub fn truths(mut self, every: u32) -> impl Iterator<Item = TruthSample> {
        self.cfg.output = OutputConfig {
            ins: false,
            gnss: false,
            truth: true,
            truth_every: every.max(1),
        };
        self.filter_map(|e| match e {
            Event::Truth(t) => Some(*t),
            _ => None,
        })
    }

    fn stamp_ns(&self, k: u64) -> i64 {
        self.cfg.start_ns + (k as f64 * 1e9 / self.cfg.imu_rate_hz).round() as i64
    }

    /// True velocity at `latency_s` before the current step, linearly
    /// interpolated in the history (clamped to the first state).
    fn delayed_velocity(&self) -> Vector3<f64> {
        let mut lag = self.cfg.gnss.latency_s * self.cfg.imu_rate_hz;
        if (lag - lag.round()).abs() < 1e-9 {
            // A whole number of steps: no interpolation (and no rounding).
            lag = lag.round();
        }
        let newest = self.history.len() - 1;
        let whole = lag.floor();
        let frac = lag - whole;
        let back = whole as usize;
        if back >= newest {
            return self.history[0];
        }
        let later = self.history[newest - back];
        if frac == 0.0 {
            return later;
        }
        let earlier = self.history[newest - back - 1];
        later + (earlier - later) * frac
    }

    /// Advances one IMU step and queues its events.
    fn step(&mut self) {
        let prev = self.truth;
        self.truth = self.profile.next().unwrap_or(prev);
        self.k += 1;
        let inc = inverse_step(&self.earth, &prev.nav, &self.truth.nav, self.dt_s);
        let (dtheta, dv) = self.imu.step(&inc.dtheta, &inc.dv);
        let vertical = Vertical::Held {
            v_down_m_s: self.truth.nav.vel.z,
            h_m: self.truth.nav.pos.h_m,
        };
        self.ins = forward_step(&self.earth, &self.ins, &dtheta, &dv, self.dt_s, vertical).state;
        self.sum_dtheta += dtheta;
        self.sum_dv += dv;
        if self.history.len() >= self.history_len {
            self.history.pop_front();
        }
        self.history.push_back(self.truth.nav.vel);
        let stamp_ns = self.stamp_ns(self.k);

        if self.k.is_multiple_of(self.ins_every) {
            let interval = self.ins_every as f64 * self.dt_s;
            if self.cfg.output.ins {
                self.pending.push_back(Event::Ins(InsSample {
                    stamp_ns,
                    velocity_ned: self.ins.vel,
                    attitude: self.ins.att,
                    lat_rad: self.ins.pos.lat_rad,
                    lon_rad: self.ins.pos.lon_rad,
                    height_m: self.ins.pos.h_m,
                    specific_force_body: self.sum_dv / interval,
                    angular_rate_body: self.sum_dtheta / interval,
                }));
            }
            self.sum_dtheta = Vector3::zeros();
            self.sum_dv = Vector3::zeros();
        }
        if self.k.is_multiple_of(self.gnss_every) {
            let (v_gnss, outlier) = self.gnss.measure(&self.delayed_velocity());
            if self.cfg.output.gnss {
                self.pending.push_back(Event::Gnss(GnssSample {
                    stamp_ns,
                    velocity_ned: v_gnss,
                    velocity_sd_m_s: self.cfg.gnss.velocity_sd_m_s,
                }));
            }
            let epoch = self.k / self.gnss_every;
            if self.cfg.output.truth && epoch.is_multiple_of(u64::from(self.cfg.output.truth_every))
            {
                let t = self.truth_sample(stamp_ns, &inc, outlier);
                self.pending.push_back(Event::Truth(Box::new(t)));
            }
        }
    }

    fn truth_sample(
        &self,
        stamp_ns: i64,
        inc: &mechanization::Increments,
        outlier: bool,
    ) -> TruthSample {
        let t = &self.truth.nav;
        let local = Local::new(t.pos.lat_rad);
        let h = t.pos.h_m;
        let (sigma, tau) = self.imu.gyro_gm_params();
        TruthSample {
            stamp_ns,
            velocity_ned: t.vel,
            attitude: t.att,
            lat_rad: t.pos.lat_rad,
            lon_rad: t.pos.lon_rad,
            height_m: h,
            velocity_error_ned: self.ins.vel - t.vel,
            attitude_error_ned: attitude_error(&self.ins.att, &t.att),
            position_error_ned_m: Vector3::new(
                (self.ins.pos.lat_rad - t.pos.lat_rad) * (local.r_n_m + h),
                wrap_pi(self.ins.pos.lon_rad - t.pos.lon_rad) * (local.r_e_m + h) * local.cos_lat,
                -(self.ins.pos.h_m - h),
            ),
            gyro_error_body: self.imu.gyro_error(),
            gyro_gm_body: self.imu.gyro_gm(),
            accel_error_body: self.imu.accel_error(),
            accel_gm_body: self.imu.accel_gm(),
            gyro_gm_sigma_rad_s: sigma,
            gyro_gm_tau_s: tau,
            gnss_latency_s: self.cfg.gnss.latency_s,
            gnss_outlier: outlier,
            specific_force_ned: inc.dv_ned / self.dt_s,
            specific_force_body: inc.dv / self.dt_s,
            angular_rate_body: inc.dtheta / self.dt_s,
        }
    }
}

impl Iterator for Simulator {
    type Item = Event;

    fn next(&mut self) -> Option<Event> {
        loop {
            if let Some(e) = self.pending.pop_front() {
                return Some(e);
            }
            if self.k >= self.n_steps {
                return None;
            }
            self.step();
        }
    }
}
