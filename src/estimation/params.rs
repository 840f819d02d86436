//! The estimator's parameters, each declared once.
//!
//! `declare_params!` turns one declaration per parameter (its doc line, type,
//! default, SI unit, range check and an optional alternative unit) into the struct
//! field, the group's `Default`, and one row of the group's [`Spec`] table. Everything
//! else reads that table: the parameters-file layer (`crate::params`) reads YAML and
//! `-p` overrides through it, validates each field with [`check_value`], and generates
//! the README's parameter table and `config/ins_health.yaml` from it. Nothing about a
//! parameter is written twice.
//!
//! This module is part of the core and depends on nothing above it: the file layer
//! converts into [`EstimatorParams`]; the estimator never sees YAML.
//!
//! Every quantity is SI (m, s, rad, m/s, m/s^2, rad/s). A key may carry another unit as
//! a suffix ([`Alt`]: `sigma_w_nominal_deg_h`, `accel_sigma_mg`,
//! `initial_tilt_sigma_mrad`); the loader converts at the boundary.

use crate::estimation::model::{GyroModel, LoopModel};
use crate::estimation::units::{DEG_PER_HOUR, MILLI_G, MILLIRAD};

mod declare;

pub use declare::{
    Alt, Check, Choice, FieldMut, FieldRef, InvalidParam, ParamType, Spec, check_value, ordered,
    validate_fields,
};
pub(crate) use declare::{
    DEG, DEG_H, DEG_SQRT_H, M_S_SQRT_H, MG, MRAD, choice_names, choice_param_type, declare_params,
};

/// Frame convention of the incoming velocity vectors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Frame {
    /// East, North, Up (REP 103 navigation frame).
    #[default]
    Enu,
    /// North, East, Down (aerospace convention); converted to ENU on input.
    Ned,
}

choice_names!(Frame { Enu => "enu", Ned => "ned" });

/// Which error model the estimator runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ErrorModel {
    /// The paper's: one Schuler loop per horizontal channel (eqs. 4-10), for data that
    /// follow it (the paper's experiment, a platform INS in straight flight).
    Paper,
    /// The coupled navigation-frame model of a strapdown INS
    /// ([`crate::estimation::coupled`]): azimuth, specific force, Earth rate, latitude,
    /// aid latency. For real strapdown data.
    #[default]
    Coupled,
}

choice_names!(ErrorModel { Paper => "paper", Coupled => "coupled" });

use Check::{NonNegative, OpenUnit, Positive};

const fn count(min: usize, max: usize) -> Check {
    Check::Count { min, max }
}

