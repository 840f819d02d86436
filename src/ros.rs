//! The ROS 2 side: the live node, `play` and `record` over DDS (ros2-client on
//! RustDDS), and the conventions around them: command-line arguments, discovery
//! environment, the `/clock` message.
//!
//! - [`node`]: the live node around the message pipeline.
//! - [`live`]: `play` (a bag onto DDS with its timing) and `record` (DDS into a bag).
//! - [`args`]: rcl's `--ros-args` grammar and name resolution.
//! - `foxglove`: the live view (Foxglove WebSocket server, parameter `foxglove_port`).
//! - [`discovery`]: `ROS_AUTOMATIC_DISCOVERY_RANGE` / `ROS_LOCALHOST_ONLY` and the
//!   loopback-only default.
//! - `rosout`: `tracing` events at INFO and above onto `/rosout`.
//! - `session`: the one DDS session the three commands share (participant, node,
//!   names, QoS profiles, raw-CDR readers and writers).

pub mod args;
pub mod discovery;
pub(crate) mod foxglove;
pub mod live;
pub(crate) mod metrics;
pub mod node;
pub(crate) mod rosout;
pub(crate) mod session;

use serde::{Deserialize, Serialize};

use crate::io::msgs::{RosMsg, Time};

/// `rosgraph_msgs/msg/Clock`, the message on `/clock`.
///
/// (ros2-client's own sim-time reader subscribes `/clock` as `builtin_interfaces/Time`,
/// a type name no ROS publisher uses, so the node reads `/clock` itself.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Clock {
    /// Current simulated time.
    pub clock: Time,
}

impl RosMsg for Clock {
    const TYPE_NAME: &'static str = "rosgraph_msgs/msg/Clock";
    const DEFINITION: &'static str = "builtin_interfaces/Time clock\n";
}

/// `pkg/msg/Type` → ros2-client's [`ros2_client::MessageTypeName`] (DDS name
/// `pkg::msg::dds_::Type_`).
#[must_use]
pub fn message_type_name(full: &str) -> ros2_client::MessageTypeName {
    let mut parts = full.split('/');
    let pkg = parts.next().unwrap_or_default();
    let name = parts.next_back().unwrap_or_default();
    ros2_client::MessageTypeName::new(pkg, name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_type_names() {
        assert_eq!(
            message_type_name("geometry_msgs/msg/TwistStamped").dds_msg_type(),
            "geometry_msgs::msg::dds_::TwistStamped_"
        );
        assert_eq!(
            message_type_name(crate::io::msgs::InsHealth::TYPE_NAME).dds_msg_type(),
            "ins_health_msgs::msg::dds_::InsHealth_"
        );
    }
}
