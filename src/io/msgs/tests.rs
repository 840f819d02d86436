//! Tests of the message module: CDR round trips and known bytes, struct/.msg agreement,
//! schema text, type hashes.

use ::std::fmt::Debug;

use proptest::prelude::*;

use super::introspect::{Shape, shape_of};
use super::*;

mod hashes;

/// The shape a `.msg` definition implies, built from the parsed definitions.
fn expected_shape(type_name: &str) -> Shape {
    let full = normalize_type_name(type_name);
    let text = definition(&full).unwrap_or_else(|| panic!("no definition for {full}"));
    let mut fields = Vec::new();
    for field in parse_msg(&full, text).expect("parse") {
        if field.constant.is_some() {
            continue;
        }
        let (base, suffix) = split_array(&field.type_str);
        let elem = match resolve_nested(base, &full) {
            Some(nested) => expected_shape(&nested),
            None => match base.split("<=").next().unwrap_or(base) {
                "bool" => Shape::Bool,
                "byte" | "uint8" | "char" => Shape::U8,
                "int8" => Shape::I8,
                "uint16" => Shape::U16,
                "int16" => Shape::I16,
                "uint32" => Shape::U32,
                "int32" => Shape::I32,
                "uint64" => Shape::U64,
                "int64" => Shape::I64,
                "float32" => Shape::F32,
                "float64" => Shape::F64,
                "string" => Shape::Str,
                other => panic!("unexpected primitive {other}"),
            },
        };
        let inner = suffix.trim_start_matches('[').trim_end_matches(']');
        let shape = if suffix.is_empty() {
            elem
        } else if inner.is_empty() || inner.starts_with("<=") {
            Shape::Seq(Some(Box::new(elem)))
        } else {
            Shape::Array(inner.parse().expect("array length"), Box::new(elem))
        };
        fields.push((field.name, shape));
    }
    let short = full.rsplit('/').next().unwrap_or(&full).to_string();
    Shape::Struct(short, fields)
}

fn check<T: RosMsg + PartialEq + Debug>(value: &T) {
    // struct == .msg (names, order, types)
    let actual = shape_of(value).expect("shape");
    assert_eq!(actual, expected_shape(T::TYPE_NAME), "{}", T::TYPE_NAME);
    // CDR round trip
    let bytes = encode_cdr(value).expect("encode");
    assert_eq!(&bytes[..4], &CDR_LE_HEADER);
    let back: T = decode_cdr(&bytes).expect("decode");
    assert_eq!(&back, value, "{}", T::TYPE_NAME);
    // every strict prefix is an error, never a panic (except where the tail was padding)
    for cut in 0..bytes.len() {
        let _ = decode_cdr::<T>(&bytes[..cut]);
    }
    // schema text and hash build
    let schema = schema_text(T::TYPE_NAME).expect("schema");
    assert!(schema.starts_with(T::DEFINITION));
    let hash = type_hash(T::TYPE_NAME).expect("hash");
    assert!(hash.starts_with("RIHS01_") && hash.len() == 71);
}

fn header() -> Header {
    Header {
        stamp: Time {
            sec: 1_700_000_000,
            nanosec: 123_456_789,
        },
        frame_id: "enu".into(),
    }
}

fn cov36() -> [f64; 36] {
    ::std::array::from_fn(|i| i as f64 * 0.5 - 3.0)
}