declare_params! {
    /// The estimator's model and algorithm parameters (all SI).
    #[derive(Debug, Clone, PartialEq, serde::Serialize)]
    pub struct EstimatorParams {
        section "error model";
        /// Error model: coupled (a strapdown INS: azimuth, specific force, Earth rate, latitude, turn-on biases, aid latency) or paper (the seed paper's one Schuler loop per channel, eqs. 4-10).
        error_model: ErrorModel = ErrorModel::Coupled;
        unit "paper|coupled", check Check::Any;
        /// Gravity g in the Schuler loop (paper model).
        gravity: f64 = 9.80665;
        unit "m/s^2", check Positive;
        /// Earth radius R in the Schuler loop (paper model).
        earth_radius: f64 = 6.371e6;
        unit "m", check Positive;
        /// Accelerometer error standard deviation sigma_a (known to the filter).
        accel_sigma: f64 = 0.1 * MILLI_G;
        unit "m/s^2", check Positive, alt MG => in_file;
        /// Accelerometer error correlation time tau_a.
        accel_tau: f64 = 1200.0;
        unit "s", check Positive;
        /// Nominal (a-priori) gyro drift correlation time tau_m.
        tau_w_nominal: f64 = 3600.0;
        unit "s", check Positive;
        /// Nominal (a-priori) gyro drift standard deviation sigma_m.
        sigma_w_nominal: f64 = DEG_PER_HOUR;
        unit "rad/s", check Positive, alt DEG_H => in_file;
        /// Initial velocity error standard deviation.
        initial_velocity_sigma: f64 = 0.3;
        unit "m/s", check Positive;
        /// Initial tilt (vertical deflection) standard deviation.
        initial_tilt_sigma: f64 = 0.3 * MILLIRAD;
        unit "rad", check Positive, alt MRAD => in_file;
        /// Aid velocity noise standard deviation when the message carries no valid covariance.
        aid_velocity_sigma: f64 = 0.1;
        unit "m/s", check Positive;

        section "coupled error model (strapdown INS)";
        /// Velocity random walk of the accelerometers (white noise on the velocity error).
        velocity_random_walk: f64 = 0.01 / 60.0;
        unit "m/s/sqrt(s)", check NonNegative, alt M_S_SQRT_H => in_file;
        /// Angle random walk of the gyros (white noise on the attitude error).
        angle_random_walk: f64 = 0.005 * DEG_PER_HOUR * 60.0;
        unit "rad/sqrt(s)", check NonNegative, alt DEG_SQRT_H => in_file;
        /// Initial azimuth (heading) error standard deviation.
        initial_azimuth_sigma: f64 = 2.0 * MILLIRAD;
        unit "rad", check Positive, alt MRAD => in_file;
        /// Aid latency compensated: the aid at stamp t is compared with the INS at t - aid_latency.
        aid_latency: f64 = 0.0;
        unit "s", check Check::Range { min: -10.0, max: 10.0 };
        /// Initial standard deviation of the error of aid_latency (the latency is identified around it).
        aid_latency_sigma: f64 = 0.1;
        unit "s", check Positive;
        /// Latitude of the site, used while the INS publishes no position (position_topic); unset by default: the coupled model needs position_topic or this.
        ///
        /// Unset, the node, `replay` and `ledger import` refuse to run the coupled model
        /// without a `position_topic`: a wrong latitude (0 at 55 deg N) mistakes the
        /// Earth rate's couplings for a gyro drift and raises a false mismatch.
        site_latitude: Option<f64> = None;
        unit "rad", check Check::Range { min: -std::f64::consts::FRAC_PI_2, max: std::f64::consts::FRAC_PI_2 }, alt DEG => in_file;
        /// Ellipsoidal height of the site, used while the INS publishes no position.
        site_height: f64 = 0.0;
        unit "m", check Check::Range { min: -1e4, max: 1e5 };
        /// Turn-on gyro bias standard deviation per axis (the datasheet's bias repeatability), estimated as a constant of the flight.
        ///
        /// Every power-up of a gyro starts with a new constant bias on top of its
        /// in-run drift; without these states the bank absorbs it as a drift of very
        /// long correlation time and the tilt estimate turns overconfident. 0 leaves
        /// the biases out (a unit calibrated at every start).
        gyro_bias_sigma: f64 = DEG_PER_HOUR;
        unit "rad/s", check NonNegative, alt DEG_H => in_file;
        /// Period of the coupled filter's updates: the aid samples of each period are averaged into one observation (0: every aid sample).
        ///
        /// The error states change over minutes (the Schuler period is 84 min), so the
        /// mean of the aid samples of one second, taken at their mean time, carries
        /// their information; the bank then predicts and updates once a period instead
        /// of once a sample. Each sample is still gated on its own.
        coupled_update_period: f64 = 1.0;
        unit "s", check Check::Range { min: 0.0, max: 10.0 };

        section "identification box (log-spaced grid of drift models)";
        /// Lower edge of the identification box for tau_w.
        tau_w_min: f64 = 60.0;
        unit "s", check Positive;
        /// Upper edge of the identification box for tau_w (> tau_w_min).
        tau_w_max: f64 = 36000.0;
        unit "s", check Positive;
        /// Lower edge of the identification box for sigma_w.
        sigma_w_min: f64 = 0.001 * DEG_PER_HOUR;
        unit "rad/s", check Positive, alt DEG_H => in_file;
        /// Upper edge of the identification box for sigma_w (> sigma_w_min).
        sigma_w_max: f64 = 10.0 * DEG_PER_HOUR;
        unit "rad/s", check Positive, alt DEG_H => in_file;
        /// Number of log-spaced tau_w cells (3..=200).
        tau_w_cells: usize = 13;
        unit "count", check count(3, 200);
        /// Number of log-spaced sigma_w cells (3..=200).
        sigma_w_cells: usize = 33;
        unit "count", check count(3, 200);
        /// Time constant of the forgetting log-likelihood that weights the mixture.
        forgetting_time: f64 = 3600.0;
        unit "s", check Positive;
        /// Period of the parameter identification (peak interpolation, interval).
        identify_period: f64 = 10.0;
        unit "s", check Positive;
        /// Chi-square threshold of the identified interval (2 dof; 5.99 is 95%).
        interval_chi2: f64 = 5.99;
        unit "-", check Positive;
        /// Threshold of the model-mismatch flag on the windowed GLR, `2 (max L_f -
        /// L_f,nominal)` normalised to chi-square(2); 0 derives it from
        /// false_alarms_per_hour.
        ///
        /// The forgetting likelihoods make the test follow a drift model that changes in
        /// flight; the cumulative GLR is shown beside it ("GLR since start").
        glr_threshold: f64 = 0.0;
        unit "-", check NonNegative;

        section "health tests: false-alarm budget, block NIS, parameter at the edge";
        /// False alarms per channel and flight hour that each test (model mismatch,
        /// output inconsistent, parameter at edge) may raise on a healthy unit; the
        /// thresholds left at 0 are derived from it.
        false_alarms_per_hour: f64 = 0.001;
        unit "1/h", check OpenUnit;
        /// Length of one block of the block-NIS test.
        nis_block_length: f64 = 10.0;
        unit "s", check Positive;
        /// Number of blocks summed in the block-NIS statistic (its chi-square dof).
        nis_blocks: usize = 6;
        unit "count", check count(1, 10_000);
        /// Block-NIS raise threshold (> nis_clear_threshold); 0 derives it from
        /// false_alarms_per_hour (exactly, for a consistent filter).
        nis_raise_threshold: f64 = 0.0;
        unit "-", check NonNegative;
        /// Block-NIS clear threshold (< nis_raise_threshold).
        nis_clear_threshold: f64 = 5.35;
        unit "-", check Positive;
        /// Consecutive blocks above the raise threshold to raise the flag.
        nis_raise_count: usize = 2;
        unit "count", check count(1, 1_000_000);
        /// Consecutive blocks below the clear threshold to clear the flag.
        nis_clear_count: usize = 3;
        unit "count", check count(1, 1_000_000);
        /// Time the edge statistic must stay above its threshold to raise the edge flag,
        /// and below it to clear the flag.
        edge_persistence: f64 = 600.0;
        unit "s", check NonNegative;
        /// Threshold of the edge statistic (the one-sided score test at the box's edge,
        /// normalised to chi-square(1)); 0 derives it from false_alarms_per_hour.
        edge_threshold: f64 = 0.0;
        unit "-", check NonNegative;

        section "input handling";
        /// No aid update for longer than this (message time) makes a channel STALE.
        aid_timeout: f64 = 2.0;
        unit "s", check Positive;
        /// Innovation gate: |nu| / sqrt(S) beyond this rejects the aid sample.
        innovation_gate: f64 = 6.0;
        unit "-", check Positive;
        /// A stamp going backwards by more than this resets the estimator; smaller backward steps are rejected.
        time_jump_reset: f64 = 1.0;
        unit "s", check Positive;
        /// Length of INS history kept for interpolation.
        ins_buffer: f64 = 2.0;
        unit "s", check Positive;
        /// Largest INS sample interval that may be interpolated across (<= ins_buffer).
        ins_max_gap: f64 = 0.5;
        unit "s", check Positive;
        /// Largest number of aid samples waiting for INS coverage (1..=100000).
        max_pending_aid: usize = 64;
        unit "count", check count(1, 100_000);
        /// Relative change of gain and innovation variance under which a cell freezes its gain (steady state).
        ///
        /// Only while dt and r stay the same; 0 never freezes.
        gain_freeze_tolerance: f64 = 1e-8;
        unit "-", check NonNegative;
        /// Mixture weights below this are dropped (0 < weight_floor < 1).
        weight_floor: f64 = 1e-12;
        unit "-", check OpenUnit;
    }
}

