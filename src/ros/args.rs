//! ROS 2 command-line arguments: the part of argv after `--ros-args`.
//!
//! Understands what `ros2 run` and `ros2 launch` pass to a node:
//! - `-p [node:]name:=value` / `--param ...`: a parameter override (YAML scalar text); with
//!   a node prefix only for a node whose fully qualified name it matches (as a
//!   parameters file's node name: `ins_health` is `/ins_health`, wildcards allowed);
//! - `--params-file FILE`: a ROS 2 parameters file. Files and `-p` are applied in
//!   command-line order, a later one overriding an earlier one, as rcl does (it parses
//!   both into one set of overrides as it meets them);
//! - `-r [node:]from:=to` / `--remap ...`: a topic remap rule; `__ns:=/x`, `__node:=name`
//!   (and `__name:=name`) rename the node. A rule with a node prefix applies only to the
//!   node of that (original) name: `other:__ns:=/x` leaves this node alone;
//! - `--log-level [logger:=]LEVEL`: kept and mapped to a `tracing` filter; `unset` gives
//!   a logger back to its parent's level, and the default level back to `info` (rcutils'
//!   default);
//! - `--enclave`, `-e`, `--log-file-name` (one value) and the `--enable-*`/`--disable-*`
//!   logging switches: accepted and ignored.
//!
//! A `--ros-args` section ends at `--` or at the end of argv; several sections may be
//! given. Anything outside them is left to the program's own parser ([`split_ros_args`]).

use std::path::PathBuf;

/// Errors in ROS arguments.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub(crate) enum RosArgsError {
    /// A flag that needs a value was last.
    #[error("ROS argument {flag} needs a value")]
    MissingValue {
        /// The flag.
        flag: String,
    },
    /// `-p` or `-r` without `:=`.
    #[error("ROS argument {flag} '{value}' must have the form name:=value")]
    NoAssignment {
        /// The flag.
        flag: String,
        /// Its value.
        value: String,
    },
    /// An unknown argument inside a `--ros-args` section.
    #[error("unknown ROS argument '{arg}'")]
    Unknown {
        /// The argument.
        arg: String,
    },
    /// A name that is not a valid ROS name.
    #[error("invalid ROS name '{name}': {reason}")]
    BadName {
        /// The name.
        name: String,
        /// Why.
        reason: String,
    },
    /// An unknown `--log-level` level.
    #[error("unknown log level '{level}' (expected debug, info, warn, error, fatal or unset)")]
    BadLogLevel {
        /// The level text.
        level: String,
    },
}

/// A remap rule `[node:]from:=to`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Remap {
    /// Only for this node, when given.
    pub node: Option<String>,
    /// Name to match (as written).
    pub from: String,
    /// Replacement (as written).
    pub to: String,
}

/// A `--log-level` setting.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct LogLevel {
    /// Logger name (`None`: the default level).
    pub logger: Option<String>,
    /// `tracing` level name: `debug`, `info`, `warn` or `error`; `None` for `unset`.
    pub level: Option<&'static str>,
}

/// One source of parameters, in command-line order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum ParamSource {
    /// `--params-file FILE`.
    File(PathBuf),
    /// `-p [node:]name:=value`.
    Override {
        /// The node-name prefix, when given (`None`: every node).
        node: Option<String>,
        /// Parameter name.
        name: String,
        /// Value as YAML scalar text.
        value: String,
    },
}

/// Parsed ROS arguments.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(crate) struct RosArgs {
    /// `--params-file`s and `-p` overrides, in command-line order.
    pub params: Vec<ParamSource>,
    /// Remap rules, in order (the first match wins).
    pub remaps: Vec<Remap>,
    /// `__ns:=` (the last one given).
    pub namespace: Option<String>,
    /// `__node:=` / `__name:=` (the last one given).
    pub node_name: Option<String>,
    /// `--log-level` settings, in order.
    pub log_levels: Vec<LogLevel>,
}

/// Splits argv into the program's own arguments and the ROS arguments (the contents of
/// every `--ros-args ... [--]` section, without the markers).
#[must_use]
pub fn split_ros_args<I, S>(argv: I) -> (Vec<String>, Vec<String>)
where
    I: IntoIterator<Item = S>,
    S: Into<String>,
{
    let mut own = Vec::new();
    let mut ros = Vec::new();
    let mut inside = false;
    for a in argv {
        let a: String = a.into();
        if a == "--ros-args" {
            inside = true;
        } else if inside && a == "--" {
            inside = false;
        } else if inside {
            ros.push(a);
        } else {
            own.push(a);
        }
    }
    (own, ros)
}