fn sample_health() -> InsHealth {
    InsHealth {
        header: header(),
        level: InsHealth::WARN,
        message: "east: drift model mismatch".into(),
        channels: vec![
            ChannelHealth {
                axis: "east".into(),
                state: [0.1, 1e-5, 2e-4, 3e-7],
                covariance: ::std::array::from_fn(|i| i as f64),
                tau_w: 3600.0,
                tau_w_lo: 1800.0,
                tau_w_hi: 7200.0,
                sigma_w: 4.8e-8,
                sigma_w_lo: 2e-8,
                sigma_w_hi: 9e-8,
                tau_w_nominal: 3600.0,
                sigma_w_nominal: 4.8e-8,
                d_tau_w: 0.0,
                d_sigma_w: 0.0,
                q_w: 1.28e-18,
                q_w_lo: 1e-19,
                q_w_hi: 1e-17,
                glr: 12.5,
                glr_threshold: 10.0,
                nis_block: 1.1,
                nis_threshold: 2.0,
                innovation: 0.02,
                innovation_sigma: 0.05,
                model_mismatch: true,
                output_inconsistent: false,
                param_at_edge: true,
                stale: false,
                level: InsHealth::WARN,
                message: "GLR above threshold".into(),
            },
            ChannelHealth {
                axis: "north".into(),
                ..ChannelHealth::default()
            },
        ],
        inputs: InputCounters {
            ins: InputCount {
                accepted: 1000,
                non_finite: 1,
                duplicate: 2,
                backwards: 3,
                out_of_buffer: 4,
                ins_gap: 5,
                outlier: 6,
                overflow: 7,
                decode_error: 8,
            },
            aid: InputCount {
                accepted: 100,
                ..InputCount::default()
            },
            resets: 1,
            gaps: 2,
            ..InputCounters::default()
        },
        error_model: "coupled".into(),
        azimuth_error: 1e-4,
        azimuth_error_sigma: 2e-4,
        aid_latency_compensated: 0.05,
        aid_latency: 0.1,
        aid_latency_lo: 0.09,
        aid_latency_hi: 0.11,
        attitude_from_imu: true,
        position_from_ins: false,
        coupled_state: (0..13).map(f64::from).collect(),
        coupled_sigma: vec![0.25; 13],
        false_alarms_per_hour: 0.001,
        glr_since_start: vec![3.5, 4.25],
        edge_statistic: vec![0.5, 1.5],
        edge_threshold: 12.0,
        drift_below_box: vec![false, true],
        ..InsHealth::default()
    }
}

/// [`sample_health`] with the unit's fields (a unit ledger on).
fn sample_health_with_unit() -> InsHealth {
    InsHealth {
        unit_flights: vec![7, 6],
        unit_hours: vec![42.5, 36.5],
        unit_tau_w: vec![3000.0, 4000.0],
        unit_tau_w_lo: vec![2000.0, 2500.0],
        unit_tau_w_hi: vec![5000.0, 6000.0],
        unit_sigma_w: vec![4.8e-6, 5.0e-6],
        unit_sigma_w_lo: vec![4.0e-6, 4.1e-6],
        unit_sigma_w_hi: vec![5.5e-6, 6.0e-6],
        unit_q_w: vec![1.5e-14, 1.25e-14],
        unit_q_w_lo: vec![1e-14, 1e-14],
        unit_q_w_hi: vec![2e-14, 2e-14],
        trend_statistic: vec![1.5, 12.5],
        trend_threshold: vec![10.2, 10.2],
        drift_model_changed: vec![false, true],
        ..sample_health()
    }
}

#[test]
fn every_type_matches_its_msg_and_round_trips() {
    let h = header();
    let twist = Twist {
        linear: Vector3 {
            x: 1.0,
            y: -2.0,
            z: 3.5,
        },
        angular: Vector3 {
            x: 0.1,
            y: 0.2,
            z: 0.3,
        },
    };
    let twc = TwistWithCovariance {
        twist,
        covariance: cov36(),
    };
    let pwc = PoseWithCovariance {
        pose: Pose {
            position: Point {
                x: 1.0,
                y: 2.0,
                z: 3.0,
            },
            orientation: Quaternion::default(),
        },
        covariance: cov36(),
    };
    check(&h.stamp);
    check(&h);
    check(&twist.linear);
    check(&pwc.pose.position);
    check(&pwc.pose.orientation);
    check(&pwc.pose);
    check(&pwc);
    check(&twist);
    check(&TwistStamped {
        header: h.clone(),
        twist,
    });
    check(&twc);
    check(&TwistWithCovarianceStamped {
        header: h.clone(),
        twist: twc,
    });
    check(&Vector3Stamped {
        header: h.clone(),
        vector: twist.angular,
    });
    check(&Odometry {
        header: h.clone(),
        child_frame_id: "base_link".into(),
        pose: pwc,
        twist: twc,
    });
    let kv = KeyValue {
        key: "tau_w".into(),
        value: "3600".into(),
    };
    check(&kv);
    let status = DiagnosticStatus {
        level: DiagnosticStatus::ERROR,
        name: "ins_health: east".into(),
        message: "drift".into(),
        hardware_id: "ins0".into(),
        values: vec![kv],
    };
    check(&status);
    check(&DiagnosticArray {
        header: h.clone(),
        status: vec![status],
    });
    let health = sample_health_with_unit();
    check(&health.channels[0]);
    check(&health.inputs.ins);
    check(&health.inputs);
    check(&health);
    let truth = SimTruth {
        header: h,
        channels: vec![ChannelTruth {
            axis: "east".into(),
            state: [1.0, 2.0, 3.0, 4.0],
            tau_w: 3600.0,
            sigma_w: 1e-7,
        }],
        coupled_state: vec![0.5; 13],
        aid_latency: 0.1,
    };
    check(&truth.channels[0]);
    check(&truth);
    let nominal = NominalEstimate {
        header: truth.header.clone(),
        channels: vec![NominalChannel {
            axis: "east".into(),
            state: [1.0, 2.0, 3.0, 4.0],
            covariance: [0.5; 16],
            innovation: 0.1,
            innovation_sigma: 0.2,
            tau_w: 360.0,
            sigma_w: 1e-8,
        }],
    };
    check(&nominal.channels[0]);
    check(&nominal);
}

