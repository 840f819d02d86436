//! Parameters: one struct, documented defaults, SI units.
//!
//! Every quantity is SI (m, s, rad, m/s, m/s^2, rad/s). Files may use another unit only
//! where the key carries it as a suffix (`sigma_w_nominal_deg_h`, `accel_sigma_mg`,
//! `initial_tilt_sigma_mrad`); the loader converts at the boundary so the rest of the
//! crate never sees anything but SI.
//!
//! # Parameters files
//! [`Params::from_yaml_file`] reads the ROS 2 `--params-file` format:
//!
//! ```yaml
//! /**:                    # or `ins_health:`, `/ns/ins_health:`, `/**/ins_health:`
//!   ros__parameters:
//!     aid_timeout: 2.0
//!     sigma_w_nominal_deg_h: 0.01
//! ```
//!
//! Keys are the field names of [`EstimatorParams`] and [`IoParams`] (flat; a nested
//! map is flattened with dots as rcl does, which yields an unknown key). Wildcard
//! blocks apply first, then blocks naming the node; blocks for other nodes are
//! ignored. [`parameter_table`] lists every key with its unit, default and meaning;
//! `config/ins_health.yaml` sets every key to its default.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::units::{DEG_PER_HOUR, MILLI_G, MILLIRAD};

#[cfg(test)]
mod tests;
mod value;

use value::{Entry, Value};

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
    ///
    /// Not chi2_2 at a fixed sample (13.8 at 1e-3): the statistic is watched at every
    /// sample for hours, and the chance that it ever crosses a level grows with the
    /// flight's length (measured: 2 of 88 eight-hour channel-runs with a correct model
    /// crossed 13.8, the highest at 21.3). 30 keeps that below about 1e-3 per 8 h flight
    /// and delays the detection of the paper's mismatch by about 10 s.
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
            glr_threshold: 30.0,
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
            gain_freeze_tolerance: 1e-8,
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

// ---------------------------------------------------------------------------------------
// Enum names
// ---------------------------------------------------------------------------------------

impl Frame {
    /// The parameter-file spelling: `"enu"` or `"ned"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Frame::Enu => "enu",
            Frame::Ned => "ned",
        }
    }

    /// Parses `"enu"` / `"ned"` (case-insensitive).
    pub fn parse(text: &str) -> Option<Self> {
        match text.to_ascii_lowercase().as_str() {
            "enu" => Some(Frame::Enu),
            "ned" => Some(Frame::Ned),
            _ => None,
        }
    }
}

impl VelocityMsgType {
    /// All variants, in documentation order.
    pub const ALL: [VelocityMsgType; 4] = [
        VelocityMsgType::TwistStamped,
        VelocityMsgType::TwistWithCovarianceStamped,
        VelocityMsgType::Vector3Stamped,
        VelocityMsgType::Odometry,
    ];

    /// The full ROS type name, e.g. `"geometry_msgs/msg/TwistStamped"`.
    pub fn ros_name(self) -> &'static str {
        match self {
            VelocityMsgType::TwistStamped => "geometry_msgs/msg/TwistStamped",
            VelocityMsgType::TwistWithCovarianceStamped => {
                "geometry_msgs/msg/TwistWithCovarianceStamped"
            }
            VelocityMsgType::Vector3Stamped => "geometry_msgs/msg/Vector3Stamped",
            VelocityMsgType::Odometry => "nav_msgs/msg/Odometry",
        }
    }

    /// Parses a full ROS type name, with or without the `/msg/` part
    /// (`"nav_msgs/msg/Odometry"` or `"nav_msgs/Odometry"`). Case-sensitive, as ROS is.
    pub fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| {
            let full = t.ros_name();
            text == full || text == full.replacen("/msg/", "/", 1)
        })
    }
}

// ---------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------

