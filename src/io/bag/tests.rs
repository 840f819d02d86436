//! Bag tests: write/read round trips, rosbag2 fixtures, damaged files, metadata format.

use std::path::{Path, PathBuf};

use super::*;
use crate::io::msgs::{
    self, Header, InsHealth, RosMsg, Time, Twist, TwistStamped, Vector3, decode_cdr,
    split_schema_text, type_hash_with,
};

mod damage;
mod stream;

fn fixtures() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/fixtures/rosbag2");
    assert!(
        dir.is_dir(),
        "fixture directory {} is missing: clone the repo with shared/ as a sibling",
        dir.display()
    );
    dir
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ins-health-bag-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let p = dir.join(name);
    let _ = std::fs::remove_dir_all(&p);
    let _ = std::fs::remove_file(&p);
    p
}

fn twist(i: u64) -> TwistStamped {
    TwistStamped {
        header: Header {
            stamp: Time::from_nanos(i64::try_from(i).unwrap_or(0)),
            frame_id: "enu".into(),
        },
        twist: Twist {
            linear: Vector3 {
                x: i as f64,
                y: -(i as f64),
                z: 0.5,
            },
            angular: Vector3::default(),
        },
    }
}

const T0: u64 = 1_700_000_000_000_000_000;

/// Writes 200 TwistStamped on /ins/velocity and 20 InsHealth on /ins_health.
fn write_sample(path: &Path, compression: Compression, layout: Layout) -> Summary {
    write_sample_for(path, compression, layout, "jazzy")
}

/// The sample bag as rosbag2 of `ros_distro` writes it.
fn write_sample_for(
    path: &Path,
    compression: Compression,
    layout: Layout,
    ros_distro: &str,
) -> Summary {
    let mut w = BagWriter::create(
        path,
        Options {
            compression,
            layout,
            chunk_size: Some(4096),
            ros_distro: ros_distro.to_string(),
        },
    )
    .expect("create");
    let vel = w
        .add_topic_for::<TwistStamped>("/ins/velocity", &[Qos::default()])
        .expect("topic");
    let health = w
        .add_topic_for::<InsHealth>("/ins_health", &[Qos::default()])
        .expect("topic");
    for i in 0..200u64 {
        let t = T0 + i * 10_000_000;
        w.write_msg(vel, t, t, &twist(t)).expect("write");
        if i % 10 == 9 {
            let h = InsHealth {
                level: InsHealth::OK,
                message: format!("ok {i}"),
                ..InsHealth::default()
            };
            w.write_msg(health, t + 1, t, &h).expect("write");
        }
    }
    w.finish().expect("finish")
}

#[test]
fn write_and_read_every_compression_and_layout() {
    for compression in [Compression::None, Compression::Lz4, Compression::Zstd] {
        for layout in [Layout::Bare, Layout::Rosbag2Dir] {
            let name = format!("rt_{compression:?}_{layout:?}");
            let path = tmp(&if layout == Layout::Bare {
                format!("{name}.mcap")
            } else {
                name.clone()
            });
            let summary = write_sample(&path, compression, layout);
            assert_eq!(summary.metadata.message_count, 220);
            if layout == Layout::Rosbag2Dir {
                assert_eq!(summary.mcap_path, path.join(format!("{name}_0.mcap")));
                assert!(path.join("metadata.yaml").is_file());
            }
            let reader = BagReader::open(&path).expect("open");
            assert!(reader.notes().is_empty(), "{:?}", reader.notes());
            assert_eq!(reader.topics().len(), 2);
            let vel = reader.topic("/ins/velocity").expect("topic");
            assert_eq!(vel.type_name, "geometry_msgs/msg/TwistStamped");
            assert_eq!(vel.message_count, 200);
            assert_eq!(
                vel.schema_text,
                msgs::schema_text(TwistStamped::TYPE_NAME).expect("schema")
            );
            assert_eq!(
                vel.type_hash,
                msgs::type_hash(TwistStamped::TYPE_NAME).expect("hash")
            );
            assert_eq!(
                vel.offered_qos_profiles,
                qos::qos_channel_metadata(&[Qos::default()], 9)
            );
            assert_eq!(reader.topic("/ins_health").expect("t").message_count, 20);
            let msgs = reader.messages();
            assert_eq!(msgs.len(), 220);
            assert!(msgs.windows(2).all(|w| w[0].log_time <= w[1].log_time));
            let first: TwistStamped = decode_cdr(&msgs[0].data).expect("decode");
            assert_eq!(first, twist(T0));
            let h: InsHealth = decode_cdr(
                &msgs
                    .iter()
                    .find(|m| &*m.topic == "/ins_health")
                    .expect("health")
                    .data,
            )
            .expect("decode");
            assert_eq!(h.message, "ok 9");
            assert_eq!(reader.embedded_metadata().len(), 1);
            assert_eq!(
                reader.embedded_metadata()[0],
                summary.metadata.body_yaml("")
            );
            if layout == Layout::Rosbag2Dir {
                let meta = reader.metadata().expect("metadata");
                assert_eq!(meta, &parsed_back(&summary.metadata));
            }
        }
    }
}

