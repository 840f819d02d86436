//! The parameters-file layer: ROS 2 `--params-file` YAML and `-p` overrides in, the
//! core's [`EstimatorParams`] and the adapters' [`IoParams`] out.
//!
//! Every parameter is declared once, in its group (`EstimatorParams` in the core,
//! [`IoParams`] here), with `declare_params!`; this layer reads, checks, documents and
//! writes them through the groups' `SPECS` tables: the README's parameter table
//! ([`parameter_markdown`]) and `config/ins_health.yaml` ([`Params::to_ros_yaml`]) are
//! generated from them, and tests keep the committed copies equal.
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
//! ignored, and so are unknown keys under a wildcard block (rclcpp's rules; an unknown
//! key under the node's own name is an error, see `load`).

use crate::estimation::params::{
    Alt, Check, Choice, FieldMut, FieldRef, Spec, choice_names, choice_param_type, declare_params,
    validate_fields,
};
pub use crate::estimation::params::{ErrorModel, EstimatorParams, Frame, InvalidParam};

mod load;
pub mod names;
mod table;
#[cfg(test)]
mod tests;
mod value;

pub use load::node_name_matches;
pub use table::{
    ParamInfo, RosParam, RosValue, parameter_markdown, parameter_table, ros_parameters,
};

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

impl VelocityMsgType {
    /// All variants, in documentation order.
    pub(crate) const ALL: [VelocityMsgType; 4] = [
        VelocityMsgType::TwistStamped,
        VelocityMsgType::TwistWithCovarianceStamped,
        VelocityMsgType::Vector3Stamped,
        VelocityMsgType::Odometry,
    ];

    /// The full ROS type name, e.g. `"geometry_msgs/msg/TwistStamped"`.
    pub(crate) fn ros_name(self) -> &'static str {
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
    pub(crate) fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| {
            let full = t.ros_name();
            text == full || text == full.replacen("/msg/", "/", 1)
        })
    }
}

impl Choice for VelocityMsgType {
    fn as_str(&self) -> &'static str {
        self.ros_name()
    }
    fn set_str(&mut self, text: &str) -> bool {
        Self::parse(text).map(|t| *self = t).is_some()
    }
    fn choices(&self) -> Vec<&'static str> {
        Self::ALL.iter().map(|t| t.ros_name()).collect()
    }
    fn quoted(&self) -> bool {
        true
    }
}
choice_param_type!(VelocityMsgType);

/// Which frame `nav_msgs/msg/Odometry`'s twist is expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum OdomTwistFrame {
    /// `child_frame_id`, the body, as `nav_msgs/msg/Odometry` defines it: the twist is
    /// rotated into the navigation frame by `pose.pose.orientation`.
    #[default]
    Child,
    /// The header's (navigation) frame: for publishers that put a navigation-frame
    /// velocity into the twist against the message's definition.
    Header,
}

choice_names!(OdomTwistFrame { Child => "child", Header => "header" });

/// QoS reliability of the node's input subscriptions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum InputReliability {
    /// Sensor data QoS: matches every publisher; a datagram lost on the way is lost.
    #[default]
    BestEffort,
    /// Lost datagrams are repaired; matches only reliable publishers (DDS's
    /// request-offered rule).
    Reliable,
}

choice_names!(InputReliability { BestEffort => "best_effort", Reliable => "reliable" });

use Check::Any;

