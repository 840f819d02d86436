//! rosbag2's `metadata.yaml` (`rosbag2_bagfile_information`): writing version 9 (Jazzy)
//! or 5 (Humble, whose reader takes no newer) and reading versions 4 to 9 leniently.

use std::fmt::Write as _;

use serde::Deserialize;

use super::qos::{Qos, qos_yaml};
use super::since;

/// One topic of a bag's metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    /// Topic name.
    pub name: String,
    /// Full type name, e.g. `geometry_msgs/msg/TwistStamped`.
    pub type_name: String,
    /// Serialization format (`cdr`).
    pub serialization_format: String,
    /// Offered QoS profiles (empty when read: kept as text in `offered_qos_text`).
    pub offered_qos_profiles: Vec<Qos>,
    /// `offered_qos_profiles` as read from a file (YAML text), empty when written.
    pub offered_qos_text: String,
    /// RIHS01 type hash or empty.
    pub type_description_hash: String,
    /// Messages on the topic.
    pub message_count: u64,
}

/// One storage file of a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileInfo {
    /// Path relative to the bag directory.
    pub path: String,
    /// Earliest log time (ns since epoch).
    pub starting_time_ns: u64,
    /// Latest minus earliest log time (ns).
    pub duration_ns: u64,
    /// Messages in the file.
    pub message_count: u64,
}

/// The content of `metadata.yaml`.
#[derive(Debug, Clone, PartialEq)]
pub struct BagMetadata {
    /// Format version.
    pub version: u32,
    /// Storage plugin (`mcap`).
    pub storage_identifier: String,
    /// Latest minus earliest log time (ns).
    pub duration_ns: u64,
    /// Earliest log time (ns since epoch); `i64::MAX` for an empty bag, as rosbag2 writes.
    pub starting_time_ns: u64,
    /// Total messages.
    pub message_count: u64,
    /// Topics.
    pub topics: Vec<TopicInfo>,
    /// Storage files relative to the bag directory.
    pub relative_file_paths: Vec<String>,
    /// Per-file information.
    pub files: Vec<FileInfo>,
    /// ROS distribution.
    pub ros_distro: String,
}

/// A YAML double-quoted scalar (JSON's escapes are YAML's).
fn quoted(s: &str) -> String {
    serde_json::Value::String(s.to_string()).to_string()
}

/// A YAML scalar: plain when safe, otherwise double-quoted with escapes.
fn scalar(s: &str) -> String {
    let safe = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '/' | '.' | '-'))
        && !s.starts_with('-')
        && !matches!(
            s.to_ascii_lowercase().as_str(),
            "true" | "false" | "yes" | "no" | "on" | "off" | "null" | "~"
        )
        && s.parse::<f64>().is_err();
    if safe { s.to_string() } else { quoted(s) }
}

impl BagMetadata {
    /// The body of `rosbag2_bagfile_information` (no top-level key), indented by `indent`,
    /// as rosbag2 writes it. This is also the text of the MCAP `rosbag2` metadata record's
    /// `serialized_metadata`.
    #[must_use]
    pub fn body_yaml(&self, indent: &str) -> String {
        let i = indent;
        let mut o = String::new();
        let _ = writeln!(o, "{i}version: {}", self.version);
        let _ = writeln!(
            o,
            "{i}storage_identifier: {}",
            scalar(&self.storage_identifier)
        );
        let _ = writeln!(o, "{i}duration:\n{i}  nanoseconds: {}", self.duration_ns);
        let _ = writeln!(
            o,
            "{i}starting_time:\n{i}  nanoseconds_since_epoch: {}",
            self.starting_time_ns
        );
        let _ = writeln!(o, "{i}message_count: {}", self.message_count);
        let _ = writeln!(o, "{i}topics_with_message_count:");
        if self.topics.is_empty() {
            let _ = writeln!(o, "{i}  []");
        }
        for t in &self.topics {
            let _ = writeln!(o, "{i}  - topic_metadata:");
            let _ = writeln!(o, "{i}      name: {}", scalar(&t.name));
            let _ = writeln!(o, "{i}      type: {}", scalar(&t.type_name));
            let _ = writeln!(
                o,
                "{i}      serialization_format: {}",
                scalar(&t.serialization_format)
            );
            let text = t.offered_qos_text.trim_end();
            if self.version < since::QOS_LIST {
                // Before version 9 the profiles are one YAML string holding a document.
                let doc = if !t.offered_qos_profiles.is_empty() {
                    qos_yaml(&t.offered_qos_profiles, "", self.version)
                } else if text == "[]" {
                    String::new()
                } else {
                    text.to_string()
                };
                let _ = writeln!(o, "{i}      offered_qos_profiles: {}", quoted(&doc));
            } else if t.offered_qos_profiles.is_empty() && !text.is_empty() && text != "[]" {
                // Copied from another bag: its YAML block, re-indented.
                let _ = writeln!(o, "{i}      offered_qos_profiles:");
                for line in text.lines() {
                    let _ = writeln!(o, "{i}        {line}");
                }
            } else if t.offered_qos_profiles.is_empty() {
                let _ = writeln!(o, "{i}      offered_qos_profiles: []");
            } else {
                let _ = writeln!(o, "{i}      offered_qos_profiles:");
                let _ = writeln!(
                    o,
                    "{}",
                    qos_yaml(
                        &t.offered_qos_profiles,
                        &format!("{i}        "),
                        self.version
                    )
                );
            }
            if self.version >= since::TYPE_HASH {
                let hash = scalar(&t.type_description_hash);
                let _ = writeln!(o, "{i}      type_description_hash: {hash}");
            }
            let _ = writeln!(o, "{i}    message_count: {}", t.message_count);
        }
        let _ = writeln!(o, "{i}compression_format: \"\"");
        let _ = writeln!(o, "{i}compression_mode: \"\"");
        let _ = writeln!(o, "{i}relative_file_paths:");
        for p in &self.relative_file_paths {
            let _ = writeln!(o, "{i}  - {}", scalar(p));
        }
        let _ = writeln!(o, "{i}files:");
        for f in &self.files {
            let _ = writeln!(o, "{i}  - path: {}", scalar(&f.path));
            let _ = writeln!(
                o,
                "{i}    starting_time:\n{i}      nanoseconds_since_epoch: {}",
                f.starting_time_ns
            );
            let _ = writeln!(
                o,
                "{i}    duration:\n{i}      nanoseconds: {}",
                f.duration_ns
            );
            let _ = writeln!(o, "{i}    message_count: {}", f.message_count);
        }
        if self.version >= since::CUSTOM_DATA {
            let _ = writeln!(o, "{i}custom_data: ~");
        }
        if self.version >= since::ROS_DISTRO {
            let _ = writeln!(o, "{i}ros_distro: {}", scalar(&self.ros_distro));
        }
        o.truncate(o.trim_end_matches('\n').len());
        o
    }

