//! ROS 2 message types, their `.msg` definitions, CDR encoding, `ros2msg` schema text and
//! RIHS01 type hashes.
//!
//! Every type implements [`RosMsg`], which carries its full ROS 2 name and `.msg` text.
//! [`encode_cdr`] and [`decode_cdr`] add and check the 4-byte CDR encapsulation header.
//! [`schema_text`] builds the schema that rosbag2 stores in an MCAP `Schema` record, and
//! [`type_hash`] the `RIHS01_…` hash that rosbag2 stores as `topic_type_hash`.

#[cfg(test)]
use ::std::collections::BTreeMap;

use serde::Serialize;
use serde::de::DeserializeOwned;
use sha2::{Digest, Sha256};

macro_rules! ros_msg {
    ($ty:ident, $name:literal, $def:expr) => {
        impl RosMsg for $ty {
            const TYPE_NAME: &'static str = $name;
            const DEFINITION: &'static str = $def;
        }
    };
}

pub mod custom;
pub mod std;

#[cfg(test)]
mod introspect;
#[cfg(test)]
mod tests;

pub use self::std::{
    DiagnosticArray, DiagnosticStatus, Header, Imu, KeyValue, NavSatFix, NavSatStatus, Odometry,
    Point, Pose, PoseWithCovariance, Quaternion, Time, Twist, TwistStamped, TwistWithCovariance,
    TwistWithCovarianceStamped, Vector3, Vector3Stamped,
};
pub use custom::{
    ChannelHealth, ChannelTruth, InputCount, InputCounters, InsHealth, NominalChannel,
    NominalEstimate, SimTruth,
};

/// A ROS 2 message type: its full name and `.msg` definition.
pub trait RosMsg: Serialize + DeserializeOwned {
    /// Full ROS 2 type name, e.g. `std_msgs/msg/Header`.
    const TYPE_NAME: &'static str;
    /// The `.msg` text of this type (not of its dependencies).
    const DEFINITION: &'static str;
}

/// Every message type this crate knows: (full type name, `.msg` text).
pub(crate) const KNOWN_TYPES: &[(&str, &str)] = &[
    (Time::TYPE_NAME, Time::DEFINITION),
    (Header::TYPE_NAME, Header::DEFINITION),
    (Vector3::TYPE_NAME, Vector3::DEFINITION),
    (Point::TYPE_NAME, Point::DEFINITION),
    (Quaternion::TYPE_NAME, Quaternion::DEFINITION),
    (Pose::TYPE_NAME, Pose::DEFINITION),
    (
        PoseWithCovariance::TYPE_NAME,
        PoseWithCovariance::DEFINITION,
    ),
    (Twist::TYPE_NAME, Twist::DEFINITION),
    (TwistStamped::TYPE_NAME, TwistStamped::DEFINITION),
    (
        TwistWithCovariance::TYPE_NAME,
        TwistWithCovariance::DEFINITION,
    ),
    (
        TwistWithCovarianceStamped::TYPE_NAME,
        TwistWithCovarianceStamped::DEFINITION,
    ),
    (Vector3Stamped::TYPE_NAME, Vector3Stamped::DEFINITION),
    (Odometry::TYPE_NAME, Odometry::DEFINITION),
    (Imu::TYPE_NAME, Imu::DEFINITION),
    (NavSatFix::TYPE_NAME, NavSatFix::DEFINITION),
    (NavSatStatus::TYPE_NAME, NavSatStatus::DEFINITION),
    (DiagnosticArray::TYPE_NAME, DiagnosticArray::DEFINITION),
    (DiagnosticStatus::TYPE_NAME, DiagnosticStatus::DEFINITION),
    (KeyValue::TYPE_NAME, KeyValue::DEFINITION),
    (InsHealth::TYPE_NAME, InsHealth::DEFINITION),
    (ChannelHealth::TYPE_NAME, ChannelHealth::DEFINITION),
    (InputCounters::TYPE_NAME, InputCounters::DEFINITION),
    (InputCount::TYPE_NAME, InputCount::DEFINITION),
    (SimTruth::TYPE_NAME, SimTruth::DEFINITION),
    (ChannelTruth::TYPE_NAME, ChannelTruth::DEFINITION),
    (NominalEstimate::TYPE_NAME, NominalEstimate::DEFINITION),
    (NominalChannel::TYPE_NAME, NominalChannel::DEFINITION),
];