/// What parsing the written YAML gives back (QoS come back as text).
fn parsed_back(written: &BagMetadata) -> BagMetadata {
    let mut m = BagMetadata::parse(&written.to_yaml()).expect("parse");
    for t in &mut m.topics {
        t.offered_qos_text.clear();
    }
    let mut w = written.clone();
    for t in &mut w.topics {
        t.offered_qos_profiles.clear();
    }
    assert_eq!(m, w);
    BagMetadata::parse(&written.to_yaml()).expect("parse")
}

#[test]
fn metadata_yaml_format() {
    let path = tmp("meta_fmt");
    let summary = write_sample(&path, Compression::Zstd, Layout::Rosbag2Dir);
    let text = std::fs::read_to_string(path.join("metadata.yaml")).expect("read");
    assert!(text.starts_with("rosbag2_bagfile_information:\n  version: 9\n"));
    for needle in [
        "  storage_identifier: mcap\n",
        "  message_count: 220\n",
        "    - topic_metadata:\n        name: /ins/velocity\n",
        "        type: geometry_msgs/msg/TwistStamped\n",
        "        serialization_format: cdr\n",
        "        offered_qos_profiles:\n          - history: keep_last\n            depth: 10\n            reliability: reliable\n            durability: volatile\n            deadline:\n              sec: 9223372036\n              nsec: 854775807\n",
        "            liveliness: automatic\n",
        "            avoid_ros_namespace_conventions: false\n        type_description_hash: RIHS01_",
        "      message_count: 200\n",
        "  compression_format: \"\"\n  compression_mode: \"\"\n",
        "  relative_file_paths:\n    - meta_fmt_0.mcap\n",
        "  files:\n    - path: meta_fmt_0.mcap\n",
        "  custom_data: ~\n  ros_distro: jazzy\n",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in\n{text}");
    }
    let parsed = BagMetadata::parse(&text).expect("parse");
    assert!(
        parsed.topics[0].offered_qos_text.contains("keep_last"),
        "v9 QoS list is read back: {:?}",
        parsed.topics[0].offered_qos_text
    );
    let fixture = std::fs::read_to_string(fixtures().join("cdr_test/metadata.yaml")).expect("read");
    let parsed = BagMetadata::parse(&fixture).expect("parse fixture");
    assert_eq!(parsed.version, 7);
    assert!(
        parsed.topics[0]
            .offered_qos_text
            .starts_with("- history: 3\n")
    );
    assert_eq!(
        summary.metadata.duration_ns,
        199 * 10_000_000 + 1,
        "duration spans first to last log time"
    );
    assert_eq!(summary.metadata.starting_time_ns, T0);
    // channel metadata QoS text: rosbag2's YAML dump, no trailing newline
    let q = qos::qos_channel_metadata(&[Qos::default()], 9);
    assert_eq!(
        q,
        "- history: keep_last\n  depth: 10\n  reliability: reliable\n  durability: volatile\n  \
         deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    \
         nsec: 854775807\n  liveliness: automatic\n  liveliness_lease_duration:\n    sec: \
         9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
    );
}

