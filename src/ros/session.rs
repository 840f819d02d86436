//! One DDS session for the node, `play` and `record`: the participant (restricted as
//! the discovery environment says, [`DiscoveryConfig`]), ros2-client's context and node,
//! topic names, the QoS profiles, and readers and writers of raw CDR.
//!
//! Every entity the three commands create goes through here, so that a change of the
//! wire (loopback restriction, security, type hashes) is made once.

use ros2_client::{
    Context, Name, Node, NodeName, NodeOptions, Publisher, QosProfile, Subscription,
    qos::{History, Reliability, WhenFull},
};
use rustdds::Topic;
use serde::de::{DeserializeSeed, SeqAccess, Visitor};
use serde::ser::SerializeTuple;

use crate::io::msgs;
use crate::ros::discovery::DiscoveryConfig;
use crate::ros::message_type_name;

/// What creating a DDS entity or a name failed on.
#[derive(Debug, thiserror::Error)]
pub(crate) enum SessionError {
    /// A name ros2-client does not accept.
    #[error("invalid ROS name '{name}': {reason}")]
    Name {
        /// The name.
        name: String,
        /// Why.
        reason: String,
    },
    /// Creating a DDS entity failed.
    #[error("DDS: {what}: {detail}")]
    Dds {
        /// The entity.
        what: &'static str,
        /// The DDS layer's error.
        detail: String,
    },
}

pub(crate) fn dds<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> SessionError {
    move |e| SessionError::Dds {
        what,
        detail: format!("{e:?}"),
    }
}

/// A participant, its ros2-client context and one node on it.
pub(crate) struct Session {
    /// The node every topic is created on. Declared first: dropped first, its writers
    /// (`/rosout`, the parameter services) leave the participant while it still runs (the
    /// other order logged RustDDS's "Cannot remove Writer ... Disconnected" ERROR at
    /// every shutdown).
    pub(crate) node: Node,
    /// The context (graph queries, the participant).
    pub(crate) context: Context,
}

impl Session {
    /// Joins the domain as `discovery` says (its warnings and its description logged)
    /// as the node `name` in `namespace`.
    ///
    /// # Errors
    /// The node name is invalid, or the participant, the context or the node could not
    /// be created.
    pub(crate) fn open(
        discovery: &DiscoveryConfig,
        (namespace, name): (&str, &str),
        options: NodeOptions,
    ) -> Result<Self, SessionError> {
        let node_name = NodeName::new(namespace, name).map_err(|e| SessionError::Name {
            name: match namespace {
                "/" => format!("/{name}"),
                ns => format!("{ns}/{name}"),
            },
            reason: format!("{e:?}"),
        })?;
        for w in &discovery.warnings {
            tracing::warn!("{w}");
        }
        tracing::info!(
            "{}; ROS {} wire conventions",
            discovery.describe(),
            ros2_client::COMPILED_ROS_DISTRO
        );
        let participant = discovery
            .participant_builder()
            .build()
            .map_err(dds("domain participant"))?;
        let context = Context::from_domain_participant(participant).map_err(dds("context"))?;
        let node = context.new_node(node_name, options).map_err(dds("node"))?;
        Ok(Self { context, node })
    }

    /// The topic `name` of the ROS type `type_name` (`"geometry_msgs/msg/TwistStamped"`).
    ///
    /// # Errors
    /// DDS refused the topic.
    pub(crate) fn topic(
        &mut self,
        name: &Name,
        type_name: &str,
        qos: &QosProfile,
    ) -> Result<Topic, SessionError> {
        let ros_type = message_type_name(type_name);
        // The endpoints announce the type hash in their USER_DATA (Jazzy's rmw does;
        // ros2-client leaves it out for Humble). A type without a known definition
        // (a bag's foreign topic played back) goes without one, as from a Humble peer.
        if let Ok(hash) = crate::io::msgs::type_hash(type_name) {
            self.context.register_type_hash(&ros_type, &hash);
        }
        self.node
            .create_topic(name, ros_type, qos)
            .map_err(dds("create topic"))
    }

    /// A reader of `name` that hands over each sample's body as it came.
    ///
    /// # Errors
    /// DDS refused the topic or the reader.
    pub(crate) fn raw_reader(
        &mut self,
        name: &Name,
        type_name: &str,
        qos: &QosProfile,
    ) -> Result<Subscription<RawCdr>, SessionError> {
        let topic = self.topic(name, type_name, qos)?;
        self.node
            .create_subscription::<RawCdr>(&topic, Some(qos.clone()))
            .map_err(dds("create subscription"))
    }

    /// A writer of `name` of messages of type `M` (`RawCdr` for bodies as they are).
    ///
    /// # Errors
    /// DDS refused the topic or the writer.
    pub(crate) fn writer<M: serde::Serialize>(
        &mut self,
        name: &Name,
        type_name: &str,
        qos: &QosProfile,
    ) -> Result<Publisher<M>, SessionError> {
        let topic = self.topic(name, type_name, qos)?;
        self.node
            .create_publisher::<M>(&topic, Some(qos.clone()))
            .map_err(dds("create publisher"))
    }
}