/// The `.msg` text of a known type; accepts `pkg/msg/Type` and the old `pkg/Type`.
#[must_use]
pub(crate) fn definition(type_name: &str) -> Option<&'static str> {
    let full = normalize_type_name(type_name);
    KNOWN_TYPES
        .iter()
        .find(|(name, _)| *name == full)
        .map(|(_, def)| *def)
}

/// `pkg/Type` → `pkg/msg/Type`; names that already have three parts are returned unchanged.
#[must_use]
pub(crate) fn normalize_type_name(type_name: &str) -> String {
    let parts: Vec<&str> = type_name.split('/').collect();
    if parts.len() == 2 {
        format!("{}/msg/{}", parts[0], parts[1])
    } else {
        type_name.to_string()
    }
}

/// `pkg/msg/Type` → `pkg/Type`, the form rosbag2 writes on `MSG:` lines.
#[must_use]
pub(crate) fn short_type_name(type_name: &str) -> String {
    let parts: Vec<&str> = type_name.split('/').collect();
    if parts.len() == 3 {
        format!("{}/{}", parts[0], parts[2])
    } else {
        type_name.to_string()
    }
}

// ---------------------------------------------------------------------------------------
// CDR

/// CDR encapsulation header of little-endian plain CDR (`CDR_LE`).
pub(crate) const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Errors of [`encode_cdr`] and [`decode_cdr`].
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    /// The payload is shorter than the 4-byte encapsulation header.
    #[error("CDR payload of {len} bytes is shorter than the 4-byte encapsulation header")]
    TooShort {
        /// Payload length.
        len: usize,
    },
    /// The encapsulation is not plain CDR (big- or little-endian).
    #[error("unsupported CDR encapsulation {id:#06x} (expected 0x0000 CDR_BE or 0x0001 CDR_LE)")]
    UnsupportedEncapsulation {
        /// Encapsulation identifier (first two bytes, big-endian).
        id: u16,
    },
    /// Serialization failed.
    #[error("encoding {type_name} as CDR failed: {source}")]
    Encode {
        /// Rust type being encoded.
        type_name: &'static str,
        /// Cause.
        source: cdr_encoding::Error,
    },
    /// Deserialization failed (truncated, bad string, bad bool, …).
    #[error("decoding {type_name} from CDR ({len} payload bytes) failed: {source}")]
    Decode {
        /// Rust type being decoded.
        type_name: &'static str,
        /// Payload length after the encapsulation header.
        len: usize,
        /// Cause.
        source: cdr_encoding::Error,
    },
}

/// Encodes `value` as little-endian CDR with the `00 01 00 00` encapsulation header.
///
/// # Errors
/// [`CdrError::Encode`] if serde serialization fails (e.g. a sequence longer than `u32`).
pub fn encode_cdr<T: Serialize>(value: &T) -> Result<Vec<u8>, CdrError> {
    let body = cdr_encoding::to_vec::<T, byteorder::LittleEndian>(value).map_err(|source| {
        CdrError::Encode {
            type_name: ::std::any::type_name::<T>(),
            source,
        }
    })?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&CDR_LE_HEADER);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Decodes a CDR payload with its encapsulation header (`00 01` little- or `00 00`
/// big-endian; the two option bytes are ignored). Trailing padding is accepted.
/// Never panics, whatever the bytes.
///
/// # Errors
/// [`CdrError::TooShort`], [`CdrError::UnsupportedEncapsulation`] or [`CdrError::Decode`].
pub fn decode_cdr<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    decode_cdr_counted(bytes).map(|(value, _)| value)
}

