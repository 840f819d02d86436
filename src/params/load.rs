//! Reading parameters files and overrides: the node-name blocks of a ROS 2 parameters
//! file (wildcards first, then the node's own), nested keys flattened as rcl does,
//! every key resolved against the declarations, typed, range-checked and converted to
//! SI, with the file, line and column in every error.
//!
//! rclcpp's rules for shared files: blocks of other nodes are ignored, and so is a file
//! with no block for this node (a warning); a key that the node does not declare is
//! ignored (a warning, with the nearest key) under a wildcard block (`/**`, `/*`,
//! `/ns/*`), because such blocks serve every node of a launch. Under a block that names
//! this node (`ins_health:`, `/ns/ins_health:`, `/**/ins_health:`) an unknown key is an
//! error with a suggestion: there it can only be a typo. `qos_overrides.*` (rclcpp's
//! QoS overriding parameters, which this node does not offer) are ignored everywhere.

use std::collections::HashMap;
use std::path::Path;

use super::value::{self, Entry, Value};
use super::{
    AnySpec, ErrorModel, EstimatorParams, IoParams, ParamError, Params, lookup, one_of, suggest,
};
use crate::estimation::params::{Alt, Check, FieldMut, FieldRef, check_value};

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

    /// Whether the block names the node itself (its last segment is a name, not `*` or
    /// `**`): unknown keys there are errors.
    fn names_the_node(&self) -> bool {
        self.segments.last().is_some_and(|s| !s.contains('*'))
    }
}

/// Prefix of rclcpp's QoS overriding parameters.
const QOS_OVERRIDES: &str = "qos_overrides.";

/// Whether a node-name pattern as a parameters file or a node-prefixed `-p` writes it
/// (`ins_health`, `/ns/ins_health`, `/**`, `/**/ins_health`) matches the fully qualified
/// node name `fqn`; a name without a leading `/` is taken from the root, as rclcpp does.
#[must_use]
pub fn node_name_matches(pattern: &str, fqn: &str) -> bool {
    let pattern: Vec<String> = node_fqn(pattern)
        .split('/')
        .filter(|s| !s.is_empty())
        .map(str::to_owned)
        .collect();
    let name: Vec<&str> = fqn.split('/').filter(|s| !s.is_empty()).collect();
    glob_match(&pattern, &name)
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
    // The range rules are in SI: a value given in another unit is checked against the
    // range expressed in that unit (so that `site_latitude_deg: 55` is 55 deg, not 55 rad).
    let check = match (spec.check(), alt) {
        (Check::Range { min, max }, Some(a)) => Check::Range {
            min: min / a.factor,
            max: max / a.factor,
        },
        (c, _) => c,
    };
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
        FieldMut::OptF64(slot) => {
            let raw = match value {
                Value::Float(f) => *f,
                #[allow(clippy::cast_precision_loss)]
                Value::Int(i) => *i as f64,
                // An empty value leaves the parameter unset, as a file may say.
                Value::Null => {
                    *slot = None;
                    return Ok(());
                }
                _ => return Err(wrong(format!("a number ({unit}) or nothing (unset)"))),
            };
            check_value(check, &FieldRef::OptF64(&Some(raw)), unit).map_err(bad)?;
            *slot = Some(alt.map_or(raw, |a| raw * a.factor));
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
    /// - [`ParamError::UnknownKey`], [`ParamError::WrongType`],
    ///   [`ParamError::InvalidValue`], [`ParamError::Conflict`]: a bad parameter
    ///   (an unknown key only under a block naming the node).
    ///
    /// A file with no block for this node applies nothing: a warning, not an error.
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
            // rclcpp applies nothing from such a file and goes on; say so.
            tracing::warn!(
                "{}",
                ParamError::NoNodeBlock {
                    origin: source_name.to_owned(),
                    node: fqn,
                    found: blocks.iter().map(Block::name).collect(),
                }
            );
            return Ok(());
        }
        let mut params = self.clone();
        for block in matching {
            params.apply_block(block.entries, source_name, block.names_the_node())?;
        }
        *self = params;
        Ok(())
    }

    /// Applies one block; `strict` (a block naming the node) makes an unknown key an
    /// error, else it is ignored with a warning.
    fn apply_block(
        &mut self,
        entries: &[Entry],
        origin: &str,
        strict: bool,
    ) -> Result<(), ParamError> {
        let mut flat = Vec::new();
        flatten(entries, "", origin, &mut flat);
        // Resolve every key first so that a conflict is reported whatever the order.
        let mut seen: HashMap<&'static str, (&str, &str)> = HashMap::new();
        let mut resolved = Vec::with_capacity(flat.len());
        for f in &flat {
            if f.key.starts_with(QOS_OVERRIDES) {
                tracing::debug!(
                    "{}: '{}' ignored (QoS overrides are not offered)",
                    f.origin,
                    f.key
                );
                continue;
            }
            let (spec, alt) = match resolve(&f.key, &f.origin) {
                Ok(r) => r,
                Err(e) if !strict => {
                    tracing::warn!("{e}; ignored: the block is for every node");
                    continue;
                }
                Err(e) => return Err(e),
            };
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

    /// The seed paper's experiment ([`EstimatorParams::paper`]) with the default
    /// topics.
    pub fn paper() -> Self {
        Self {
            estimator: EstimatorParams::paper(),
            io: IoParams::default(),
        }
    }

    /// Checks that the coupled model can know the unit's latitude: from the INS's
    /// position (`position_topic`) or from `site_latitude`. The node, `replay` and
    /// `ledger import` call it before they start: a latitude left at a default would
    /// put the Earth rate's couplings wrong by the whole rate, which the bank then
    /// explains as a gyro drift (a false mismatch after an hour at 55 deg N).
    ///
    /// # Errors
    /// [`ParamError::InvalidValue`] on `site_latitude`, naming both parameters.
    pub fn require_latitude(&self) -> Result<(), ParamError> {
        let coupled = self.estimator.error_model == ErrorModel::Coupled;
        if coupled && self.io.position_topic.is_empty() && self.estimator.site_latitude.is_none() {
            return Err(ParamError::InvalidValue {
                origin: String::new(),
                key: "site_latitude".into(),
                reason: "the coupled error model needs the unit's latitude and none is given: \
                         set position_topic to the INS's sensor_msgs/msg/NavSatFix topic, or \
                         site_latitude_deg (site_latitude, rad) for a unit at a fixed site"
                    .into(),
            });
        }
        Ok(())
    }
}