/// Why a parameters file, an override or a parameter set was rejected.
///
/// Every message starts with where the problem is (`file`, `file:line:column`, or the
/// override's source) and names the parameter key, e.g.
/// `config/x.yaml:7:5: parameter 'tau_w_min': must be a finite number > 0 s, got -5`.
/// The `origin` is empty for [`Params::validate`] on a struct built in code.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ParamError {
    /// The parameters file could not be read.
    #[error("{path}: cannot read parameters file: {error}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        #[source]
        error: std::io::Error,
    },
    /// The text is not valid YAML.
    #[error("{}YAML syntax error: {message}", prefix(origin))]
    Syntax {
        /// File (or override source).
        origin: String,
        /// 1-based line, when known.
        line: Option<u64>,
        /// 1-based column, when known.
        column: Option<u64>,
        /// The parser's message.
        message: String,
    },
    /// The file holds no `ros__parameters` block that applies to the node.
    #[error(
        "{origin}: no 'ros__parameters' block for node '{node}' (expected '/**:' or \
         '{node}:'; blocks found: {})",
        if found.is_empty() { "none".to_owned() } else { found.join(", ") }
    )]
    NoNodeBlock {
        /// The file.
        origin: String,
        /// The node's fully qualified name.
        node: String,
        /// Node names of the blocks the file does hold.
        found: Vec<String>,
    },
    /// The file is YAML but not laid out as a ROS 2 parameters file.
    #[error("{}'{key}': {reason}", prefix(origin))]
    Structure {
        /// File, with line and column when known.
        origin: String,
        /// The key (node name or `ros__parameters`) where the layout is wrong.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// A parameter key that `ins_health` does not have.
    #[error(
        "{}unknown parameter '{key}'{}",
        prefix(origin),
        suggestion.as_ref().map(|s| format!(" (did you mean '{s}'?)")).unwrap_or_default()
    )]
    UnknownKey {
        /// File, with line and column when known.
        origin: String,
        /// The key as given (nested maps flattened with dots).
        key: String,
        /// The closest known key, when one is near.
        suggestion: Option<String>,
    },
    /// A value of the wrong YAML type.
    #[error(
        "{}parameter '{key}': expected {expected}, found {found}",
        prefix(origin)
    )]
    WrongType {
        /// File, with line and column when known.
        origin: String,
        /// The key.
        key: String,
        /// The expected type.
        expected: String,
        /// What was found.
        found: String,
    },
    /// A value of the right type that is impossible (out of range, unknown name, ...).
    #[error("{}parameter '{key}': {reason}", prefix(origin))]
    InvalidValue {
        /// File, with line and column when known (empty after [`Params::validate`]).
        origin: String,
        /// The key.
        key: String,
        /// What is wrong, with the value.
        reason: String,
    },
    /// The same parameter given twice in one block, e.g. as `x` and `x_deg_h`.
    #[error(
        "{}parameter '{key}': given twice in one block (also as '{other}' at {other_origin}); \
         give it once",
        prefix(origin)
    )]
    Conflict {
        /// File, line and column of the second occurrence.
        origin: String,
        /// The key at the second occurrence.
        key: String,
        /// The key at the first occurrence (the same key, or its other unit form).
        other: String,
        /// File, line and column of the first occurrence.
        other_origin: String,
    },
}

fn prefix(origin: &str) -> String {
    if origin.is_empty() {
        String::new()
    } else {
        format!("{origin}: ")
    }
}

impl ParamError {
    /// The parameter key the error is about, when there is one.
    pub fn key(&self) -> Option<&str> {
        match self {
            ParamError::Structure { key, .. }
            | ParamError::UnknownKey { key, .. }
            | ParamError::WrongType { key, .. }
            | ParamError::InvalidValue { key, .. }
            | ParamError::Conflict { key, .. } => Some(key),
            ParamError::Read { .. }
            | ParamError::Syntax { .. }
            | ParamError::NoNodeBlock { .. } => None,
        }
    }

    /// Sets the origin of a validation error that has none (used when validating what
    /// a file produced, so the message names the file).
    fn with_origin(mut self, new_origin: &str) -> Self {
        if let ParamError::InvalidValue { origin, .. } = &mut self
            && origin.is_empty()
        {
            *origin = new_origin.to_owned();
        }
        self
    }
}

// ---------------------------------------------------------------------------------------
// The parameter table
// ---------------------------------------------------------------------------------------

/// One row of the parameter table: key, unit, default and meaning.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamInfo {
    /// The key in a parameters file (SI form).
    pub key: &'static str,
    /// SI unit (`"-"` for dimensionless, `"count"`, `"bool"`, `"string"`, ...).
    pub unit: &'static str,
    /// The default, formatted as in a parameters file (SI).
    pub default: String,
    /// What the parameter is.
    pub doc: &'static str,
    /// Documented alternative key with a unit suffix (e.g. `sigma_w_nominal_deg_h`).
    pub alt_key: Option<String>,
    /// Unit of the alternative key (e.g. `deg/h`).
    pub alt_unit: Option<&'static str>,
}

/// A documented unit-suffix form of a key.
#[derive(Debug, Clone, Copy)]
struct Alt {
    suffix: &'static str,
    unit: &'static str,
    /// SI value = file value * factor.
    factor: f64,
}

const DEG_H: Alt = Alt {
    suffix: "_deg_h",
    unit: "deg/h",
    factor: DEG_PER_HOUR,
};
const MG: Alt = Alt {
    suffix: "_mg",
    unit: "mg",
    factor: MILLI_G,
};
const MRAD: Alt = Alt {
    suffix: "_mrad",
    unit: "mrad",
    factor: MILLIRAD,
};

/// Range check of one field on its own.
#[derive(Debug, Clone, Copy)]
enum Check {
    /// Finite and > 0.
    Positive,
    /// Finite and >= 0.
    NonNegative,
    /// 0 < x < 1.
    OpenUnit,
    /// min <= n <= max.
    Count { min: usize, max: usize },
    /// Non-empty valid ROS topic name.
    Topic,
    /// Anything of the right type.
    Any,
}