fn assignment(flag: &str, value: &str) -> Result<(String, String), RosArgsError> {
    value
        .split_once(":=")
        .map(|(a, b)| (a.to_owned(), b.to_owned()))
        .ok_or_else(|| RosArgsError::NoAssignment {
            flag: flag.to_owned(),
            value: value.to_owned(),
        })
}

fn log_level(text: &str) -> Result<Option<&'static str>, RosArgsError> {
    Ok(match text.to_ascii_lowercase().as_str() {
        "debug" => Some("debug"),
        "info" => Some("info"),
        "warn" | "warning" => Some("warn"),
        "error" | "fatal" => Some("error"),
        "unset" => None,
        _ => {
            return Err(RosArgsError::BadLogLevel {
                level: text.to_owned(),
            });
        }
    })
}

impl RosArgs {
    /// Parses the ROS arguments (without the `--ros-args` / `--` markers; see
    /// [`split_ros_args`]) of the node whose name in the code is `node_name` (the name
    /// node-prefixed `__ns`/`__node` rules are matched against, as rcl does).
    ///
    /// # Errors
    /// [`RosArgsError`] for a missing value, a `-p`/`-r` without `:=`, an unknown
    /// argument, an invalid `__ns`/`__node` or an unknown log level.
    pub(crate) fn parse<S: AsRef<str>>(
        args: &[S],
        node_name: &str,
    ) -> Result<RosArgs, RosArgsError> {
        let mut out = RosArgs::default();
        let mut it = args.iter().map(AsRef::as_ref);
        while let Some(flag) = it.next() {
            let mut value = || {
                it.next().ok_or_else(|| RosArgsError::MissingValue {
                    flag: flag.to_owned(),
                })
            };
            match flag {
                "-p" | "--param" => {
                    let (k, v) = assignment(flag, value()?)?;
                    // Parameter names hold dots, never ':': a ':' ends a node prefix.
                    let (node, name) = match k.split_once(':') {
                        Some((n, p)) => (Some(n.to_owned()), p.to_owned()),
                        None => (None, k),
                    };
                    out.params.push(ParamSource::Override {
                        node,
                        name,
                        value: v,
                    });
                }
                "--params-file" => out.params.push(ParamSource::File(PathBuf::from(value()?))),
                "-r" | "--remap" => {
                    let text = value()?;
                    let (lhs, to) = assignment(flag, text)?;
                    let (node, from) = match lhs.split_once(':') {
                        Some((n, f)) => (Some(n.to_owned()), f.to_owned()),
                        None => (None, lhs),
                    };
                    let for_us = node.as_deref().is_none_or(|n| n == node_name);
                    match from.as_str() {
                        "__ns" | "__node" | "__name" if !for_us => {}
                        "__ns" => {
                            out.namespace = Some(normalize_namespace(&to)?);
                        }
                        "__node" | "__name" => {
                            validate_base_name(&to)?;
                            out.node_name = Some(to);
                        }
                        _ => out.remaps.push(Remap { node, from, to }),
                    }
                }
                "--log-level" => {
                    let text = value()?;
                    let setting = match text.split_once(":=") {
                        Some((logger, level)) => LogLevel {
                            logger: Some(logger.to_owned()).filter(|l| !l.is_empty()),
                            level: log_level(level)?,
                        },
                        None => LogLevel {
                            logger: None,
                            level: log_level(text)?,
                        },
                    };
                    out.log_levels.push(setting);
                }
                "-e" | "--enclave" | "--log-file-name" | "--log-config-file" => {
                    value()?;
                }
                "--enable-rosout-logs"
                | "--disable-rosout-logs"
                | "--enable-stdout-logs"
                | "--disable-stdout-logs"
                | "--enable-external-lib-logs"
                | "--disable-external-lib-logs" => {}
                other => {
                    return Err(RosArgsError::Unknown {
                        arg: other.to_owned(),
                    });
                }
            }
        }
        Ok(out)
    }

    /// The node's base name: `__node:=` or `default`.
    #[must_use]
    pub(crate) fn node_name<'a>(&'a self, default: &'a str) -> &'a str {
        self.node_name.as_deref().unwrap_or(default)
    }

