//! Parameters: one struct, documented defaults, SI units.
//!
//! Every quantity is SI (m, s, rad, m/s, m/s^2, rad/s). Files may use another unit only
//! where the key carries it as a suffix (`sigma_w_nominal_deg_h`, `accel_sigma_mg`,
//! `initial_tilt_sigma_mrad`); the loader converts at the boundary so the rest of the
//! crate never sees anything but SI.

use crate::units::{DEG_PER_HOUR, MILLI_G, MILLIRAD};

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

/// ROS message type carrying a velocity on an input topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum VelocityMsgType {
    /// `geometry_msgs/msg/TwistStamped` (linear part).
    #[default]
    TwistStamped,
    /// `geometry_msgs/msg/TwistWithCovarianceStamped`; a valid covariance is used.
    TwistWithCovarianceStamped,
    /// `geometry_msgs/msg/Vector3Stamped`.
    Vector3Stamped,
    /// `nav_msgs/msg/Odometry` (twist part; covariance used when valid).
    Odometry,
}

/// The estimator's model and algorithm parameters (all SI).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EstimatorParams {
    /// Gravity g in the Schuler loop, m/s^2.
    pub gravity: f64,
    /// Earth radius R in the Schuler loop, m.
    pub earth_radius: f64,
    /// Accelerometer error standard deviation sigma_a, m/s^2 (known to the filter).
    pub accel_sigma: f64,
    /// Accelerometer error correlation time tau_a, s.
    pub accel_tau: f64,
    /// Nominal (a-priori) gyro drift correlation time tau_m, s.
    pub tau_w_nominal: f64,
    /// Nominal (a-priori) gyro drift standard deviation sigma_m, rad/s.
    pub sigma_w_nominal: f64,
    /// Initial velocity error standard deviation, m/s.
    pub initial_velocity_sigma: f64,
    /// Initial tilt (vertical deflection) standard deviation, rad.
    pub initial_tilt_sigma: f64,
    /// Aid velocity noise standard deviation when the message carries no valid
    /// covariance, m/s.
    pub aid_velocity_sigma: f64,
    /// Lower edge of the identification box for tau_w, s.
    pub tau_w_min: f64,
    /// Upper edge of the identification box for tau_w, s.
    pub tau_w_max: f64,
    /// Lower edge of the identification box for sigma_w, rad/s.
    pub sigma_w_min: f64,
    /// Upper edge of the identification box for sigma_w, rad/s.
    pub sigma_w_max: f64,
    /// Number of log-spaced tau_w cells (>= 3).
    pub tau_w_cells: usize,
    /// Number of log-spaced sigma_w cells (>= 3).
    pub sigma_w_cells: usize,
    /// Time constant of the forgetting log-likelihood that weights the mixture, s.
    pub forgetting_time: f64,
    /// Period of the parameter identification (peak interpolation, interval), s.
    pub identify_period: f64,
    /// Chi-square threshold of the identified interval (2 dof; 5.99 is 95%).
    pub interval_chi2: f64,
    /// GLR threshold of the model-mismatch flag: 2 (max L_c - L_nominal).
    pub glr_threshold: f64,
    /// Length of one block of the block-NIS test, s.
    pub nis_block_length: f64,
    /// Number of blocks summed in the block-NIS statistic (its chi-square dof).
    pub nis_blocks: usize,
    /// Block-NIS raise threshold (chi2_6 at 1 - 1e-4 by default).
    pub nis_raise_threshold: f64,
    /// Block-NIS clear threshold.
    pub nis_clear_threshold: f64,
    /// Consecutive blocks above the raise threshold to raise the flag.
    pub nis_raise_count: usize,
    /// Consecutive blocks below the clear threshold to clear the flag.
    pub nis_clear_count: usize,
    /// Time the best cell must sit on the box boundary before the edge flag, s.
    pub edge_persistence: f64,
    /// No aid update for longer than this (message time) makes a channel STALE, s.
    pub aid_timeout: f64,
    /// Innovation gate: |nu| / sqrt(S) beyond this rejects the aid sample.
    pub innovation_gate: f64,
    /// A stamp going backwards by more than this resets the estimator, s; smaller
    /// backward steps are rejected.
    pub time_jump_reset: f64,
    /// Length of INS history kept for interpolation, s.
    pub ins_buffer: f64,
    /// Largest INS sample interval that may be interpolated across, s.
    pub ins_max_gap: f64,
    /// Largest number of aid samples waiting for INS coverage.
    pub max_pending_aid: usize,
    /// Relative change of gain and innovation variance under which a cell freezes
    /// its gain (steady state) while dt and r stay the same.
    pub gain_freeze_tolerance: f64,
    /// Mixture weights below this are dropped.
    pub weight_floor: f64,
}

/// Input/output parameters shared by `replay` and the live node.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct IoParams {
    /// INS velocity topic.
    pub ins_topic: String,
    /// Aid velocity topic.
    pub aid_topic: String,
    /// Message type on the INS topic.
    pub ins_type: VelocityMsgType,
    /// Message type on the aid topic.
    pub aid_type: VelocityMsgType,
    /// Frame of the INS velocity vectors.
    pub ins_frame: Frame,
    /// Frame of the aid velocity vectors.
    pub aid_frame: Frame,
    /// `hardware_id` written into every diagnostic status.
    pub hardware_id: String,
    /// Period of `/diagnostics` in message time, s (also sent at every level change).
    pub diagnostics_period: f64,
    /// ROS standard: take time from `/clock`.
    pub use_sim_time: bool,
}

/// All parameters of `ins-health`.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Params {
    /// Model and algorithm.
    pub estimator: EstimatorParams,
    /// Topics, types, frames.
    pub io: IoParams,
}

impl Default for EstimatorParams {
    fn default() -> Self {
        Self {
            gravity: 9.80665,
            earth_radius: 6.371e6,
            accel_sigma: 0.1 * MILLI_G,
            accel_tau: 1200.0,
            tau_w_nominal: 3600.0,
            sigma_w_nominal: 1.0 * DEG_PER_HOUR,
            initial_velocity_sigma: 0.3,
            initial_tilt_sigma: 0.3 * MILLIRAD,
            aid_velocity_sigma: 0.1,
            tau_w_min: 60.0,
            tau_w_max: 36000.0,
            sigma_w_min: 0.001 * DEG_PER_HOUR,
            sigma_w_max: 10.0 * DEG_PER_HOUR,
            tau_w_cells: 13,
            sigma_w_cells: 17,
            forgetting_time: 3600.0,
            identify_period: 10.0,
            interval_chi2: 5.99,
            glr_threshold: 13.8,
            nis_block_length: 10.0,
            nis_blocks: 6,
            nis_raise_threshold: 27.86,
            nis_clear_threshold: 5.35,
            nis_raise_count: 2,
            nis_clear_count: 3,
            edge_persistence: 600.0,
            aid_timeout: 2.0,
            innovation_gate: 6.0,
            time_jump_reset: 1.0,
            ins_buffer: 2.0,
            ins_max_gap: 0.5,
            max_pending_aid: 64,
            gain_freeze_tolerance: 1e-12,
            weight_floor: 1e-12,
        }
    }
}

impl Default for IoParams {
    fn default() -> Self {
        Self {
            ins_topic: "ins/velocity".into(),
            aid_topic: "aid/velocity".into(),
            ins_type: VelocityMsgType::TwistStamped,
            aid_type: VelocityMsgType::TwistStamped,
            ins_frame: Frame::Enu,
            aid_frame: Frame::Enu,
            hardware_id: "ins".into(),
            diagnostics_period: 1.0,
            use_sim_time: false,
        }
    }
}