/// `absolute` (a resolved, absolute topic name) as ros2-client's [`Name`].
///
/// # Errors
/// ros2-client does not accept the name.
pub(crate) fn ros_name(absolute: &str) -> Result<Name, SessionError> {
    Name::parse(absolute).map_err(|e| SessionError::Name {
        name: absolute.to_owned(),
        reason: format!("{e:?}"),
    })
}

/// Reliable, waiting ros2-client's default 100 ms when the send window is full.
pub(crate) const RELIABLE: Reliability = Reliability::Reliable {
    when_full: WhenFull::DEFAULT,
};

/// Sensor inputs: keep the last 5 (a late sample is worth less than a fresh one).
/// Not deeper: with 100 the node drained one topic's burst (10 s of a 10 Hz INS) before
/// another's, the IMU fell more than `align::MAX_OPTIONAL_WAIT_NS` behind and a pair no
/// longer waited for it (live and replay then differ in the last bits).
pub(crate) fn sensor_qos() -> QosProfile {
    QosProfile::subscription_default().history(History::KeepLast { depth: 5 })
}

/// The node's input subscriptions: [`sensor_qos`], made reliable when asked.
pub(crate) fn input_qos(reliability: crate::params::InputReliability) -> QosProfile {
    match reliability {
        crate::params::InputReliability::BestEffort => sensor_qos(),
        crate::params::InputReliability::Reliable => sensor_qos().reliability(RELIABLE),
    }
}

/// The node's states and diagnostics: reliable, keep the last 10.
pub(crate) fn state_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(RELIABLE)
        .history(History::KeepLast { depth: 10 })
}

/// The DDS QoS of a recorded `offered_qos_profiles` text (first profile): reliability
/// and keep-last depth; sensor data (best effort, keep last 5) when there is none.
#[must_use]
pub(crate) fn qos_from_recorded(offered: &str) -> QosProfile {
    let mut depth = 5;
    let mut best_effort = true;
    if offered.contains("reliability") {
        best_effort = offered.contains("best_effort");
        depth = offered
            .lines()
            .find_map(|l| l.trim().trim_start_matches("- ").strip_prefix("depth:"))
            .and_then(|v| v.trim().parse::<usize>().ok())
            .filter(|d| *d > 0)
            .unwrap_or(10);
    }
    let q = QosProfile::publisher_default().history(History::KeepLast { depth });
    q.reliability(if best_effort {
        Reliability::BestEffort
    } else {
        RELIABLE
    })
}

/// A serialized message body (CDR, without the 4-byte encapsulation header), sent and
/// received as it is whatever its type.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub(crate) struct RawCdr(pub Vec<u8>);

impl serde::Serialize for RawCdr {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        // A tuple of octets: no length prefix, no alignment.
        let mut t = s.serialize_tuple(self.0.len())?;
        for b in &self.0 {
            t.serialize_element(b)?;
        }
        t.end()
    }
}

impl RawCdr {
    /// The body as a serialized message with its encapsulation header, as bags and
    /// the pipeline take it: little-endian CDR, what every ROS 2 peer on x86 and ARM
    /// sends (DDS hands over the body without the header; a big-endian publisher's
    /// body would be mislabelled: none is in use).
    pub(crate) fn into_cdr(self) -> Vec<u8> {
        let mut cdr = Vec::with_capacity(self.0.len() + msgs::CDR_LE_HEADER.len());
        cdr.extend_from_slice(&msgs::CDR_LE_HEADER);
        cdr.extend_from_slice(&self.0);
        cdr
    }
}

/// Reads every remaining octet of a sample as a [`RawCdr`].
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct RawSeed;

struct RawVisitor;

impl<'de> Visitor<'de> for RawVisitor {
    type Value = RawCdr;
    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("octets")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawCdr, A::Error> {
        let mut v = Vec::with_capacity(256);
        // The CDR deserializer fails at the end of the input: that is the end.
        while let Ok(Some(b)) = seq.next_element::<u8>() {
            v.push(b);
        }
        Ok(RawCdr(v))
    }
}

impl<'de> DeserializeSeed<'de> for RawSeed {
    type Value = RawCdr;
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<RawCdr, D::Error> {
        d.deserialize_tuple(usize::MAX, RawVisitor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_roundtrip_through_cdr() {
        let m = crate::io::msgs::TwistStamped::default();
        let cdr = msgs::encode_cdr(&m).unwrap_or_default();
        let raw = RawCdr(cdr[4..].to_vec());
        let body = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&raw).unwrap_or_default();
        assert_eq!(body, &cdr[4..]);
        let mut de = cdr_encoding::CdrDeserializer::<byteorder::LittleEndian>::new(&body);
        let back = RawSeed.deserialize(&mut de).unwrap_or_default();
        assert_eq!(back, raw);
    }

    #[test]
    fn qos_of_recorded_profiles() {
        let q = |t: &str| format!("{:?}", qos_from_recorded(t));
        let be = q("- history: keep_last\n  depth: 5\n  reliability: best_effort\n");
        assert!(be.contains("BestEffort") && be.contains("depth: 5"), "{be}");
        let r = q("- history: keep_last\n  depth: 10\n  reliability: reliable\n");
        assert!(r.contains("Reliable") && r.contains("depth: 10"), "{r}");
        assert!(q("").contains("BestEffort"));
    }
}