enum FieldRef<'a> {
    F64(&'a f64),
    Usize(&'a usize),
    Bool(&'a bool),
    Str(&'a String),
    Frame(&'a Frame),
    MsgType(&'a VelocityMsgType),
}

enum FieldMut<'a> {
    F64(&'a mut f64),
    Usize(&'a mut usize),
    Bool(&'a mut bool),
    Str(&'a mut String),
    Frame(&'a mut Frame),
    MsgType(&'a mut VelocityMsgType),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Group {
    Estimator,
    Io,
}

struct Spec {
    group: Group,
    key: &'static str,
    unit: &'static str,
    doc: &'static str,
    check: Check,
    alt: Option<Alt>,
    get: for<'a> fn(&'a Params) -> FieldRef<'a>,
    set: for<'a> fn(&'a mut Params) -> FieldMut<'a>,
}

macro_rules! spec {
    (@group estimator) => {
        Group::Estimator
    };
    (@group io) => {
        Group::Io
    };
    ($group:ident . $field:ident, $kind:ident, $unit:expr, $check:expr, $alt:expr, $doc:expr) => {
        Spec {
            group: spec!(@group $group),
            key: stringify!($field),
            unit: $unit,
            doc: $doc,
            check: $check,
            alt: $alt,
            get: |p| FieldRef::$kind(&p.$group.$field),
            set: |p| FieldMut::$kind(&mut p.$group.$field),
        }
    };
}

const fn count(min: usize, max: usize) -> Check {
    Check::Count { min, max }
}

use Check::{Any, NonNegative, OpenUnit, Positive, Topic};

/// Every parameter, in file order.
static SPECS: &[Spec] = &[
    spec!(
        estimator.gravity,
        F64,
        "m/s^2",
        Positive,
        None,
        "Gravity g in the Schuler loop."
    ),
    spec!(
        estimator.earth_radius,
        F64,
        "m",
        Positive,
        None,
        "Earth radius R in the Schuler loop."
    ),
    spec!(
        estimator.accel_sigma,
        F64,
        "m/s^2",
        Positive,
        Some(MG),
        "Accelerometer error standard deviation sigma_a (known to the filter)."
    ),
    spec!(
        estimator.accel_tau,
        F64,
        "s",
        Positive,
        None,
        "Accelerometer error correlation time tau_a."
    ),
    spec!(
        estimator.tau_w_nominal,
        F64,
        "s",
        Positive,
        None,
        "Nominal (a-priori) gyro drift correlation time tau_m."
    ),
    spec!(
        estimator.sigma_w_nominal,
        F64,
        "rad/s",
        Positive,
        Some(DEG_H),
        "Nominal (a-priori) gyro drift standard deviation sigma_m."
    ),
    spec!(
        estimator.initial_velocity_sigma,
        F64,
        "m/s",
        Positive,
        None,
        "Initial velocity error standard deviation."
    ),
    spec!(
        estimator.initial_tilt_sigma,
        F64,
        "rad",
        Positive,
        Some(MRAD),
        "Initial tilt (vertical deflection) standard deviation."
    ),
    spec!(
        estimator.aid_velocity_sigma,
        F64,
        "m/s",
        Positive,
        None,
        "Aid velocity noise standard deviation when the message carries no valid covariance."
    ),
    spec!(
        estimator.tau_w_min,
        F64,
        "s",
        Positive,
        None,
        "Lower edge of the identification box for tau_w."
    ),
    spec!(
        estimator.tau_w_max,
        F64,
        "s",
        Positive,
        None,
        "Upper edge of the identification box for tau_w (> tau_w_min)."
    ),
    spec!(
        estimator.sigma_w_min,
        F64,
        "rad/s",
        Positive,
        Some(DEG_H),
        "Lower edge of the identification box for sigma_w."
    ),
    spec!(
        estimator.sigma_w_max,
        F64,
        "rad/s",
        Positive,
        Some(DEG_H),
        "Upper edge of the identification box for sigma_w (> sigma_w_min)."
    ),
    spec!(
        estimator.tau_w_cells,
        Usize,
        "count",
        count(3, 200),
        None,
        "Number of log-spaced tau_w cells (3..=200)."
    ),
    spec!(
        estimator.sigma_w_cells,
        Usize,
        "count",
        count(3, 200),
        None,
        "Number of log-spaced sigma_w cells (3..=200)."
    ),
    spec!(
        estimator.forgetting_time,
        F64,
        "s",
        Positive,
        None,
        "Time constant of the forgetting log-likelihood that weights the mixture."
    ),
    spec!(
        estimator.identify_period,
        F64,
        "s",
        Positive,
        None,
        "Period of the parameter identification (peak interpolation, interval)."
    ),
    spec!(
        estimator.interval_chi2,
        F64,
        "-",
        Positive,
        None,
        "Chi-square threshold of the identified interval (2 dof; 5.99 is 95%)."
    ),
    spec!(
        estimator.glr_threshold,
        F64,
        "-",
        Positive,
        None,
        "GLR threshold of the model-mismatch flag: 2 (max L_c - L_nominal)."
    ),
    spec!(
        estimator.nis_block_length,
        F64,
        "s",
        Positive,
        None,
        "Length of one block of the block-NIS test."
    ),
    spec!(
        estimator.nis_blocks,
        Usize,
        "count",
        count(1, 10_000),
        None,
        "Number of blocks summed in the block-NIS statistic (its chi-square dof)."
    ),
    spec!(
        estimator.nis_raise_threshold,
        F64,
        "-",
        Positive,
        None,
        "Block-NIS raise threshold (chi2_6 at 1 - 1e-4 by default)."
    ),
    spec!(
        estimator.nis_clear_threshold,
        F64,
        "-",
        Positive,
        None,
        "Block-NIS clear threshold (< nis_raise_threshold)."
    ),
    spec!(
        estimator.nis_raise_count,
        Usize,
        "count",
        count(1, 1_000_000),
        None,
        "Consecutive blocks above the raise threshold to raise the flag."
    ),
    spec!(
        estimator.nis_clear_count,
        Usize,
        "count",
        count(1, 1_000_000),
        None,
        "Consecutive blocks below the clear threshold to clear the flag."
    ),
    spec!(
        estimator.edge_persistence,
        F64,
        "s",
        NonNegative,
        None,
        "Time the best cell must sit on the box boundary before the edge flag."
    ),
    spec!(
        estimator.aid_timeout,
        F64,
        "s",
        Positive,
        None,
        "No aid update for longer than this (message time) makes a channel STALE."
    ),
    spec!(
        estimator.innovation_gate,
        F64,
        "-",
        Positive,
        None,
        "Innovation gate: |nu| / sqrt(S) beyond this rejects the aid sample."
    ),
    spec!(
        estimator.time_jump_reset,
        F64,
        "s",
        Positive,
        None,
        "A stamp going backwards by more than this resets the estimator; smaller backward steps are rejected."
    ),
    spec!(
        estimator.ins_buffer,
        F64,
        "s",
        Positive,
        None,
        "Length of INS history kept for interpolation."
    ),
    spec!(
        estimator.ins_max_gap,
        F64,
        "s",
        Positive,
        None,
        "Largest INS sample interval that may be interpolated across (<= ins_buffer)."
    ),
    spec!(
        estimator.max_pending_aid,
        Usize,
        "count",
        count(1, 100_000),
        None,
        "Largest number of aid samples waiting for INS coverage (1..=100000)."
    ),
    spec!(
        estimator.gain_freeze_tolerance,
        F64,
        "-",
        NonNegative,
        None,
        "Relative change of gain and innovation variance under which a cell freezes its gain (steady state)."
    ),
    spec!(
        estimator.weight_floor,
        F64,
        "-",
        OpenUnit,
        None,
        "Mixture weights below this are dropped (0 < weight_floor < 1)."
    ),
    spec!(
        io.ins_topic,
        Str,
        "topic",
        Topic,
        None,
        "INS velocity topic."
    ),
    spec!(
        io.aid_topic,
        Str,
        "topic",
        Topic,
        None,
        "Aid velocity topic."
    ),
    spec!(
        io.ins_type,
        MsgType,
        "msg type",
        Any,
        None,
        "Message type on the INS topic: geometry_msgs/msg/TwistStamped, geometry_msgs/msg/TwistWithCovarianceStamped, geometry_msgs/msg/Vector3Stamped or nav_msgs/msg/Odometry."
    ),
    spec!(
        io.aid_type,
        MsgType,
        "msg type",
        Any,
        None,
        "Message type on the aid topic (same choices as ins_type)."
    ),
    spec!(
        io.ins_frame,
        Frame,
        "enu|ned",
        Any,
        None,
        "Frame of the INS velocity vectors: enu or ned."
    ),
    spec!(
        io.aid_frame,
        Frame,
        "enu|ned",
        Any,
        None,
        "Frame of the aid velocity vectors: enu or ned."
    ),
    spec!(
        io.hardware_id,
        Str,
        "string",
        Any,
        None,
        "hardware_id written into every diagnostic status."
    ),
    spec!(
        io.diagnostics_period,
        F64,
        "s",
        Positive,
        None,
        "Period of /diagnostics in message time (also sent at every level change)."
    ),
    spec!(
        io.use_sim_time,
        Bool,
        "bool",
        Any,
        None,
        "ROS standard: take time from /clock."
    ),
];

/// Every parameter with its SI unit, default and meaning, in file order (feeds the
/// README table and `config/ins_health.yaml`).
pub fn parameter_table() -> Vec<ParamInfo> {
    let defaults = Params::default();
    SPECS
        .iter()
        .map(|s| ParamInfo {
            key: s.key,
            unit: s.unit,
            default: format_field(&(s.get)(&defaults)),
            doc: s.doc,
            alt_key: s.alt.map(|a| format!("{}{}", s.key, a.suffix)),
            alt_unit: s.alt.map(|a| a.unit),
        })
        .collect()
}

/// Formats a float so that any YAML parser (1.1 or 1.2, rcl's included) reads it back
/// as the same double: shortest round-trip digits, always with a `.`.
fn format_f64(x: f64) -> String {
    if x.is_nan() {
        return ".nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 {
            ".inf".into()
        } else {
            "-.inf".into()
        };
    }
    let s = format!("{x:?}");
    if s.contains('.') {
        s
    } else if let Some(e) = s.find('e') {
        format!("{}.0{}", &s[..e], &s[e..])
    } else {
        format!("{s}.0")
    }
}

fn quote(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04x}", u32::from(c));
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn format_field(f: &FieldRef<'_>) -> String {
    match f {
        FieldRef::F64(x) => format_f64(**x),
        FieldRef::Usize(n) => n.to_string(),
        FieldRef::Bool(b) => b.to_string(),
        FieldRef::Str(s) => quote(s),
        FieldRef::Frame(fr) => fr.as_str().to_owned(),
        FieldRef::MsgType(t) => quote(t.ros_name()),
    }
}

/// Levenshtein distance (characters), for "did you mean" suggestions.
fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The closest known key (SI or suffix form) within distance 3; for a dotted key
/// (flattened nested map) whose last part is a known key, that key.
fn suggest(key: &str) -> Option<String> {
    let candidates = SPECS.iter().flat_map(|s| {
        std::iter::once(s.key.to_owned()).chain(s.alt.map(|a| format!("{}{}", s.key, a.suffix)))
    });
    let last = key.rsplit('.').next().unwrap_or(key);
    let mut best: Option<(usize, String)> = None;
    for c in candidates {
        let d = levenshtein(key, &c).min(if last == c { 0 } else { usize::MAX });
        if d <= 3 && best.as_ref().is_none_or(|(bd, _)| d < *bd) {
            best = Some((d, c));
        }
    }
    best.map(|(_, c)| c)
}

/// Finds the spec of a key; the `Alt` is `Some` when the key is the suffix form.
fn lookup(key: &str) -> Option<(&'static Spec, Option<Alt>)> {
    SPECS.iter().find_map(|s| {
        if s.key == key {
            Some((s, None))
        } else {
            s.alt
                .filter(|a| key.strip_suffix(a.suffix) == Some(s.key))
                .map(|a| (s, Some(a)))
        }
    })
}

/// Checks a ROS topic name (relative, absolute or `~`-private; no substitutions).
fn check_topic(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("must be a non-empty ROS topic name".into());
    }
    let bad = |why: &str| Err(format!("{name:?} is not a valid ROS topic name: {why}"));
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '/' | '~')))
    {
        return bad(&format!(
            "character {c:?} (only letters, digits, '_', '/' and a leading '~' are allowed)"
        ));
    }
    if name.chars().skip(1).any(|c| c == '~') {
        return bad("'~' may only be the first character");
    }
    if name.starts_with('~') && name.len() > 1 && !name.starts_with("~/") {
        return bad("'~' must be followed by '/'");
    }
    if name.ends_with('/') {
        return bad("it must not end with '/'");
    }
    if name.contains("//") {
        return bad("it must not contain '//'");
    }
    if name
        .split('/')
        .any(|token| token.starts_with(|c: char| c.is_ascii_digit()))
    {
        return bad("a name part must not start with a digit");
    }
    Ok(())
}

/// Checks one field on its own; `unit` is the unit the value is expressed in.
fn check_value(check: Check, value: &FieldRef<'_>, unit: &str) -> Result<(), String> {
    let unit_sp = if unit == "-" {
        String::new()
    } else {
        format!(" {unit}")
    };
    match (check, value) {
        (Check::Positive, FieldRef::F64(x)) if !(x.is_finite() && **x > 0.0) => {
            Err(format!("must be a finite number > 0{unit_sp}, got {x}"))
        }
        (Check::NonNegative, FieldRef::F64(x)) if !(x.is_finite() && **x >= 0.0) => {
            Err(format!("must be a finite number >= 0{unit_sp}, got {x}"))
        }
        (Check::OpenUnit, FieldRef::F64(x)) if !(**x > 0.0 && **x < 1.0) => {
            Err(format!("must be > 0 and < 1, got {x}"))
        }
        (Check::Count { min, max }, FieldRef::Usize(n)) if **n < min || **n > max => {
            Err(format!("must be an integer in {min}..={max}, got {n}"))
        }
        (Check::Topic, FieldRef::Str(s)) => check_topic(s),
        _ => Ok(()),
    }
}

/// Checks `lo < hi` (`strict`) or `lo <= hi`, naming `lo` in the error.
fn ordered(
    lo: &str,
    lo_v: f64,
    hi: &str,
    hi_v: f64,
    strict: bool,
    show: impl Fn(f64) -> String,
) -> Result<(), ParamError> {
    if (strict && lo_v < hi_v) || (!strict && lo_v <= hi_v) {
        Ok(())
    } else {
        let op = if strict { "<" } else { "<=" };
        Err(invalid(
            lo,
            format!("must be {op} {hi} ({}), got {}", show(hi_v), show(lo_v)),
        ))
    }
}

fn invalid(key: &str, reason: String) -> ParamError {
    ParamError::InvalidValue {
        origin: String::new(),
        key: key.to_owned(),
        reason,
    }
}

impl EstimatorParams {
    /// Checks every estimator parameter on its own and against the others.
    ///
    /// # Errors
    /// [`ParamError::InvalidValue`] naming the first offending key (empty `origin`).
    pub fn validate(&self) -> Result<(), ParamError> {
        let p = Params {
            estimator: self.clone(),
            io: IoParams::default(),
        };
        validate_fields(&p, Group::Estimator)?;
        let e = self;
        let seconds = |x: f64| format!("{x} s");
        let rad_s = |x: f64| format!("{x:e} rad/s = {} deg/h", x / DEG_PER_HOUR);
        let plain = |x: f64| format!("{x}");
        ordered(
            "tau_w_min",
            e.tau_w_min,
            "tau_w_max",
            e.tau_w_max,
            true,
            seconds,
        )?;
        ordered(
            "sigma_w_min",
            e.sigma_w_min,
            "sigma_w_max",
            e.sigma_w_max,
            true,
            rad_s,
        )?;
        ordered(
            "nis_clear_threshold",
            e.nis_clear_threshold,
            "nis_raise_threshold",
            e.nis_raise_threshold,
            true,
            plain,
        )?;
        ordered(
            "ins_max_gap",
            e.ins_max_gap,
            "ins_buffer",
            e.ins_buffer,
            false,
            seconds,
        )?;
        Ok(())
    }
}

impl IoParams {
    /// Checks the topics (valid ROS names) and the diagnostics period.
    ///
    /// # Errors
    /// [`ParamError::InvalidValue`] naming the offending key (empty `origin`).
    pub fn validate(&self) -> Result<(), ParamError> {
        let p = Params {
            estimator: EstimatorParams::default(),
            io: self.clone(),
        };
        validate_fields(&p, Group::Io)
    }
}

fn validate_fields(p: &Params, group: Group) -> Result<(), ParamError> {
    for s in SPECS.iter().filter(|s| s.group == group) {
        check_value(s.check, &(s.get)(p), s.unit).map_err(|reason| invalid(s.key, reason))?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Loading
// ---------------------------------------------------------------------------------------

/// The key under a node name that holds its parameters.
const ROS_PARAMETERS: &str = "ros__parameters";

fn at(origin: &str, line: u64, column: u64) -> String {
    if line == 0 {
        origin.to_owned()
    } else {
        format!("{origin}:{line}:{column}")
    }
}

/// One `ros__parameters` block: the node-name pattern (segments) and its entries.
struct Block<'a> {
    segments: Vec<String>,
    entries: &'a [Entry],
}

impl Block<'_> {
    fn name(&self) -> String {
        format!("/{}", self.segments.join("/"))
    }

    fn is_wildcard(&self) -> bool {
        self.segments.iter().any(|s| s.contains('*'))
    }
}

/// Matches node-name segments against a pattern where `**` is any number of segments
/// and `*` is exactly one (rcl's wildcards).
fn glob_match(pattern: &[String], name: &[&str]) -> bool {
    match pattern.split_first() {
        None => name.is_empty(),
        Some((p, rest)) if p == "**" => (0..=name.len()).any(|k| glob_match(rest, &name[k..])),
        Some((p, rest)) => match name.split_first() {
            Some((n, name_rest)) => (p == "*" || p == n) && glob_match(rest, name_rest),
            None => false,
        },
    }
}

/// Walks the node-name levels of a parameters file and collects every
/// `ros__parameters` block (namespaces may be nested maps or `/`-joined keys).
fn collect_blocks<'a>(
    entries: &'a [Entry],
    segments: &[String],
    origin: &str,
    out: &mut Vec<Block<'a>>,
) -> Result<(), ParamError> {
    for e in entries {
        let here = at(origin, e.line, e.column);
        if e.key == ROS_PARAMETERS {
            if segments.is_empty() {
                return Err(ParamError::Structure {
                    origin: here,
                    key: e.key.clone(),
                    reason: "must be under a node name (e.g. '/**:' or 'ins_health:')".into(),
                });
            }
            match &e.value {
                Value::Map(params) => out.push(Block {
                    segments: segments.to_vec(),
                    entries: params,
                }),
                Value::Null => out.push(Block {
                    segments: segments.to_vec(),
                    entries: &[],
                }),
                other => {
                    return Err(ParamError::Structure {
                        origin: here,
                        key: e.key.clone(),
                        reason: format!("expected a map of parameters, found {}", other.describe()),
                    });
                }
            }
        } else {
            match &e.value {
                Value::Map(children) => {
                    let mut next = segments.to_vec();
                    next.extend(
                        e.key
                            .split('/')
                            .filter(|s| !s.is_empty())
                            .map(str::to_owned),
                    );
                    collect_blocks(children, &next, origin, out)?;
                }
                other => {
                    return Err(ParamError::Structure {
                        origin: here,
                        key: e.key.clone(),
                        reason: format!(
                            "expected a node name or namespace holding '{ROS_PARAMETERS}:', \
                             found {}",
                            other.describe()
                        ),
                    });
                }
            }
        }
    }
    Ok(())
}

/// A parameter of a block after flattening nested maps with dots (as rcl does).
struct Flat<'a> {
    key: String,
    origin: String,
    value: &'a Value,
}

fn flatten<'a>(entries: &'a [Entry], prefix: &str, origin: &str, out: &mut Vec<Flat<'a>>) {
    for e in entries {
        let key = if prefix.is_empty() {
            e.key.clone()
        } else {
            format!("{prefix}.{}", e.key)
        };
        match &e.value {
            Value::Map(children) => flatten(children, &key, origin, out),
            value => out.push(Flat {
                key,
                origin: at(origin, e.line, e.column),
                value,
            }),
        }
    }
}

