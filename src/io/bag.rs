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

/// ROS distribution written into bags (`ros_distro`, `ROS_DISTRO`).
pub const DEFAULT_ROS_DISTRO: &str = "jazzy";
/// `metadata.yaml` version written (rosbag2 Jazzy).
pub const METADATA_VERSION: u32 = 9;
