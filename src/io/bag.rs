//! MCAP bags in rosbag2's conventions (profile `ros2`, `ros2msg` schemas, `cdr` channels
//! with `offered_qos_profiles` and `topic_type_hash` metadata, a `rosbag2` metadata record),
//! either as a bare `.mcap` file or as a rosbag2 directory with `metadata.yaml`.

mod error;
mod metadata;
mod qos;
mod reader;
mod source;
mod stream;
mod writer;

#[cfg(test)]
mod tests;

pub use error::BagError;
pub use metadata::{BagMetadata, FileInfo, TopicInfo};
pub use qos::{Durability, History, Liveliness, Qos, QosTime, Reliability};
pub use reader::{BagMessage, BagReader, NoteKind, ReadNote, TopicSummary};
pub use stream::{BagStream, MessageRef};
pub use writer::{BagWriter, Compression, Layout, Options, Summary, TopicId};

/// ROS distribution written into bags (`ros_distro`, `ROS_DISTRO`): the one whose wire
/// conventions the build speaks (`--features humble` or the default Jazzy).
pub const DEFAULT_ROS_DISTRO: &str = if cfg!(feature = "humble") && !cfg!(feature = "jazzy") {
    "humble"
} else {
    "jazzy"
};
/// `metadata.yaml` version written by default (rosbag2 Jazzy 9, Humble 5).
pub const METADATA_VERSION: u32 = metadata_version(DEFAULT_ROS_DISTRO);

/// The `metadata.yaml` versions that brought the fields a writer leaves out of older ones.
pub(crate) mod since {
    /// `custom_data` (Iron).
    pub(crate) const CUSTOM_DATA: u32 = 6;
    /// `type_description_hash`, and the `topic_type_hash` channel metadata (Iron).
    pub(crate) const TYPE_HASH: u32 = 7;
    /// `ros_distro` (Iron).
    pub(crate) const ROS_DISTRO: u32 = 8;
    /// `offered_qos_profiles` as a YAML list with named policies, not a string (Jazzy).
    pub(crate) const QOS_LIST: u32 = 9;
}

/// The `metadata.yaml` version rosbag2 of `ros_distro` writes, and so the newest its
/// reader takes: Humble 5 (`offered_qos_profiles` a YAML string with numeric policies;
/// no `custom_data`, `type_description_hash` or `ros_distro`; Humble's reader fails on
/// version 9's QoS list with "bad conversion"), Iron 8, Jazzy and later 9.
#[must_use]
pub const fn metadata_version(ros_distro: &str) -> u32 {
    match ros_distro.as_bytes() {
        b"foxy" => 4,
        b"galactic" | b"humble" => 5,
        b"iron" => 8,
        _ => 9,
    }
}