    /// The node's namespace: `__ns:=` or `/`.
    #[must_use]
    pub(crate) fn namespace(&self) -> &str {
        self.namespace.as_deref().unwrap_or("/")
    }

    /// Fully qualified node name, e.g. `/x/ins_health`.
    #[must_use]
    pub(crate) fn node_fqn(&self, default_name: &str) -> String {
        join(self.namespace(), self.node_name(default_name))
    }

    /// A `tracing` filter directive equivalent to the `--log-level` settings
    /// (`None` without any), e.g. `info,ins_health=debug`. Later settings of one logger
    /// replace earlier ones; `unset` removes a logger's setting and sets the default
    /// level back to `info`.
    #[must_use]
    pub(crate) fn log_filter(&self) -> Option<String> {
        if self.log_levels.is_empty() {
            return None;
        }
        let mut default = "info";
        let mut loggers: Vec<(String, &'static str)> = Vec::new();
        for l in &self.log_levels {
            match &l.logger {
                None => default = l.level.unwrap_or("info"),
                Some(name) => {
                    // ROS logger names use dots; the node's own logger is its name.
                    let target = name.replace('.', "::");
                    loggers.retain(|(t, _)| *t != target);
                    if let Some(level) = l.level {
                        loggers.push((target, level));
                    }
                }
            }
        }
        let parts: Vec<String> = std::iter::once(default.to_owned())
            .chain(loggers.iter().map(|(t, l)| format!("{t}={l}")))
            .collect();
        Some(parts.join(","))
    }

    /// The `-p` overrides and parameters files that apply to the node `fqn`, in
    /// command-line order (a node-prefixed `-p` only when its prefix matches `fqn`).
    pub(crate) fn param_sources<'a>(
        &'a self,
        fqn: &'a str,
    ) -> impl Iterator<Item = &'a ParamSource> {
        self.params.iter().filter(move |p| match p {
            ParamSource::Override { node: Some(n), .. } => crate::params::node_name_matches(n, fqn),
            _ => true,
        })
    }

    /// Resolves a topic name as the node sees it: expands it against the namespace and
    /// node name (`~/x` is private), then applies the first matching remap rule (rules
    /// for another node are skipped). Returns an absolute name, e.g. `/x/ins/velocity`.
    ///
    /// # Errors
    /// [`RosArgsError::BadName`] if the name, or the matched rule's target, is invalid.
    pub(crate) fn resolve_topic(
        &self,
        default_node: &str,
        name: &str,
    ) -> Result<String, RosArgsError> {
        let ns = self.namespace();
        let node = self.node_name(default_node);
        let expanded = expand(ns, node, name)?;
        for rule in &self.remaps {
            if let Some(n) = &rule.node
                && n != node
                && n != default_node
            {
                continue;
            }
            // A rule that does not expand never matches (ROS ignores it as well).
            let Ok(from) = expand(ns, node, &rule.from) else {
                continue;
            };
            if from == expanded {
                return expand(ns, node, &rule.to);
            }
        }
        Ok(expanded)
    }
}

fn join(ns: &str, name: &str) -> String {
    if ns == "/" {
        format!("/{name}")
    } else {
        format!("{ns}/{name}")
    }
}

fn bad(name: &str, reason: &str) -> RosArgsError {
    RosArgsError::BadName {
        name: name.to_owned(),
        reason: reason.to_owned(),
    }
}

fn validate_token(whole: &str, token: &str) -> Result<(), RosArgsError> {
    let Some(first) = token.chars().next() else {
        return Err(bad(whole, "empty name token (repeated or trailing '/')"));
    };
    if first.is_ascii_digit() {
        return Err(bad(whole, "a token must not start with a digit"));
    }
    if let Some(c) = token
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
    {
        return Err(bad(whole, &format!("character '{c}' is not allowed")));
    }
    if token.contains("__") {
        return Err(bad(whole, "repeated underscores are not allowed"));
    }
    Ok(())
}

fn validate_base_name(name: &str) -> Result<(), RosArgsError> {
    if name.contains('/') {
        return Err(bad(name, "a node name must not contain '/'"));
    }
    validate_token(name, name)
}