#[test]
fn known_types_cover_every_struct_and_msg_file() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/msg/msg");
    let mut files: Vec<String> = ::std::fs::read_dir(dir)
        .expect("msg/msg")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".msg"))
        .collect();
    files.sort();
    for file in &files {
        let stem = file.trim_end_matches(".msg");
        let name = format!("ins_health_msgs/msg/{stem}");
        let text = ::std::fs::read_to_string(format!("{dir}/{file}")).expect("read");
        assert_eq!(definition(&name), Some(text.as_str()), "{name}");
    }
    assert_eq!(files.len(), 8);
}

#[test]
fn twist_stamped_known_bytes() {
    let msg = TwistStamped {
        header: Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "map".into(),
        },
        twist: Twist {
            linear: Vector3 {
                x: 1.0,
                y: 2.0,
                z: 3.0,
            },
            angular: Vector3::default(),
        },
    };
    let mut expected: Vec<u8> = vec![0, 1, 0, 0]; // CDR_LE encapsulation
    expected.extend_from_slice(&[1, 0, 0, 0]); // sec (offset 0)
    expected.extend_from_slice(&[2, 0, 0, 0]); // nanosec (4)
    expected.extend_from_slice(&[4, 0, 0, 0]); // frame_id length incl. NUL (8)
    expected.extend_from_slice(b"map\0"); // (12..16)
    // offset 16 is 8-aligned: no padding before the first double
    for v in [1.0f64, 2.0, 3.0, 0.0, 0.0, 0.0] {
        expected.extend_from_slice(&v.to_le_bytes());
    }
    assert_eq!(encode_cdr(&msg).expect("encode"), expected);

    // frame_id "ab": 3 bytes + NUL → offset 15, pad 1 to 16? no: 12+3=15, pad to 16.
    let msg2 = TwistStamped {
        header: Header {
            frame_id: "ab".into(),
            ..msg.header.clone()
        },
        ..msg.clone()
    };
    let bytes = encode_cdr(&msg2).expect("encode");
    assert_eq!(&bytes[4 + 12..4 + 15], b"ab\0");
    assert_eq!(bytes[4 + 15], 0, "padding to 8-byte alignment");
    assert_eq!(&bytes[4 + 16..4 + 24], &1.0f64.to_le_bytes());

    // frame_id "abcd": 12+4+5=21 → padded to 24
    let msg3 = TwistStamped {
        header: Header {
            frame_id: "abcd".into(),
            ..msg.header.clone()
        },
        ..msg.clone()
    };
    let bytes = encode_cdr(&msg3).expect("encode");
    assert_eq!(bytes.len(), 4 + 24 + 48);
    assert_eq!(&bytes[4 + 24..4 + 32], &1.0f64.to_le_bytes());
    assert_eq!(decode_cdr::<TwistStamped>(&bytes).expect("decode"), msg3);

    // the same message in big-endian CDR decodes too
    let mut be: Vec<u8> = vec![0, 0, 0, 0];
    be.extend_from_slice(&1i32.to_be_bytes());
    be.extend_from_slice(&2u32.to_be_bytes());
    be.extend_from_slice(&4u32.to_be_bytes());
    be.extend_from_slice(b"map\0");
    for v in [1.0f64, 2.0, 3.0, 0.0, 0.0, 0.0] {
        be.extend_from_slice(&v.to_be_bytes());
    }
    assert_eq!(decode_cdr::<TwistStamped>(&be).expect("decode BE"), msg);
}

