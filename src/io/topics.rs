//! The names of the topics ins-health writes, in one place.
//!
//! The node declares its state topic relative to its namespace ([`STATE`]); a bag of a
//! node in the root namespace records it absolute ([`STATE_IN_BAG`]). Both come from
//! one spelling.

macro_rules! state_topic {
    () => {
        "ins_health/state"
    };
}

/// `ins_health_msgs/msg/InsHealth` at every aid update, relative to the node's
/// namespace (as the node publishes it).
pub const STATE: &str = state_topic!();
/// [`STATE`] as recorded from a node in the root namespace (and as `replay` writes it).
pub const STATE_IN_BAG: &str = concat!("/", state_topic!());
/// `diagnostic_msgs/msg/DiagnosticArray` (absolute, as diagnostic_updater publishes it).
pub const DIAGNOSTICS: &str = "/diagnostics";
/// `ins_health_msgs/msg/SimTruth`, written by `simulate`.
pub const TRUTH: &str = "/sim/truth";
/// `ins_health_msgs/msg/NominalEstimate`, the plain nominal filter of
/// `replay --with-nominal`.
pub const NOMINAL: &str = "/ins_health/nominal";

/// Resolves a ROS topic name in the root namespace: `ins/velocity` -> `/ins/velocity`;
/// an absolute name is returned as it is.
pub fn resolve_in_root(name: &str) -> String {
    if name.starts_with('/') {
        name.to_string()
    } else {
        format!("/{name}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bag_name_is_the_resolved_node_name() {
        assert_eq!(resolve_in_root(STATE), STATE_IN_BAG);
        assert_eq!(resolve_in_root(DIAGNOSTICS), DIAGNOSTICS);
    }
}