declare_params! {
    /// Input/output parameters shared by `replay` and the live node.
    #[derive(Debug, Clone, PartialEq, serde::Serialize)]
    pub struct IoParams {
        section "topics, message types, frames, diagnostics";
        /// INS velocity topic.
        ins_topic: String = "ins/velocity".into();
        unit "topic", check Check::Name(names::check_topic);
        /// Aid velocity topic.
        aid_topic: String = "aid/velocity".into();
        unit "topic", check Check::Name(names::check_topic);
        /// Message type on the INS topic: geometry_msgs/msg/TwistStamped, geometry_msgs/msg/TwistWithCovarianceStamped, geometry_msgs/msg/Vector3Stamped or nav_msgs/msg/Odometry.
        ins_type: VelocityMsgType = VelocityMsgType::TwistStamped;
        unit "msg type", check Any;
        /// Message type on the aid topic (same choices as ins_type).
        aid_type: VelocityMsgType = VelocityMsgType::TwistStamped;
        unit "msg type", check Any;
        /// Frame of the INS velocity vectors: enu or ned.
        ins_frame: Frame = Frame::Enu;
        unit "enu|ned", check Any;
        /// Frame of the aid velocity vectors: enu or ned.
        aid_frame: Frame = Frame::Enu;
        unit "enu|ned", check Any;
        /// hardware_id written into every diagnostic status.
        hardware_id: String = "ins".into();
        unit "string", check Any;
        /// Period of /diagnostics in message time (also sent at every level change).
        diagnostics_period: f64 = 1.0;
        unit "s", check Check::Positive;
        /// ROS standard: take time from /clock.
        use_sim_time: bool = false;
        unit "bool", check Any;
        /// QoS reliability of every input subscription: best_effort (sensor data QoS, matches every publisher; a lost datagram is lost) or reliable (lost datagrams repaired; matches reliable publishers only).
        input_reliability: InputReliability = InputReliability::BestEffort;
        unit "best_effort|reliable", check Any;

        section "inputs of the coupled model (optional)";
        /// The INS's sensor_msgs/msg/Imu with orientation (attitude and specific force); empty: none (the attitude and specific force then come from the INS velocity).
        imu_topic: String = String::new();
        unit "topic", check Check::Name(names::check_optional_topic);
        /// World frame of the IMU orientation: enu (REP 103) or ned.
        imu_frame: Frame = Frame::Enu;
        unit "enu|ned", check Any;
        /// The INS's sensor_msgs/msg/NavSatFix (latitude, height); empty: none (site_latitude, site_height are used).
        position_topic: String = String::new();
        unit "topic", check Check::Name(names::check_optional_topic);

        // ROS conventions: the Odometry twist frame, the output frame_id.
        section "ROS conventions";
        /// Frame of nav_msgs/msg/Odometry's twist: child (the message's definition: child_frame_id, the body; rotated into the navigation frame by pose.pose.orientation) or header (a navigation-frame velocity, for publishers that put one there).
        odom_twist_frame: OdomTwistFrame = OdomTwistFrame::Child;
        unit "child|header", check Any;
        /// frame_id of the ins_health/state header: the navigation frame the channels are in (east, north).
        frame_id: String = "enu".into();
        unit "string", check Any;

        section "unit ledger: evidence across flights per hardware_id (docs/ledger.md)";
        /// The unit ledger: a SQLite file (e.g. ~/.local/state/ins-health/ledger.sqlite) or a fleet's PostgreSQL database (postgresql://user@host:port/db); empty: off. The unit's earlier flights are the prior, this flight is written to it.
        ledger_path: String = String::new();
        unit "path", check Any;
        /// Half-life of the ledger's flights in flight hours (older flights count 0.5^(h / half-life)); 0: every flight counts fully.
        ledger_half_life: f64 = 0.0;
        unit "h", check Check::NonNegative;
        /// Period of the node's ledger writes in message time (a power cut loses at most this); also written at shutdown.
        ledger_period: f64 = 600.0;
        unit "s", check Check::Positive;

        section "dashboards: Foxglove live view, Prometheus metrics";
        /// TCP port of the Foxglove WebSocket live view (the node's inputs, ins_health/state and /diagnostics as ros2msg/CDR); 0: off.
        foxglove_port: usize = 0;
        unit "port", check Check::Count { min: 0, max: 65535 };
        /// Address the Foxglove live view listens on (127.0.0.1: this machine only; 0.0.0.0: every interface).
        foxglove_address: String = "127.0.0.1".into();
        unit "IP address", check Check::Name(names::check_ip_address);
        /// TCP port of the Prometheus endpoint GET /metrics (text format 0.0.4, OpenMetrics when asked; docs/metrics.md); 0: off.
        metrics_port: usize = 0;
        unit "port", check Check::Count { min: 0, max: 65535 };
        /// Address the metrics endpoint listens on (127.0.0.1: this machine only; 0.0.0.0: every interface).
        metrics_address: String = "127.0.0.1".into();
        unit "IP address", check Check::Name(names::check_ip_address);
    }
}