/// [`decode_cdr`], with the bytes of the body (after the 4-byte header) it read.
pub(crate) fn decode_cdr_counted<T: DeserializeOwned>(
    bytes: &[u8],
) -> Result<(T, usize), CdrError> {
    let (head, body) = bytes
        .split_at_checked(4)
        .ok_or(CdrError::TooShort { len: bytes.len() })?;
    let id = u16::from_be_bytes([head[0], head[1]]);
    let decoded = match id {
        0x0001 => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body),
        0x0000 => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(body),
        _ => return Err(CdrError::UnsupportedEncapsulation { id }),
    };
    decoded.map_err(|source| CdrError::Decode {
        type_name: ::std::any::type_name::<T>(),
        len: body.len(),
        source,
    })
}

/// The header stamp of a serialized message that starts with a `std_msgs/Header` (every
/// velocity input type does), ns: the `Time` right after the 4-byte encapsulation header;
/// `None` for a cut message or an unknown encapsulation.
pub fn header_stamp_ns(cdr: &[u8]) -> Option<i64> {
    let sec: [u8; 4] = cdr.get(4..8)?.try_into().ok()?;
    let nsec: [u8; 4] = cdr.get(8..12)?.try_into().ok()?;
    let (sec, nsec) = match cdr.get(1)? {
        1 | 3 => (i32::from_le_bytes(sec), u32::from_le_bytes(nsec)),
        0 | 2 => (i32::from_be_bytes(sec), u32::from_be_bytes(nsec)),
        _ => return None,
    };
    Some(i64::from(sec) * 1_000_000_000 + i64::from(nsec))
}

/// Serde helper for fixed-size arrays (`float64[N]`): encoded as a tuple, i.e. without a
/// length prefix in CDR, for any `N` (serde's own impls stop at 32).
pub mod fixed_array {
    use ::std::fmt;
    use ::std::marker::PhantomData;

    use serde::de::{Error as _, SeqAccess, Visitor};
    use serde::ser::SerializeTuple;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// Serializes `[T; N]` as an `N`-tuple.
    ///
    /// # Errors
    /// Those of the serializer.
    pub(crate) fn serialize<S: Serializer, T: Serialize, const N: usize>(
        value: &[T; N],
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        let mut tuple = serializer.serialize_tuple(N)?;
        for item in value {
            tuple.serialize_element(item)?;
        }
        tuple.end()
    }

    struct ArrayVisitor<T, const N: usize>(PhantomData<T>);

    impl<'de, T: Deserialize<'de> + Copy + Default, const N: usize> Visitor<'de>
        for ArrayVisitor<T, N>
    {
        type Value = [T; N];

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "an array of {N} elements")
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut out = [T::default(); N];
            for (i, slot) in out.iter_mut().enumerate() {
                *slot = seq
                    .next_element()?
                    .ok_or_else(|| A::Error::invalid_length(i, &self))?;
            }
            Ok(out)
        }
    }

    /// Deserializes an `N`-tuple into `[T; N]`.
    ///
    /// # Errors
    /// Those of the deserializer, or a length error if fewer than `N` elements come.
    pub(crate) fn deserialize<'de, D: Deserializer<'de>, T, const N: usize>(
        deserializer: D,
    ) -> Result<[T; N], D::Error>
    where
        T: Deserialize<'de> + Copy + Default,
    {
        deserializer.deserialize_tuple(N, ArrayVisitor::<T, N>(PhantomData))
    }
}

// ---------------------------------------------------------------------------------------
// .msg parsing

/// One field or constant of a `.msg` definition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct MsgField {
    /// Type as written, e.g. `float64[36]`, `std_msgs/Header`, `string<=22`.
    pub type_str: String,
    /// Field or constant name.
    pub name: String,
    /// `Some(value)` for a constant (`uint8 OK=0`).
    pub constant: Option<String>,
    /// Default value text, if any.
    pub default: Option<String>,
}

