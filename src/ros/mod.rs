//! ROS 2 conventions around the live node: command-line arguments, discovery
//! environment, the `/clock` message.

pub mod args;
pub mod discovery;

use serde::{Deserialize, Serialize};

use crate::msgs::{RosMsg, Time};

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
            message_type_name(crate::msgs::InsHealth::TYPE_NAME).dds_msg_type(),
            "ins_health_msgs::msg::dds_::InsHealth_"
        );
    }
}
