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
//! ignored.

use std::collections::HashMap;
use std::path::Path;

use crate::estimation::params::{
    Alt, Check, Choice, FieldMut, FieldRef, Spec, check_value, choice_param_type, declare_params,
    validate_fields,
};
pub use crate::estimation::params::{EstimatorParams, Frame, InvalidParam};

pub mod names;
mod table;
#[cfg(test)]
mod tests;
mod value;

pub use table::{ParamInfo, parameter_markdown, parameter_table};
use value::{Entry, Value};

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

fn resolve(key: &str, origin: &str) -> Result<(AnySpec, Option<Alt>), ParamError> {
    lookup(key).ok_or_else(|| unknown_key(key, origin))
}

/// Stores one value (converted to SI) after checking its type and its own range.
fn set_value(
    p: &mut Params,
    spec: AnySpec,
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
    let unit = alt.map_or(spec.unit(), |a| a.unit);
    let check = spec.check();
    match spec.set(p) {
        FieldMut::F64(slot) => {
            let raw = match value {
                Value::Float(f) => *f,
                // ROS files often say `2` for a double; accept it.
                #[allow(clippy::cast_precision_loss)]
                Value::Int(i) => *i as f64,
                _ => return Err(wrong(format!("a number ({unit})"))),
            };
            check_value(check, &FieldRef::F64(&raw), unit).map_err(bad)?;
            *slot = alt.map_or(raw, |a| raw * a.factor);
        }
        FieldMut::Usize(slot) => {
            let Value::Int(i) = value else {
                return Err(wrong("an integer".into()));
            };
            let n = usize::try_from(*i).map_err(|_| {
                bad(match check {
                    Check::Count { min, max } => {
                        format!("must be an integer in {min}..={max}, got {i}")
                    }
                    _ => format!("must be a non-negative integer, got {i}"),
                })
            })?;
            check_value(check, &FieldRef::Usize(&n), unit).map_err(bad)?;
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
            check_value(check, &FieldRef::Str(s), unit).map_err(bad)?;
            slot.clone_from(s);
        }
        FieldMut::Choice(slot) => {
            let choices = one_of(&slot.choices());
            let Value::Str(s) = value else {
                return Err(wrong(format!("a string ({choices})")));
            };
            if !slot.set_str(s) {
                return Err(bad(format!("must be {choices}, got {s:?}")));
            }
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
    pub(crate) fn apply_yaml_file(
        &mut self,
        path: &Path,
        node_name: &str,
    ) -> Result<(), ParamError> {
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
    pub(crate) fn apply_yaml_str(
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
            if let Some((other, other_origin)) = seen.insert(spec.key(), (&f.key, &f.origin)) {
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
    pub(crate) fn apply_override(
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
        Ok(self.io.validate()?)
    }
}