/// Errors of `.msg` parsing, schema building and type hashing.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SchemaError {
    /// A line is neither a field, a constant, a comment nor blank.
    #[error("{type_name}: line {line}: cannot parse `{text}`")]
    BadLine {
        /// Type whose definition is parsed.
        type_name: String,
        /// 1-based line number.
        line: usize,
        /// The line.
        text: String,
    },
    /// A referenced type has no known definition.
    #[error("definition of {missing} (used by {used_by}) is unknown")]
    UnknownType {
        /// The type without a definition.
        missing: String,
        /// The type that references it (or itself, for the root).
        used_by: String,
    },
}

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
];

/// Parses a `.msg` text into its fields and constants (comments and blank lines dropped).
/// Stops at a `---` separator line (service/action files).
///
/// # Errors
/// [`SchemaError::BadLine`] for a line that is not `TYPE NAME [DEFAULT]` or
/// `TYPE NAME=VALUE`.
pub(crate) fn parse_msg(type_name: &str, text: &str) -> Result<Vec<MsgField>, SchemaError> {
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.starts_with("---") {
            break;
        }
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let bad = || SchemaError::BadLine {
            type_name: type_name.to_string(),
            line: i + 1,
            text: raw.to_string(),
        };
        let (type_str, rest) = line.split_once(char::is_whitespace).ok_or_else(bad)?;
        let rest = rest.trim_start();
        let name_end = rest
            .find(|c: char| c.is_whitespace() || c == '=')
            .unwrap_or(rest.len());
        let (name, tail) = rest.split_at(name_end);
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(bad());
        }
        let tail = tail.trim_start();
        let is_string = type_str.starts_with("string") || type_str.starts_with("wstring");
        let (constant, default) = if let Some(value) = tail.strip_prefix('=') {
            let value = if is_string {
                value.trim()
            } else {
                strip_comment(value).trim()
            };
            (Some(value.to_string()), None)
        } else {
            let value = if is_string { tail } else { strip_comment(tail) }.trim();
            if value.is_empty() || value.starts_with('#') {
                (None, None)
            } else {
                (None, Some(value.to_string()))
            }
        };
        out.push(MsgField {
            type_str: type_str.to_string(),
            name: name.to_string(),
            constant,
            default,
        });
    }
    Ok(out)
}

fn strip_comment(s: &str) -> &str {
    s.split_once('#').map_or(s, |(a, _)| a)
}

/// Splits a field type into (base type, array suffix), e.g. `float64[36]` → (`float64`,
/// `[36]`), `string<=22[]` → (`string<=22`, `[]`).
fn split_array(type_str: &str) -> (&str, &str) {
    type_str
        .find('[')
        .map_or((type_str, ""), |i| type_str.split_at(i))
}

/// Full name of a non-primitive base type, resolved relative to the package of `owner`.
fn resolve_nested(base: &str, owner: &str) -> Option<String> {
    let bare = base.split("<=").next().unwrap_or(base);
    if PRIMITIVES.contains(&bare) {
        return None;
    }
    if base.contains('/') {
        Some(normalize_type_name(base))
    } else {
        let pkg = owner.split('/').next().unwrap_or(owner);
        Some(format!("{pkg}/msg/{base}"))
    }
}

/// Direct dependencies of a type, in order of first appearance, each once.
fn direct_deps(type_name: &str, text: &str) -> Result<Vec<String>, SchemaError> {
    let mut deps: Vec<String> = Vec::new();
    for field in parse_msg(type_name, text)? {
        if field.constant.is_some() {
            continue;
        }
        let (base, _) = split_array(&field.type_str);
        if let Some(dep) = resolve_nested(base, type_name)
            && !deps.contains(&dep)
        {
            deps.push(dep);
        }
    }
    Ok(deps)
}