impl EstimatorParams {
    /// The seed paper's experiment: the one-channel Schuler-loop model
    /// (`error_model: paper`) and every other parameter at its default.
    pub fn paper() -> Self {
        Self {
            error_model: ErrorModel::Paper,
            ..Self::default()
        }
    }

    /// The part of the paper's model every cell shares: g, R and the accelerometer
    /// error (eqs. 6, 9, 10).
    pub(crate) fn loop_model(&self) -> LoopModel {
        LoopModel {
            gravity: self.gravity,
            earth_radius: self.earth_radius,
            accel_sigma: self.accel_sigma,
            accel_tau: self.accel_tau,
        }
    }

    /// The nominal (a-priori) gyro-drift model `(tau_m, sigma_m)`.
    pub(crate) fn nominal_gyro(&self) -> GyroModel {
        GyroModel {
            tau: self.tau_w_nominal,
            sigma: self.sigma_w_nominal,
        }
    }

    /// Checks every estimator parameter on its own and against the others.
    ///
    /// # Errors
    /// [`InvalidParam`] naming the first offending key.
    pub fn validate(&self) -> Result<(), InvalidParam> {
        validate_fields(self, Self::SPECS)?;
        let seconds = |x: f64| format!("{x} s");
        let rad_s = |x: f64| format!("{x:e} rad/s = {} deg/h", x / DEG_PER_HOUR);
        let plain = |x: f64| format!("{x}");
        ordered(
            ("tau_w_min", self.tau_w_min),
            ("tau_w_max", self.tau_w_max),
            true,
            seconds,
        )?;
        ordered(
            ("sigma_w_min", self.sigma_w_min),
            ("sigma_w_max", self.sigma_w_max),
            true,
            rad_s,
        )?;
        let derived = self.nis_raise_threshold <= 0.0;
        let raise = if derived {
            crate::estimation::health::budget::nis_raise_threshold(
                self.false_alarms_per_hour,
                self.nis_block_length,
                self.nis_blocks,
                self.nis_raise_count,
            )
        } else {
            self.nis_raise_threshold
        };
        ordered(
            ("nis_clear_threshold", self.nis_clear_threshold),
            (
                if derived {
                    "nis_raise_threshold (derived from false_alarms_per_hour)"
                } else {
                    "nis_raise_threshold"
                },
                raise,
            ),
            true,
            plain,
        )?;
        ordered(
            ("coupled_update_period", self.coupled_update_period),
            ("aid_timeout", self.aid_timeout),
            true,
            seconds,
        )?;
        ordered(
            ("ins_max_gap", self.ins_max_gap),
            ("ins_buffer", self.ins_buffer),
            false,
            seconds,
        )
    }
}
