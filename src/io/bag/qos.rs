//! QoS profiles as rosbag2 records them (`offered_qos_profiles`).

use std::fmt::Write as _;

/// History policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum History {
    /// RMW default.
    SystemDefault,
    /// Keep the last `depth` samples.
    #[default]
    KeepLast,
    /// Keep all samples.
    KeepAll,
    /// Unknown.
    Unknown,
}

/// Reliability policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Reliability {
    /// RMW default.
    SystemDefault,
    /// Reliable.
    #[default]
    Reliable,
    /// Best effort.
    BestEffort,
    /// Unknown.
    Unknown,
    /// Best available.
    BestAvailable,
}

/// Durability policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Durability {
    /// RMW default.
    SystemDefault,
    /// Late joiners get the last samples.
    TransientLocal,
    /// No history for late joiners.
    #[default]
    Volatile,
    /// Unknown.
    Unknown,
    /// Best available.
    BestAvailable,
}

/// Liveliness policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Liveliness {
    /// RMW default.
    SystemDefault,
    /// Automatic.
    #[default]
    Automatic,
    /// Manual by topic.
    ManualByTopic,
    /// Unknown.
    Unknown,
    /// Best available.
    BestAvailable,
}

/// A QoS duration (`rmw_time_t`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QosTime {
    /// Seconds.
    pub sec: u64,
    /// Nanoseconds.
    pub nsec: u64,
}

impl QosTime {
    /// `RMW_DURATION_INFINITE` as rosbag2 (Iron and later) writes it.
    pub const INFINITE: Self = Self {
        sec: 9_223_372_036,
        nsec: 854_775_807,
    };
}

/// An offered QoS profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// History.
    pub history: History,
    /// Depth (for keep-last).
    pub depth: u32,
    /// Reliability.
    pub reliability: Reliability,
    /// Durability.
    pub durability: Durability,
    /// Deadline.
    pub deadline: QosTime,
    /// Lifespan.
    pub lifespan: QosTime,
    /// Liveliness.
    pub liveliness: Liveliness,
    /// Liveliness lease duration.
    pub liveliness_lease_duration: QosTime,
    /// Avoid ROS namespace conventions.
    pub avoid_ros_namespace_conventions: bool,
}

impl Default for Qos {
    /// The rclcpp default publisher profile: keep last 10, reliable, volatile, infinite
    /// durations, automatic liveliness.
    fn default() -> Self {
        Self {
            history: History::KeepLast,
            depth: 10,
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            deadline: QosTime::INFINITE,
            lifespan: QosTime::INFINITE,
            liveliness: Liveliness::Automatic,
            liveliness_lease_duration: QosTime::INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }
}

impl Qos {
    /// rclcpp's `SensorDataQoS`: best effort, keep last 5 (the inputs' profile).
    pub fn sensor_data() -> Self {
        Self {
            depth: 5,
            reliability: Reliability::BestEffort,
            ..Self::default()
        }
    }
}

impl History {
    /// The `rmw_qos_*_policy_t` value, as metadata before version 9 writes it.
    fn as_int(self) -> u8 {
        match self {
            Self::SystemDefault => 0,
            Self::KeepLast => 1,
            Self::KeepAll => 2,
            Self::Unknown => 3,
        }
    }

    fn as_str(self) -> &'static str {
        match self {
            Self::SystemDefault => "system_default",
            Self::KeepLast => "keep_last",
            Self::KeepAll => "keep_all",
            Self::Unknown => "unknown",
        }
    }
}

impl Reliability {
    /// The `rmw_qos_*_policy_t` value, as metadata before version 9 writes it.
    fn as_int(self) -> u8 {
        match self {
            Self::SystemDefault => 0,
            Self::Reliable => 1,
            Self::BestEffort => 2,
            Self::Unknown => 3,
            Self::BestAvailable => 4,
        }
    }

    fn as_str(self) -> &'static str {
        match self {
            Self::SystemDefault => "system_default",
            Self::Reliable => "reliable",
            Self::BestEffort => "best_effort",
            Self::Unknown => "unknown",
            Self::BestAvailable => "best_available",
        }
    }
}

impl Durability {
    /// The `rmw_qos_*_policy_t` value, as metadata before version 9 writes it.
    fn as_int(self) -> u8 {
        match self {
            Self::SystemDefault => 0,
            Self::TransientLocal => 1,
            Self::Volatile => 2,
            Self::Unknown => 3,
            Self::BestAvailable => 4,
        }
    }

    fn as_str(self) -> &'static str {
        match self {
            Self::SystemDefault => "system_default",
            Self::TransientLocal => "transient_local",
            Self::Volatile => "volatile",
            Self::Unknown => "unknown",
            Self::BestAvailable => "best_available",
        }
    }
}

impl Liveliness {
    /// The `rmw_qos_*_policy_t` value, as metadata before version 9 writes it.
    fn as_int(self) -> u8 {
        match self {
            Self::SystemDefault => 0,
            Self::Automatic => 1,
            Self::ManualByTopic => 3,
            Self::Unknown => 4,
            Self::BestAvailable => 5,
        }
    }

    fn as_str(self) -> &'static str {
        match self {
            Self::SystemDefault => "system_default",
            Self::Automatic => "automatic",
            Self::ManualByTopic => "manual_by_topic",
            Self::Unknown => "unknown",
            Self::BestAvailable => "best_available",
        }
    }
}

/// Writes `profiles` as a YAML block sequence, each line prefixed by `indent`, in the
/// format of rosbag2's metadata `version`: from 9 (Jazzy) policy names as lowercase
/// strings, before it (Humble writes 5) the `rmw_qos_*_policy_t` numbers. No newline
/// after the last line.
#[must_use]
pub fn qos_yaml(profiles: &[Qos], indent: &str, version: u32) -> String {
    if profiles.is_empty() {
        return format!("{indent}[]");
    }
    let mut out = String::new();
    for (i, q) in profiles.iter().enumerate() {
        if i > 0 {
            out.push('\n');
        }
        let time = |out: &mut String, key: &str, t: QosTime| {
            let _ = write!(
                out,
                "\n{indent}  {key}:\n{indent}    sec: {}\n{indent}    nsec: {}",
                t.sec, t.nsec
            );
        };
        let names = version >= 9;
        let policy = |s: &'static str, n: u8| if names { s.to_string() } else { n.to_string() };
        let _ = write!(
            out,
            "{indent}- history: {}\n{indent}  depth: {}\n{indent}  reliability: {}\n\
             {indent}  durability: {}",
            policy(q.history.as_str(), q.history.as_int()),
            q.depth,
            policy(q.reliability.as_str(), q.reliability.as_int()),
            policy(q.durability.as_str(), q.durability.as_int())
        );
        time(&mut out, "deadline", q.deadline);
        time(&mut out, "lifespan", q.lifespan);
        let _ = write!(
            out,
            "\n{indent}  liveliness: {}",
            policy(q.liveliness.as_str(), q.liveliness.as_int())
        );
        time(
            &mut out,
            "liveliness_lease_duration",
            q.liveliness_lease_duration,
        );
        let _ = write!(
            out,
            "\n{indent}  avoid_ros_namespace_conventions: {}",
            q.avoid_ros_namespace_conventions
        );
    }
    out
}

/// The `offered_qos_profiles` channel metadata text, as rosbag2's MCAP storage of the
/// metadata `version` writes it.
#[must_use]
pub fn qos_channel_metadata(profiles: &[Qos], version: u32) -> String {
    qos_yaml(profiles, "", version)
}