impl IoParams {
    /// Checks the topics (valid ROS names) and the diagnostics period.
    ///
    /// # Errors
    /// [`InvalidParam`] naming the offending key.
    pub fn validate(&self) -> Result<(), InvalidParam> {
        validate_fields(self, Self::SPECS)
    }
}

/// All parameters of `ins-health`.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Params {
    /// Model and algorithm.
    pub estimator: EstimatorParams,
    /// Topics, types, frames.
    pub io: IoParams,
}

/// One parameter of either group: the registry the loader and the generated tables
/// walk, estimator parameters first, in file order.
#[derive(Debug, Clone, Copy)]
enum AnySpec {
    Estimator(&'static Spec<EstimatorParams>),
    Io(&'static Spec<IoParams>),
}

macro_rules! any_spec_field {
    ($($name:ident: $ty:ty),+) => {$(
        fn $name(self) -> $ty {
            match self {
                AnySpec::Estimator(s) => s.$name,
                AnySpec::Io(s) => s.$name,
            }
        }
    )+};
}

impl AnySpec {
    fn all() -> impl Iterator<Item = AnySpec> {
        EstimatorParams::SPECS
            .iter()
            .map(AnySpec::Estimator)
            .chain(IoParams::SPECS.iter().map(AnySpec::Io))
    }

    any_spec_field!(
        key: &'static str,
        unit: &'static str,
        doc: &'static str,
        check: Check,
        alt: Option<Alt>,
        file_in_alt: bool,
        section: Option<&'static str>
    );

    fn get(self, p: &Params) -> FieldRef<'_> {
        match self {
            AnySpec::Estimator(s) => (s.get)(&p.estimator),
            AnySpec::Io(s) => (s.get)(&p.io),
        }
    }

    fn set(self, p: &mut Params) -> FieldMut<'_> {
        match self {
            AnySpec::Estimator(s) => (s.set)(&mut p.estimator),
            AnySpec::Io(s) => (s.set)(&mut p.io),
        }
    }
}

/// The closest known key (SI or suffix form) within edit distance 3; for a dotted key
/// (a flattened nested map) whose last part is a known key, that key.
fn suggest(key: &str) -> Option<String> {
    let last = key.rsplit('.').next().unwrap_or(key);
    AnySpec::all()
        .flat_map(|s| {
            std::iter::once(s.key().to_owned())
                .chain(s.alt().map(|a| format!("{}{}", s.key(), a.suffix)))
        })
        .map(|c| {
            let d = if c == last {
                0
            } else {
                strsim::levenshtein(key, &c)
            };
            (d, c)
        })
        .filter(|(d, _)| *d <= 3)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// Finds the spec of a key; the `Alt` is `Some` when the key is the suffix form.
fn lookup(key: &str) -> Option<(AnySpec, Option<Alt>)> {
    AnySpec::all().find_map(|s| {
        if s.key() == key {
            Some((s, None))
        } else {
            s.alt()
                .filter(|a| key.strip_suffix(a.suffix) == Some(s.key()))
                .map(|a| (s, Some(a)))
        }
    })
}

/// `"a"`, `"a" or "b"`, `"a", "b" or "c"`.
fn one_of(choices: &[&str]) -> String {
    let quoted: Vec<String> = choices.iter().map(|c| format!("{c:?}")).collect();
    match quoted.split_last() {
        None => String::new(),
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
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
    /// The file holds no `ros__parameters` block that applies to the node (logged as a
    /// warning: rclcpp goes on without the file's parameters, and so does this loader).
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

impl From<InvalidParam> for ParamError {
    fn from(e: InvalidParam) -> Self {
        ParamError::InvalidValue {
            origin: String::new(),
            key: e.key,
            reason: e.reason,
        }
    }
}

impl ParamError {
    #[cfg(test)]
    /// The parameter key the error is about, when there is one.
    pub(crate) fn key(&self) -> Option<&str> {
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