/// `x` → `/x`; `/a/b/` → `/a/b`; checks each token.
fn normalize_namespace(ns: &str) -> Result<String, RosArgsError> {
    let trimmed = ns.trim_end_matches('/');
    if trimmed.is_empty() {
        return Ok("/".to_owned());
    }
    let body = trimmed.strip_prefix('/').unwrap_or(trimmed);
    for token in body.split('/') {
        validate_token(ns, token)?;
    }
    Ok(format!("/{body}"))
}

/// Expands a topic name to its fully qualified form.
fn expand(ns: &str, node: &str, name: &str) -> Result<String, RosArgsError> {
    let absolute = if name == "~" {
        join(ns, node)
    } else if let Some(rest) = name.strip_prefix("~/") {
        format!("{}/{rest}", join(ns, node))
    } else if name.starts_with('/') {
        name.to_owned()
    } else {
        join(ns, name)
    };
    if absolute.len() < 2 {
        return Err(bad(name, "empty name"));
    }
    if name.contains('{') || name.contains('}') {
        return Err(bad(name, "substitutions are not supported"));
    }
    for token in absolute[1..].split('/') {
        validate_token(name, token)?;
    }
    Ok(absolute)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> RosArgs {
        match RosArgs::parse(args, "ins_health") {
            Ok(a) => a,
            Err(e) => panic!("{e}"),
        }
    }

    #[test]
    fn splits_sections() {
        let (own, ros) = split_ros_args([
            "ins-health",
            "node",
            "--ros-args",
            "-p",
            "a:=1",
            "--",
            "--verbose",
            "--ros-args",
            "-r",
            "__ns:=/x",
        ]);
        assert_eq!(own, ["ins-health", "node", "--verbose"]);
        assert_eq!(ros, ["-p", "a:=1", "-r", "__ns:=/x"]);
    }

    #[test]
    fn parses_everything() {
        let a = parse(&[
            "--params-file",
            "f.yaml",
            "-p",
            "aid_timeout:=3.0",
            "--param",
            "ins_frame:=ned",
            "-r",
            "ins/velocity:=/imu/vel",
            "-r",
            "other:aid/velocity:=/gps/vel",
            "-r",
            "__ns:=/robot",
            "-r",
            "__node:=health",
            "--log-level",
            "debug",
            "--log-level",
            "rustdds:=warn",
            "--enclave",
            "/e",
            "--disable-rosout-logs",
        ]);
        let ov = |name: &str, value: &str| ParamSource::Override {
            node: None,
            name: name.into(),
            value: value.into(),
        };
        assert_eq!(
            a.params,
            [
                ParamSource::File(PathBuf::from("f.yaml")),
                ov("aid_timeout", "3.0"),
                ov("ins_frame", "ned"),
            ]
        );
        assert_eq!(a.remaps.len(), 2);
        assert_eq!(a.remaps[1].node.as_deref(), Some("other"));
        assert_eq!(a.namespace(), "/robot");
        assert_eq!(a.node_name("ins_health"), "health");
        assert_eq!(a.node_fqn("ins_health"), "/robot/health");
        assert_eq!(a.log_filter().as_deref(), Some("debug,rustdds=warn"));
    }

    #[test]
    fn errors() {
        assert_eq!(
            RosArgs::parse(&["-p"], "ins_health"),
            Err(RosArgsError::MissingValue { flag: "-p".into() })
        );
        assert!(matches!(
            RosArgs::parse(&["-p", "a=1"], "ins_health"),
            Err(RosArgsError::NoAssignment { .. })
        ));
        assert!(matches!(
            RosArgs::parse(&["--bogus"], "ins_health"),
            Err(RosArgsError::Unknown { .. })
        ));
        assert!(matches!(
            RosArgs::parse(&["-r", "__node:=a/b"], "ins_health"),
            Err(RosArgsError::BadName { .. })
        ));
        assert!(matches!(
            RosArgs::parse(&["-r", "__ns:=/a//b"], "ins_health"),
            Err(RosArgsError::BadName { .. })
        ));
        assert!(matches!(
            RosArgs::parse(&["--log-level", "loud"], "ins_health"),
            Err(RosArgsError::BadLogLevel { .. })
        ));
    }

    #[test]
    fn namespace_forms() {
        assert_eq!(parse(&["-r", "__ns:=x"]).namespace(), "/x");
        assert_eq!(parse(&["-r", "__ns:=/a/b/"]).namespace(), "/a/b");
        assert_eq!(parse(&["-r", "__ns:=/"]).namespace(), "/");
        assert_eq!(parse(&[]).namespace(), "/");
    }

    #[test]
    fn resolves_and_remaps() -> Result<(), RosArgsError> {
        let a = parse(&[]);
        assert_eq!(
            a.resolve_topic("ins_health", "ins/velocity")?,
            "/ins/velocity"
        );
        assert_eq!(
            a.resolve_topic("ins_health", "/diagnostics")?,
            "/diagnostics"
        );
        assert_eq!(
            a.resolve_topic("ins_health", "~/state")?,
            "/ins_health/state"
        );

        let a = parse(&[
            "-r",
            "__ns:=/r",
            "-r",
            "ins/velocity:=/imu/velocity",
            "-r",
            "/r/aid/velocity:=gps/velocity",
            "-r",
            "someone_else:ins_health/state:=/nope",
        ]);
        assert_eq!(
            a.resolve_topic("ins_health", "ins/velocity")?,
            "/imu/velocity"
        );
        assert_eq!(
            a.resolve_topic("ins_health", "aid/velocity")?,
            "/r/gps/velocity"
        );
        assert_eq!(
            a.resolve_topic("ins_health", "ins_health/state")?,
            "/r/ins_health/state"
        );
        assert_eq!(
            a.resolve_topic("ins_health", "/diagnostics")?,
            "/diagnostics"
        );

        let a = parse(&["-r", "ins_health:ins_health/state:=health"]);
        assert_eq!(
            a.resolve_topic("ins_health", "ins_health/state")?,
            "/health"
        );

        assert!(a.resolve_topic("ins_health", "a//b").is_err());
        assert!(a.resolve_topic("ins_health", "1abc").is_err());
        assert!(a.resolve_topic("ins_health", "a-b").is_err());
        Ok(())
    }

    /// `-p node:name:=value` is a parameter `name` for the node `node` only.
    #[test]
    fn node_prefixed_parameter() {
        let a = parse(&[
            "-p",
            "ins_health:aid_timeout:=3.0",
            "-p",
            "other:aid_timeout:=9.0",
            "-p",
            "/robot/ins_health:hardware_id:=imu",
        ]);
        let names = |fqn: &str| -> Vec<(String, String)> {
            a.param_sources(fqn)
                .filter_map(|p| match p {
                    ParamSource::Override { name, value, .. } => {
                        Some((name.clone(), value.clone()))
                    }
                    ParamSource::File(_) => None,
                })
                .collect()
        };
        assert_eq!(names("/ins_health"), [("aid_timeout".into(), "3.0".into())]);
        assert_eq!(
            names("/robot/ins_health"),
            [("hardware_id".into(), "imu".into())]
        );
        assert!(names("/x/other").is_empty());
    }

    /// Files and overrides keep their command-line order.
    #[test]
    fn params_in_command_line_order() {
        let a = parse(&["-p", "a:=1", "--params-file", "f.yaml", "-p", "b:=2"]);
        let kinds: Vec<&str> = a
            .param_sources("/ins_health")
            .map(|p| match p {
                ParamSource::File(_) => "file",
                ParamSource::Override { .. } => "p",
            })
            .collect();
        assert_eq!(kinds, ["p", "file", "p"]);
    }

    /// `unset` is not `trace`: the default back to info, a logger back to the default.
    #[test]
    fn log_level_unset() {
        assert_eq!(
            parse(&["--log-level", "unset"]).log_filter().as_deref(),
            Some("info")
        );
        assert_eq!(
            parse(&["--log-level", "debug", "--log-level", "unset"])
                .log_filter()
                .as_deref(),
            Some("info")
        );
        assert_eq!(
            parse(&[
                "--log-level",
                "warn",
                "--log-level",
                "ins_health:=debug",
                "--log-level",
                "rustdds:=error",
                "--log-level",
                "ins_health:=unset",
            ])
            .log_filter()
            .as_deref(),
            Some("warn,rustdds=error")
        );
    }

    /// `other:__ns:=/x` and `other:__node:=y` are for the node `other`, not this one.
    #[test]
    fn node_prefixed_name_remaps() {
        let a = parse(&["-r", "other:__ns:=/x", "-r", "other:__node:=y"]);
        assert_eq!(a.node_fqn("ins_health"), "/ins_health");
        let a = parse(&["-r", "ins_health:__ns:=/x", "-r", "ins_health:__node:=y"]);
        assert_eq!(a.node_fqn("ins_health"), "/x/y");
    }
}