/// The `ros2msg` schema text of a known type, as rosbag2 writes it into MCAP.
///
/// # Errors
/// See [`schema_text_with`].
pub fn schema_text(type_name: &str) -> Result<String, SchemaError> {
    schema_text_with(type_name, &|t| definition(t).map(str::to_string))
}

/// The `ros2msg` schema text of `type_name`: its own `.msg` text, then for every
/// dependency (depth first, each once) a newline, a line of 80 `=`, `MSG: pkg/Type` and that
/// type's text. `lookup` gives the `.msg` text of a full type name.
///
/// # Errors
/// [`SchemaError::UnknownType`] if `lookup` lacks a needed type; [`SchemaError::BadLine`]
/// for an unparsable definition.
pub fn schema_text_with(
    type_name: &str,
    lookup: &dyn Fn(&str) -> Option<String>,
) -> Result<String, SchemaError> {
    let (text, order) = with_dependencies(type_name, lookup)?;
    let mut out = text;
    for (dep, dep_text) in order {
        out.push('\n');
        out.push_str(&"=".repeat(80));
        out.push_str("\nMSG: ");
        out.push_str(&short_type_name(&dep));
        out.push('\n');
        out.push_str(&dep_text);
    }
    Ok(out)
}

fn collect_deps(
    owner: &str,
    text: &str,
    lookup: &dyn Fn(&str) -> Option<String>,
    seen: &mut Vec<String>,
    order: &mut Vec<(String, String)>,
) -> Result<(), SchemaError> {
    for dep in direct_deps(owner, text)? {
        if seen.contains(&dep) {
            continue;
        }
        seen.push(dep.clone());
        let dep_text = lookup(&dep).ok_or_else(|| SchemaError::UnknownType {
            missing: dep.clone(),
            used_by: owner.to_string(),
        })?;
        order.push((dep.clone(), dep_text.clone()));
        collect_deps(&dep, &dep_text, lookup, seen, order)?;
    }
    Ok(())
}

#[cfg(test)]
/// Splits a `ros2msg` schema text into (full type name → `.msg` text), the root under
/// `root_type`. Dependencies are the sections after lines of 80 `=` and `MSG: pkg/Type`.
#[must_use]
pub(crate) fn split_schema_text(root_type: &str, schema: &str) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let mut current = normalize_type_name(root_type);
    let mut buf = String::new();
    let mut lines = schema.lines().peekable();
    while let Some(line) = lines.next() {
        if line.len() >= 3
            && line.chars().all(|c| c == '=')
            && let Some(next) = lines.peek()
            && let Some(name) = next.strip_prefix("MSG: ")
        {
            let name = normalize_type_name(name.trim());
            lines.next();
            if buf.ends_with("\n\n") {
                buf.pop();
            }
            out.insert(
                ::std::mem::replace(&mut current, name),
                ::std::mem::take(&mut buf),
            );
            continue;
        }
        buf.push_str(line);
        buf.push('\n');
    }
    out.insert(current, buf);
    out
}

// ---------------------------------------------------------------------------------------
// RIHS01 type hash

/// The `.msg` text of `type_name` and, depth first and each once, the full names and
/// texts of every type it depends on.
fn with_dependencies(
    type_name: &str,
    lookup: &dyn Fn(&str) -> Option<String>,
) -> Result<(String, Vec<(String, String)>), SchemaError> {
    let root = normalize_type_name(type_name);
    let text = lookup(&root).ok_or_else(|| SchemaError::UnknownType {
        missing: root.clone(),
        used_by: root.clone(),
    })?;
    let mut order = Vec::new();
    let mut seen = vec![root.clone()];
    collect_deps(&root, &text, lookup, &mut seen, &mut order)?;
    Ok((text, order))
}

/// The RIHS01 type hash (`RIHS01_<sha256 hex>`) of a known type.
///
/// # Errors
/// See [`type_hash_with`].
pub fn type_hash(type_name: &str) -> Result<String, SchemaError> {
    type_hash_with(type_name, &|t| definition(t).map(str::to_string))
}