#[test]
fn fixed_arrays_have_no_length_prefix() {
    let twc = TwistWithCovariance {
        twist: Twist::default(),
        covariance: cov36(),
    };
    let bytes = encode_cdr(&twc).expect("encode");
    assert_eq!(bytes.len(), 4 + 6 * 8 + 36 * 8);
    let ch = ChannelTruth {
        axis: String::new(), // 4 (len) + 1 (NUL) = 5, pad to 8
        state: [1.0; 4],
        tau_w: 2.0,
        sigma_w: 3.0,
    };
    let bytes = encode_cdr(&ch).expect("encode");
    assert_eq!(bytes.len(), 4 + 8 + 4 * 8 + 16);
    assert_eq!(&bytes[4 + 8..4 + 16], &1.0f64.to_le_bytes());
}

#[test]
fn bad_headers_are_typed_errors() {
    assert!(matches!(
        decode_cdr::<Time>(&[0, 1]),
        Err(CdrError::TooShort { len: 2 })
    ));
    assert!(matches!(
        decode_cdr::<Time>(&[0, 3, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8]),
        Err(CdrError::UnsupportedEncapsulation { id: 3 })
    ));
    assert!(matches!(
        decode_cdr::<Time>(&[0, 1, 0, 0, 1, 2]),
        Err(CdrError::Decode { .. })
    ));
    // bool other than 0/1
    let mut bytes = encode_cdr(&sample_health().channels[0]).expect("encode");
    let pos = bytes.len() - 4 - 1 - 4 - 1 - 20 - 4; // not exact: just corrupt many bytes
    for b in bytes.iter_mut().skip(pos) {
        *b = 0xff;
    }
    assert!(decode_cdr::<ChannelHealth>(&bytes).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    #[test]
    fn arbitrary_bytes_never_panic(body in proptest::collection::vec(any::<u8>(), 0..400), le in any::<bool>()) {
        let mut bytes = vec![0, u8::from(le), 0, 0];
        bytes.extend_from_slice(&body);
        let _ = decode_cdr::<InsHealth>(&bytes);
        let _ = decode_cdr::<SimTruth>(&bytes);
        let _ = decode_cdr::<Odometry>(&bytes);
        let _ = decode_cdr::<DiagnosticArray>(&bytes);
        let _ = decode_cdr::<TwistWithCovarianceStamped>(&bytes);
        let _ = decode_cdr::<Vector3Stamped>(&bytes);
        let _ = decode_cdr::<TwistStamped>(&bytes);
    }

    #[test]
    fn corrupted_health_never_panics(idx in 0usize..600, val in any::<u8>()) {
        let mut bytes = encode_cdr(&sample_health()).expect("encode");
        let n = bytes.len();
        bytes[idx % n] = val;
        let _ = decode_cdr::<InsHealth>(&bytes);
    }
}

#[test]
fn schema_text_format() {
    let text = schema_text("nav_msgs/msg/Odometry").expect("schema");
    let sep = "=".repeat(80);
    let msg_lines: Vec<&str> = text.lines().filter(|l| l.starts_with("MSG: ")).collect();
    assert_eq!(
        msg_lines,
        [
            "MSG: std_msgs/Header",
            "MSG: builtin_interfaces/Time",
            "MSG: geometry_msgs/PoseWithCovariance",
            "MSG: geometry_msgs/Pose",
            "MSG: geometry_msgs/Point",
            "MSG: geometry_msgs/Quaternion",
            "MSG: geometry_msgs/TwistWithCovariance",
            "MSG: geometry_msgs/Twist",
            "MSG: geometry_msgs/Vector3",
        ]
    );
    // every MSG: line follows a line of exactly 80 '=' that follows a blank line
    let lines: Vec<&str> = text.lines().collect();
    for (i, l) in lines.iter().enumerate() {
        if l.starts_with("MSG: ") {
            assert_eq!(lines[i - 1], sep);
            assert_eq!(lines[i - 2], "");
        }
        if l.starts_with('=') {
            assert_eq!(*l, sep);
        }
    }
    assert!(text.starts_with(ODOMETRY_DEF_START));
    // round trip through the splitter
    let parts = split_schema_text("nav_msgs/msg/Odometry", &text);
    assert_eq!(parts.len(), 10);
    for (name, def) in &parts {
        assert_eq!(Some(def.as_str()), definition(name), "{name}");
    }

    // a custom type: InsHealth → Header, Time, ChannelHealth, InputCounters, InputCount
    let text = schema_text("ins_health_msgs/msg/InsHealth").expect("schema");
    let msg_lines: Vec<&str> = text.lines().filter(|l| l.starts_with("MSG: ")).collect();
    assert_eq!(
        msg_lines,
        [
            "MSG: std_msgs/Header",
            "MSG: builtin_interfaces/Time",
            "MSG: ins_health_msgs/ChannelHealth",
            "MSG: ins_health_msgs/InputCounters",
            "MSG: ins_health_msgs/InputCount",
        ]
    );
    assert!(matches!(
        schema_text("foo_msgs/msg/Nope"),
        Err(SchemaError::UnknownType { .. })
    ));
}

const ODOMETRY_DEF_START: &str = "std_msgs/Header header\nstring child_frame_id\n";

#[test]
fn parse_msg_constants_defaults_and_bounds() {
    let fields = parse_msg(
        "t/msg/T",
        "# c\nuint8 OK=0 # ok\nstring S=\"a # b\"\nstring<=22 s \"x\"\nfloat64[3] v [1, 2, 3]\nint32 x # y\n",
    )
    .expect("parse");
    assert_eq!(fields.len(), 5);
    assert_eq!(fields[0].constant.as_deref(), Some("0"));
    assert_eq!(fields[1].constant.as_deref(), Some("\"a # b\""));
    assert_eq!(fields[2].default.as_deref(), Some("\"x\""));
    assert_eq!(fields[3].default.as_deref(), Some("[1, 2, 3]"));
    assert_eq!(fields[4].default, None);
    assert!(parse_msg("t/msg/T", "justonetoken\n").is_err());
}

/// Bags written before the coupled model's fields were appended still read: the old
/// layout is a prefix of the new one, and `from_cdr` fills the new fields in.
#[test]
fn older_layouts_still_decode() {
    let now = sample_health();
    let bytes = encode_cdr(&now).expect("encode");
    assert_eq!(InsHealth::from_cdr(&bytes).expect("current"), now);
    // The 0.1 layout: up to inputs.gaps (the IMU and position counters and the
    // coupled fields cut off).
    let old = InsHealth {
        inputs: InputCounters {
            imu: InputCount::default(),
            position: InputCount::default(),
            ..now.inputs
        },
        error_model: "paper".into(),
        ..InsHealth {
            header: now.header.clone(),
            level: now.level,
            message: now.message.clone(),
            channels: now.channels.clone(),
            ..InsHealth::default()
        }
    };
    // The 0.1 layout written as 0.1 wrote it: the fields up to inputs.gaps.
    #[derive(serde::Serialize)]
    struct CountersV1 {
        ins: InputCount,
        aid: InputCount,
        resets: u64,
        gaps: u64,
    }
    #[derive(serde::Serialize)]
    struct HealthV1<'a> {
        header: &'a Header,
        level: u8,
        message: &'a str,
        channels: &'a [ChannelHealth],
        inputs: CountersV1,
    }
    let v1 = encode_cdr(&HealthV1 {
        header: &old.header,
        level: old.level,
        message: &old.message,
        channels: &old.channels,
        inputs: CountersV1 {
            ins: old.inputs.ins,
            aid: old.inputs.aid,
            resets: old.inputs.resets,
            gaps: old.inputs.gaps,
        },
    })
    .expect("encode 0.1");
    let full = encode_cdr(&old).expect("encode");
    assert!(full.starts_with(&v1), "the current layout extends 0.1's");
    let v1 = &v1[..];
    assert!(decode_cdr::<InsHealth>(v1).is_err());
    assert_eq!(InsHealth::from_cdr(v1).expect("0.1 layout"), old);
    assert!(InsHealth::from_cdr(&v1[..v1.len() - 1]).is_err());

    // The layout before the unit's fields: the current one without its 14 sequences
    // (empty: 4 zero bytes each) and their alignment, i.e. up to drift_below_box's last
    // element (true, a 1).
    let bytes = encode_cdr(&now).expect("encode");
    let end = bytes
        .iter()
        .rposition(|&b| b != 0)
        .expect("a non-zero byte")
        + 1;
    assert!(bytes.len() - end >= 14 * 4);
    let v2 = &bytes[..end];
    assert!(decode_cdr::<InsHealth>(v2).is_err());
    assert_eq!(InsHealth::from_cdr(v2).expect("0.3 layout"), now);
    // A message cut inside the unit's fields is not that layout.
    let with_unit = encode_cdr(&sample_health_with_unit()).expect("encode");
    assert_eq!(
        InsHealth::from_cdr(&with_unit).expect("current"),
        sample_health_with_unit()
    );
    for cut in [end + 4, end + 12, with_unit.len() - 1] {
        assert!(
            InsHealth::from_cdr(&with_unit[..cut]).is_err(),
            "cut at {cut}"
        );
    }
}