/// The fully qualified node name: `ins_health` -> `/ins_health`.
fn node_fqn(node_name: &str) -> String {
    let trimmed = node_name.trim();
    if trimmed.starts_with('/') {
        trimmed.to_owned()
    } else {
        format!("/{trimmed}")
    }
}

fn unknown_key(key: &str, origin: &str) -> ParamError {
    ParamError::UnknownKey {
        origin: origin.to_owned(),
        key: key.to_owned(),
        suggestion: suggest(key),
    }
}

fn resolve(key: &str, origin: &str) -> Result<(&'static Spec, Option<Alt>), ParamError> {
    lookup(key).ok_or_else(|| unknown_key(key, origin))
}

/// Stores one value (converted to SI) after checking its type and its own range.
fn set_value(
    p: &mut Params,
    spec: &Spec,
    alt: Option<Alt>,
    key: &str,
    value: &Value,
    origin: &str,
) -> Result<(), ParamError> {
    let wrong = |expected: String| ParamError::WrongType {
        origin: origin.to_owned(),
        key: key.to_owned(),
        expected,
        found: value.describe(),
    };
    let bad = |reason: String| ParamError::InvalidValue {
        origin: origin.to_owned(),
        key: key.to_owned(),
        reason,
    };
    let unit = alt.map_or(spec.unit, |a| a.unit);
    match (spec.set)(p) {
        FieldMut::F64(slot) => {
            let raw = match value {
                Value::Float(f) => *f,
                // ROS files often say `2` for a double; accept it.
                #[allow(clippy::cast_precision_loss)]
                Value::Int(i) => *i as f64,
                _ => return Err(wrong(format!("a number ({unit})"))),
            };
            check_value(spec.check, &FieldRef::F64(&raw), unit).map_err(bad)?;
            *slot = alt.map_or(raw, |a| raw * a.factor);
        }
        FieldMut::Usize(slot) => {
            let Value::Int(i) = value else {
                return Err(wrong("an integer".into()));
            };
            let n = usize::try_from(*i).map_err(|_| {
                bad(match spec.check {
                    Check::Count { min, max } => {
                        format!("must be an integer in {min}..={max}, got {i}")
                    }
                    _ => format!("must be a non-negative integer, got {i}"),
                })
            })?;
            check_value(spec.check, &FieldRef::Usize(&n), unit).map_err(bad)?;
            *slot = n;
        }
        FieldMut::Bool(slot) => {
            let Value::Bool(b) = value else {
                return Err(wrong("a boolean (true or false)".into()));
            };
            *slot = *b;
        }
        FieldMut::Str(slot) => {
            let Value::Str(s) = value else {
                return Err(wrong("a string".into()));
            };
            check_value(spec.check, &FieldRef::Str(s), unit).map_err(bad)?;
            slot.clone_from(s);
        }
        FieldMut::Frame(slot) => {
            let Value::Str(s) = value else {
                return Err(wrong("a string (\"enu\" or \"ned\")".into()));
            };
            *slot = Frame::parse(s)
                .ok_or_else(|| bad(format!("must be \"enu\" or \"ned\", got {s:?}")))?;
        }
        FieldMut::MsgType(slot) => {
            let Value::Str(s) = value else {
                return Err(wrong("a ROS message type name (string)".into()));
            };
            *slot = VelocityMsgType::parse(s).ok_or_else(|| {
                let names: Vec<&str> = VelocityMsgType::ALL.iter().map(|t| t.ros_name()).collect();
                bad(format!("must be one of {}, got {s:?}", names.join(", ")))
            })?;
        }
    }
    Ok(())
}