/// Humble's reader takes metadata up to version 5 and fails on version 9's QoS list
/// ("bad conversion"): a Humble bag has the QoS profiles as one YAML string with the
/// numeric policies, and none of the later fields (type hashes, custom data, distro).
#[test]
fn humble_bags_carry_version_5_metadata() {
    let path = tmp("meta_humble");
    let summary = write_sample_for(&path, Compression::Zstd, Layout::Rosbag2Dir, "humble");
    assert_eq!(summary.metadata.version, 5);
    let text = std::fs::read_to_string(path.join("metadata.yaml")).expect("read");
    assert!(text.starts_with("rosbag2_bagfile_information:\n  version: 5\n"));
    let numeric = "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:\n    \
                   sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    \
                   nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: \
                   9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false";
    assert_eq!(qos::qos_channel_metadata(&[Qos::default()], 5), numeric);
    let as_string = format!(
        "        offered_qos_profiles: {}\n      message_count: 200\n",
        serde_json::Value::String(numeric.to_string())
    );
    assert!(text.contains(&as_string), "{as_string:?} not in\n{text}");
    for absent in ["type_description_hash", "custom_data", "ros_distro"] {
        assert!(
            !text.contains(absent),
            "{absent} in a version 5 file:\n{text}"
        );
    }
    assert!(text.ends_with("message_count: 220\n"), "{text}");
    // Read back, by us as by any reader of version 5.
    let parsed = BagMetadata::parse(&text).expect("parse");
    assert_eq!(parsed.version, 5);
    assert_eq!(parsed.topics[0].offered_qos_text, numeric);
    assert_eq!(parsed.files.len(), 1);
    let reader = BagReader::open(&path).expect("open");
    assert!(reader.notes().is_empty(), "{:?}", reader.notes());
    let vel = reader.topic("/ins/velocity").expect("topic");
    assert_eq!(vel.offered_qos_profiles, numeric);
    assert_eq!(
        vel.type_hash, "",
        "no topic_type_hash channel metadata before Iron"
    );
    assert_eq!(reader.messages().len(), 220);
    // The default follows the build's wire format.
    assert_eq!(
        super::METADATA_VERSION,
        if cfg!(feature = "humble") && !cfg!(feature = "jazzy") {
            5
        } else {
            9
        }
    );
}

#[test]
fn empty_bag_is_valid() {
    let path = tmp("empty.mcap");
    let mut w = BagWriter::create(
        &path,
        Options {
            layout: Layout::Bare,
            ..Options::default()
        },
    )
    .expect("create");
    w.add_topic_for::<TwistStamped>("/v", &[]).expect("topic");
    let s = w.finish().expect("finish");
    assert_eq!(s.metadata.starting_time_ns, i64::MAX.unsigned_abs());
    let r = BagReader::open(&path).expect("open");
    assert_eq!(r.messages().len(), 0);
    assert_eq!(r.topic("/v").expect("topic").message_count, 0);
}

#[test]
fn topic_conflict_and_unknown_topic() {
    let path = tmp("conflict.mcap");
    let mut w = BagWriter::create(
        &path,
        Options {
            layout: Layout::Bare,
            ..Options::default()
        },
    )
    .expect("create");
    let a = w.add_topic_for::<TwistStamped>("/v", &[]).expect("topic");
    assert_eq!(
        w.add_topic_for::<TwistStamped>("/v", &[]).expect("again"),
        a
    );
    assert!(matches!(
        w.add_topic_for::<InsHealth>("/v", &[]),
        Err(BagError::TopicConflict { .. })
    ));
    assert!(matches!(
        BagWriter::create(tmp("exists").parent().expect("p"), Options::default()),
        Err(BagError::Exists { .. })
    ));
    w.finish().expect("finish");
}

struct Fixture {
    path: &'static str,
    topics: &'static [(&'static str, &'static str, u64)],
    notes: &'static [NoteKind],
}

const FIXTURES: &[Fixture] = &[
    Fixture {
        path: "talker",
        topics: &[
            ("/parameter_events", "rcl_interfaces/msg/ParameterEvent", 0),
            ("/rosout", "rcl_interfaces/msg/Log", 10),
            ("/topic", "std_msgs/msg/String", 10),
        ],
        notes: &[],
    },
    Fixture {
        path: "talker/talker.mcap",
        topics: &[
            ("/parameter_events", "rcl_interfaces/msg/ParameterEvent", 0),
            ("/rosout", "rcl_interfaces/msg/Log", 10),
            ("/topic", "std_msgs/msg/String", 10),
        ],
        notes: &[],
    },
    Fixture {
        path: "cdr_test",
        topics: &[
            ("/array_topic", "test_msgs/msg/Arrays", 4),
            ("/test_topic", "test_msgs/msg/BasicTypes", 3),
        ],
        notes: &[],
    },
    Fixture {
        path: "seek",
        topics: &[("topic1", "test_msgs/msg/BasicTypes", 5)],
        notes: &[NoteKind::TypeNameNormalized],
    },
    Fixture {
        path: "svc",
        topics: &[
            (
                "/events/write_split",
                "rosbag2_interfaces/msg/WriteSplitEvent",
                0,
            ),
            ("/test_topic1", "test_msgs/msg/Strings", 1),
            ("/test_topic2", "test_msgs/msg/Strings", 1),
        ],
        notes: &[NoteKind::ChannelSkipped, NoteKind::ChannelSkipped],
    },
    Fixture {
        path: "only_topics.mcap",
        topics: &[
            (
                "/events/write_split",
                "rosbag2_interfaces/msg/WriteSplitEvent",
                0,
            ),
            ("/parameter_events", "rcl_interfaces/msg/ParameterEvent", 7),
            ("/rosout", "rcl_interfaces/msg/Log", 0),
        ],
        notes: &[],
    },
];