/// The RIHS01 type hash, computed as ROS 2 Iron+ does: SHA-256 of the canonical JSON of the
/// type description (fields with type id, capacity, string capacity and nested type name;
/// default values left out; referenced types sorted by name). Constants are not part of it.
///
/// # Errors
/// [`SchemaError`] for an unknown referenced type or an unparsable definition.
pub fn type_hash_with(
    type_name: &str,
    lookup: &dyn Fn(&str) -> Option<String>,
) -> Result<String, SchemaError> {
    let root = normalize_type_name(type_name);
    let (text, mut order) = with_dependencies(&root, lookup)?;
    order.sort_by(|a, b| a.0.cmp(&b.0));
    let mut json = String::from("{\"type_description\": ");
    json.push_str(&type_description_json(&root, &text)?);
    json.push_str(", \"referenced_type_descriptions\": [");
    for (i, (name, dep_text)) in order.iter().enumerate() {
        if i > 0 {
            json.push_str(", ");
        }
        json.push_str(&type_description_json(name, dep_text)?);
    }
    json.push_str("]}");
    let digest = Sha256::digest(json.as_bytes());
    let mut hex = String::with_capacity(64);
    for b in digest {
        hex.push_str(&format!("{b:02x}"));
    }
    Ok(format!("RIHS01_{hex}"))
}

fn json_str(s: &str) -> String {
    serde_json::Value::String(s.to_string()).to_string()
}

fn type_description_json(type_name: &str, text: &str) -> Result<String, SchemaError> {
    let mut fields: Vec<String> = Vec::new();
    for field in parse_msg(type_name, text)? {
        if field.constant.is_some() {
            continue;
        }
        let (base, suffix) = split_array(&field.type_str);
        let (mut id, string_capacity, nested) = match resolve_nested(base, type_name) {
            Some(nested) => (1u32, 0u64, nested),
            None => {
                let (bare, bound) = match base.split_once("<=") {
                    Some((b, n)) => (b, n.parse::<u64>().ok()),
                    None => (base, None),
                };
                let id = match (bare, bound.is_some()) {
                    ("string", true) => 21,
                    ("wstring", true) => 22,
                    ("int8", _) => 2,
                    ("uint8" | "char", _) => 3,
                    ("int16", _) => 4,
                    ("uint16", _) => 5,
                    ("int32", _) => 6,
                    ("uint32", _) => 7,
                    ("int64", _) => 8,
                    ("uint64", _) => 9,
                    ("float32", _) => 10,
                    ("float64", _) => 11,
                    ("bool", _) => 15,
                    ("byte", _) => 16,
                    ("string", _) => 17,
                    ("wstring", _) => 18,
                    _ => 0,
                };
                (id, bound.unwrap_or(0), String::new())
            }
        };
        let inner = suffix.trim_start_matches('[').trim_end_matches(']');
        let capacity = if suffix.is_empty() {
            0
        } else if inner.is_empty() {
            id += 144;
            0
        } else if let Some(n) = inner.strip_prefix("<=") {
            id += 96;
            n.parse::<u64>().unwrap_or(0)
        } else {
            id += 48;
            inner.parse::<u64>().unwrap_or(0)
        };
        fields.push(format!(
            "{{\"name\": {}, \"type\": {{\"type_id\": {id}, \"capacity\": {capacity}, \
             \"string_capacity\": {string_capacity}, \"nested_type_name\": {}}}}}",
            json_str(&field.name),
            json_str(&nested)
        ));
    }
    if fields.is_empty() {
        fields.push(
            "{\"name\": \"structure_needs_at_least_one_member\", \"type\": {\"type_id\": 3, \
             \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}"
                .to_string(),
        );
    }
    Ok(format!(
        "{{\"type_name\": {}, \"fields\": [{}]}}",
        json_str(type_name),
        fields.join(", ")
    ))
}
