//! QoS profiles as rosbag2 records them (`offered_qos_profiles`).

use std::fmt::Write as _;

/// History policy.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum History {
    /// RMW default.
    SystemDefault = 0,
    /// Keep the last `depth` samples.
    #[default]
    KeepLast = 1,
    /// Keep all samples.
    KeepAll = 2,
    /// Unknown.
    Unknown = 3,
}

/// Reliability policy.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Reliability {
    /// RMW default.
    SystemDefault = 0,
    /// Reliable.
    #[default]
    Reliable = 1,
    /// Best effort.
    BestEffort = 2,
    /// Unknown.
    Unknown = 3,
    /// Best available.
    BestAvailable = 4,
}

/// Durability policy.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Durability {
    /// RMW default.
    SystemDefault = 0,
    /// Late joiners get the last samples.
    TransientLocal = 1,
    /// No history for late joiners.
    #[default]
    Volatile = 2,
    /// Unknown.
    Unknown = 3,
    /// Best available.
    BestAvailable = 4,
}

/// Liveliness policy.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Liveliness {
    /// RMW default.
    SystemDefault = 0,
    /// Automatic.
    #[default]
    Automatic = 1,
    /// Manual by topic.
    ManualByTopic = 3,
    /// Unknown.
    Unknown = 4,
    /// Best available.
    BestAvailable = 5,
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
        let names = version >= super::since::QOS_LIST;
        // The discriminants are the `rmw_qos_*_policy_t` values.
        let policy = |s: &'static str, n: u8| if names { s.to_string() } else { n.to_string() };
        let _ = write!(
            out,
            "{indent}- history: {}\n{indent}  depth: {}\n{indent}  reliability: {}\n\
             {indent}  durability: {}",
            policy(q.history.as_str(), q.history as u8),
            q.depth,
            policy(q.reliability.as_str(), q.reliability as u8),
            policy(q.durability.as_str(), q.durability as u8)
        );
        time(&mut out, "deadline", q.deadline);
        time(&mut out, "lifespan", q.lifespan);
        let _ = write!(
            out,
            "\n{indent}  liveliness: {}",
            policy(q.liveliness.as_str(), q.liveliness as u8)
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