#[test]
fn reads_every_rosbag2_fixture() {
    let dir = fixtures();
    for f in FIXTURES {
        let path = dir.join(f.path);
        let r = BagReader::open(&path).unwrap_or_else(|e| panic!("{}: {e}", f.path));
        let got: Vec<(&str, &str, u64)> = r
            .topics()
            .iter()
            .map(|t| (t.name.as_str(), t.type_name.as_str(), t.message_count))
            .collect();
        assert_eq!(got, f.topics, "{}", f.path);
        let kinds: Vec<NoteKind> = r.notes().iter().map(|n| n.kind).collect();
        assert_eq!(kinds, f.notes, "{}: {:?}", f.path, r.notes());
        let total: u64 = f.topics.iter().map(|t| t.2).sum();
        assert_eq!(r.messages().len() as u64, total, "{}", f.path);
        assert!(
            r.messages()
                .windows(2)
                .all(|w| w[0].log_time <= w[1].log_time)
        );
        // every directory's metadata.yaml parses and agrees on the usable topics
        if let Some(meta) = r.metadata() {
            for (name, ty, count) in f.topics {
                let t = meta
                    .topics
                    .iter()
                    .find(|t| t.name == *name)
                    .unwrap_or_else(|| panic!("{}: {name} not in metadata", f.path));
                assert_eq!(msgs::normalize_type_name(&t.type_name), *ty);
                assert_eq!(t.message_count, *count);
            }
        }
    }
}

#[test]
fn std_msgs_string_fixture_decodes() {
    #[derive(serde::Deserialize)]
    struct RosString {
        data: String,
    }
    let r = BagReader::open(fixtures().join("talker")).expect("open");
    let first = r
        .messages()
        .iter()
        .find(|m| &*m.topic == "/topic")
        .expect("msg");
    let s: RosString = decode_cdr(&first.data).expect("decode");
    assert_eq!(s.data, "Hello, world! 0");
}

#[test]
fn type_hash_matches_rosbag2_for_nested_fixture_types() {
    // Log (constants, nested Time) and ParameterEvent (nested arrays of nested types).
    let r = BagReader::open(fixtures().join("only_topics.mcap")).expect("open");
    let mut checked = 0;
    for t in r.topics() {
        let parts = split_schema_text(&t.type_name, &t.schema_text);
        let hash = type_hash_with(&t.type_name, &|name| parts.get(name).cloned())
            .unwrap_or_else(|e| panic!("{}: {e}", t.name));
        assert_eq!(hash, t.type_hash, "{}", t.type_name);
        checked += 1;
    }
    assert_eq!(checked, 3);
}

#[test]
fn directory_without_metadata_or_with_bad_metadata() {
    let dir = tmp("nometa");
    write_sample(&dir, Compression::Lz4, Layout::Rosbag2Dir);
    std::fs::remove_file(dir.join("metadata.yaml")).expect("rm");
    let r = BagReader::open(&dir).expect("open");
    assert_eq!(r.messages().len(), 220);
    assert_eq!(r.notes()[0].kind, NoteKind::MetadataMissing);

    std::fs::write(
        dir.join("metadata.yaml"),
        "rosbag2_bagfile_information: [oops\n",
    )
    .expect("write");
    let r = BagReader::open(&dir).expect("open");
    assert_eq!(r.messages().len(), 220);
    assert_eq!(r.notes()[0].kind, NoteKind::MetadataUnreadable);

    let empty = tmp("emptydir");
    std::fs::create_dir_all(&empty).expect("mkdir");
    assert!(matches!(
        BagReader::open(&empty),
        Err(BagError::NoMcapFiles { .. })
    ));
}

/// The little-endian u64 at byte `at`.
fn u64_at(bytes: &[u8], at: usize) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&bytes[at..at + 8]);
    u64::from_le_bytes(b)
}