    /// The whole `metadata.yaml` text.
    #[must_use]
    pub fn to_yaml(&self) -> String {
        format!("rosbag2_bagfile_information:\n{}\n", self.body_yaml("  "))
    }

    /// Parses a `metadata.yaml` (any version from 4 on; missing fields default).
    ///
    /// # Errors
    /// A message saying what is wrong with the YAML.
    pub fn parse(text: &str) -> Result<Self, String> {
        let file: RawFile = serde_saphyr::from_str(text).map_err(|e| e.to_string())?;
        let info = file.rosbag2_bagfile_information;
        Ok(Self {
            version: info.version,
            storage_identifier: info.storage_identifier,
            duration_ns: info.duration.nanoseconds,
            starting_time_ns: info.starting_time.nanoseconds_since_epoch,
            message_count: info.message_count,
            topics: info
                .topics_with_message_count
                .into_iter()
                .map(|t| TopicInfo {
                    name: t.topic_metadata.name,
                    type_name: t.topic_metadata.type_name,
                    serialization_format: t.topic_metadata.serialization_format,
                    offered_qos_profiles: Vec::new(),
                    offered_qos_text: match t.topic_metadata.offered_qos_profiles {
                        RawQos::Text(s) => s,
                        RawQos::List(v) => serde_json::to_string(&v).unwrap_or_default(),
                    },
                    type_description_hash: t.topic_metadata.type_description_hash,
                    message_count: t.message_count,
                })
                .collect(),
            relative_file_paths: info.relative_file_paths,
            files: info
                .files
                .into_iter()
                .map(|f| FileInfo {
                    path: f.path,
                    starting_time_ns: f.starting_time.nanoseconds_since_epoch,
                    duration_ns: f.duration.nanoseconds,
                    message_count: f.message_count,
                })
                .collect(),
            ros_distro: info.ros_distro.unwrap_or_default(),
        })
    }
}

#[derive(Deserialize)]
struct RawFile {
    rosbag2_bagfile_information: RawInfo,
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct RawNs {
    nanoseconds: u64,
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct RawStart {
    nanoseconds_since_epoch: u64,
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct RawInfo {
    version: u32,
    storage_identifier: String,
    duration: RawNs,
    starting_time: RawStart,
    message_count: u64,
    topics_with_message_count: Vec<RawTopicWithCount>,
    relative_file_paths: Vec<String>,
    files: Vec<RawFileInfo>,
    ros_distro: Option<String>,
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct RawTopicWithCount {
    topic_metadata: RawTopic,
    message_count: u64,
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct RawTopic {
    name: String,
    #[serde(rename = "type")]
    type_name: String,
    serialization_format: String,
    offered_qos_profiles: RawQos,
    type_description_hash: String,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum RawQos {
    Text(String),
    List(Vec<serde_json::Value>),
}

impl Default for RawQos {
    fn default() -> Self {
        Self::Text(String::new())
    }
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct RawFileInfo {
    path: String,
    starting_time: RawStart,
    duration: RawNs,
    message_count: u64,
}