impl Params {
    /// Loads a ROS 2 parameters file (the `--params-file` format) for the node
    /// `node_name` (`ins_health`, `/ins_health` or `/ns/ins_health`), on top of the
    /// defaults, and validates the result.
    ///
    /// Blocks for `/**` (and other wildcard patterns that match) apply first, then
    /// blocks naming the node exactly, each group in file order; later values override
    /// earlier ones. Blocks for other nodes are ignored.
    ///
    /// # Errors
    /// [`ParamError::Read`] if the file cannot be read; otherwise as
    /// [`Params::from_yaml_str`], with the path as the source name.
    pub fn from_yaml_file(path: &Path, node_name: &str) -> Result<Params, ParamError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|error| ParamError::Read {
            path: name.clone(),
            error,
        })?;
        Self::from_yaml_str(&text, &name, node_name)
    }

    /// Loads parameters-file text; `source_name` names it in error messages.
    ///
    /// # Errors
    /// - [`ParamError::Syntax`]: the text is not YAML.
    /// - [`ParamError::Structure`]: not laid out as `node: ros__parameters: {...}`.
    /// - [`ParamError::NoNodeBlock`]: no block applies to this node.
    /// - [`ParamError::UnknownKey`], [`ParamError::WrongType`],
    ///   [`ParamError::InvalidValue`], [`ParamError::Conflict`]: a bad parameter.
    pub fn from_yaml_str(
        text: &str,
        source_name: &str,
        node_name: &str,
    ) -> Result<Params, ParamError> {
        let mut params = Params::default();
        params.apply_yaml_str(text, source_name, node_name)?;
        params.validate().map_err(|e| e.with_origin(source_name))?;
        Ok(params)
    }

    /// Applies a parameters file on top of `self` (for several `--params-file`s, applied
    /// in order), without the cross-parameter [`Params::validate`], which the caller runs
    /// after the last file and override.
    ///
    /// # Errors
    /// [`ParamError::Read`] if the file cannot be read; otherwise as
    /// [`Params::apply_yaml_str`].
    pub fn apply_yaml_file(&mut self, path: &Path, node_name: &str) -> Result<(), ParamError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|error| ParamError::Read {
            path: name.clone(),
            error,
        })?;
        self.apply_yaml_str(&text, &name, node_name)
    }

    /// Applies parameters-file text on top of `self`; see [`Params::apply_yaml_file`].
    /// `self` is unchanged on error.
    ///
    /// # Errors
    /// As [`Params::from_yaml_str`], except that cross-parameter rules are not checked.
    pub fn apply_yaml_str(
        &mut self,
        text: &str,
        source_name: &str,
        node_name: &str,
    ) -> Result<(), ParamError> {
        let root = value::parse(text).map_err(|e| ParamError::Syntax {
            origin: source_name.to_owned(),
            line: e.line,
            column: e.column,
            message: e.message,
        })?;
        let mut blocks = Vec::new();
        match &root {
            Value::Null => {}
            Value::Map(entries) => collect_blocks(entries, &[], source_name, &mut blocks)?,
            other => {
                return Err(ParamError::Structure {
                    origin: source_name.to_owned(),
                    key: "(document)".into(),
                    reason: format!(
                        "a parameters file must be a map of node names, found {}",
                        other.describe()
                    ),
                });
            }
        }
        let fqn = node_fqn(node_name);
        let name_segments: Vec<&str> = fqn.split('/').filter(|s| !s.is_empty()).collect();
        let matching: Vec<&Block<'_>> = blocks
            .iter()
            .filter(|b| b.is_wildcard())
            .chain(blocks.iter().filter(|b| !b.is_wildcard()))
            .filter(|b| glob_match(&b.segments, &name_segments))
            .collect();
        if matching.is_empty() {
            return Err(ParamError::NoNodeBlock {
                origin: source_name.to_owned(),
                node: fqn,
                found: blocks.iter().map(Block::name).collect(),
            });
        }
        let mut params = self.clone();
        for block in matching {
            params.apply_block(block.entries, source_name)?;
        }
        *self = params;
        Ok(())
    }

    fn apply_block(&mut self, entries: &[Entry], origin: &str) -> Result<(), ParamError> {
        let mut flat = Vec::new();
        flatten(entries, "", origin, &mut flat);
        // Resolve every key first so that a conflict is reported whatever the order.
        let mut seen: HashMap<&'static str, (&str, &str)> = HashMap::new();
        let mut resolved = Vec::with_capacity(flat.len());
        for f in &flat {
            let (spec, alt) = resolve(&f.key, &f.origin)?;
            if let Some((other, other_origin)) = seen.insert(spec.key, (&f.key, &f.origin)) {
                return Err(ParamError::Conflict {
                    origin: f.origin.clone(),
                    key: f.key.clone(),
                    other: other.to_owned(),
                    other_origin: other_origin.to_owned(),
                });
            }
            resolved.push((spec, alt, f));
        }
        for (spec, alt, f) in resolved {
            set_value(self, spec, alt, &f.key, f.value, &f.origin)?;
        }
        Ok(())
    }

    /// Applies one override like ROS `-p key:=value`: `value` is YAML scalar text
    /// (`2.0`, `3`, `true`, `ned`, `"x"`), `key` a parameter key (SI or a documented
    /// suffix form); `source` names the override in errors (e.g. `"-p"` or
    /// `"command line"`). Checks the type and the value's own range; cross-parameter
    /// rules (e.g. `tau_w_min < tau_w_max`) are checked by [`Params::validate`], to be
    /// called after the last override.
    ///
    /// # Errors
    /// [`ParamError::UnknownKey`], [`ParamError::Syntax`], [`ParamError::WrongType`]
    /// or [`ParamError::InvalidValue`], each naming `source` and the key.
    pub fn apply_override(
        &mut self,
        key: &str,
        value: &str,
        source: &str,
    ) -> Result<(), ParamError> {
        let (spec, alt) = resolve(key, source)?;
        let parsed = value::parse(value).map_err(|e| ParamError::Syntax {
            origin: format!("{source}: parameter '{key}'"),
            line: e.line,
            column: e.column,
            message: e.message,
        })?;
        let mut next = self.clone();
        set_value(&mut next, spec, alt, key, &parsed, source)?;
        *self = next;
        Ok(())
    }

    /// Checks every parameter on its own and against the others.
    ///
    /// # Errors
    /// [`ParamError::InvalidValue`] naming the first offending key (empty `origin`).
    pub fn validate(&self) -> Result<(), ParamError> {
        self.estimator.validate()?;
        self.io.validate()
    }

    /// A complete ROS 2 parameters file (`/**` block, every key, SI units, unit as a
    /// comment) that [`Params::from_yaml_str`] loads back to an equal struct.
    pub fn to_ros_yaml(&self) -> String {
        let mut out = String::from(
            "# ins_health parameters (SI units), generated by ins-health.\n/**:\n  ros__parameters:\n",
        );
        for s in SPECS {
            let _ = writeln!(
                out,
                "    {}: {}  # {}",
                s.key,
                format_field(&(s.get)(self)),
                s.unit
            );
        }
        out
    }
}

/// The parameter table as Markdown (the README's, kept equal by a test).
pub fn parameter_markdown() -> String {
    let mut out =
        String::from("| key | unit | default | other unit | meaning |\n|---|---|---|---|---|\n");
    for p in parameter_table() {
        let alt = match (&p.alt_key, p.alt_unit) {
            (Some(k), Some(u)) => format!("`{k}` ({u})"),
            _ => String::new(),
        };
        let unit = if p.unit.is_empty() { "-" } else { p.unit };
        out.push_str(&format!(
            "| `{}` | {} | `{}` | {} | {} |\n",
            p.key,
            unit,
            p.default,
            alt,
            p.doc.replace('|', "\\|")
        ));
    }
    out
}
