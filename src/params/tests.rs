//! Tests of the parameters-file loader, overrides and validation.

use std::path::{Path, PathBuf};

use super::table::format_f64;
use super::*;
use crate::estimation::units::{DEG_PER_HOUR, MILLI_G, MILLIRAD};

const FILE: &str = "config/test.yaml";

fn load(text: &str) -> Result<Params, ParamError> {
    Params::from_yaml_str(text, FILE, "ins_health")
}

/// A block naming the node, where an unknown key is an error.
fn block(body: &str) -> String {
    let mut s = String::from("ins_health:\n  ros__parameters:\n");
    for line in body.lines() {
        s.push_str("    ");
        s.push_str(line);
        s.push('\n');
    }
    s
}

fn err(text: &str) -> (ParamError, String) {
    match load(text) {
        Ok(p) => panic!("expected an error, loaded {p:?}"),
        Err(e) => {
            let msg = e.to_string();
            (e, msg)
        }
    }
}

fn shipped(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("config")
        .join(name)
}

#[test]
fn defaults_are_valid() {
    Params::default().validate().unwrap();
}

#[test]
fn table_covers_every_field_once() {
    let json = serde_json::to_value(Params::default()).unwrap();
    let mut fields: Vec<String> = ["estimator", "io"]
        .iter()
        .flat_map(|g| json[g].as_object().unwrap().keys().cloned())
        .collect();
    let mut keys: Vec<String> = parameter_table().iter().map(|i| i.key.to_owned()).collect();
    fields.sort();
    keys.sort();
    assert_eq!(fields, keys);
}

#[test]
fn flat_keys_and_integer_for_float() {
    let p = load(&block("aid_timeout: 3\ntau_w_cells: 5\nuse_sim_time: true")).unwrap();
    assert_eq!(p.estimator.aid_timeout, 3.0);
    assert_eq!(p.estimator.tau_w_cells, 5);
    assert!(p.io.use_sim_time);
}

#[test]
fn suffix_forms_convert_exactly() {
    let p = load(&block(
        "sigma_w_nominal_deg_h: 0.01\naccel_sigma_mg: 0.5\ninitial_tilt_sigma_mrad: 2\n\
         sigma_w_min_deg_h: 0.002\nsigma_w_max_deg_h: 20",
    ))
    .unwrap();
    assert_eq!(p.estimator.sigma_w_nominal, 0.01 * DEG_PER_HOUR);
    assert_eq!(
        p.estimator.sigma_w_nominal,
        0.01 * std::f64::consts::PI / 180.0 / 3600.0
    );
    assert_eq!(p.estimator.accel_sigma, 0.5 * MILLI_G);
    assert_eq!(p.estimator.initial_tilt_sigma, 2.0 * MILLIRAD);
    assert_eq!(p.estimator.sigma_w_min, 0.002 * DEG_PER_HOUR);
    assert_eq!(p.estimator.sigma_w_max, 20.0 * DEG_PER_HOUR);
}

#[test]
fn ranged_suffix_forms_are_checked_in_their_own_unit() {
    // The range of site_latitude is +-pi/2 rad; in degrees it is +-90.
    let p = load(&block("site_latitude_deg: 55.0")).unwrap();
    assert_eq!(
        p.estimator.site_latitude,
        Some(55.0 * std::f64::consts::PI / 180.0)
    );
    let p = load(&block("site_latitude_deg: -90")).unwrap();
    assert_eq!(
        p.estimator.site_latitude,
        Some(-std::f64::consts::FRAC_PI_2)
    );
    let (e, msg) = err(&block("site_latitude_deg: 91.0"));
    assert!(matches!(e, ParamError::InvalidValue { .. }), "{msg}");
    assert!(
        msg.contains("'site_latitude_deg'") || msg.contains("'site_latitude'"),
        "{msg}"
    );
    assert!(msg.contains("deg") && msg.contains("90"), "{msg}");
    let (_, msg) = err(&block("site_latitude: 2.0"));
    assert!(msg.contains("1.5707963267948966] rad, got 2"), "{msg}");
}

#[test]
fn suffix_only_where_documented() {
    let (e, msg) = err(&block("tau_w_min_deg_h: 1.0"));
    assert!(matches!(e, ParamError::UnknownKey { .. }), "{msg}");
    assert!(
        msg.contains("tau_w_min_deg_h") && msg.contains(FILE),
        "{msg}"
    );
}

#[test]
fn both_forms_is_an_error() {
    let (e, msg) = err(&block(
        "sigma_w_nominal: 1.0e-6\nsigma_w_nominal_deg_h: 1.0",
    ));
    assert!(matches!(e, ParamError::Conflict { .. }), "{msg}");
    assert!(msg.contains("sigma_w_nominal_deg_h"), "{msg}");
    assert!(msg.contains("'sigma_w_nominal'"), "{msg}");
    assert!(msg.contains(FILE), "{msg}");
}

#[test]
fn unknown_key_with_suggestion_and_line() {
    let (e, msg) = err(&block("aid_timeout: 1.0\ntau_w_mni: 5.0"));
    match &e {
        ParamError::UnknownKey { suggestion, .. } => {
            assert_eq!(suggestion.as_deref(), Some("tau_w_min"));
        }
        other => panic!("{other:?}"),
    }
    assert!(
        msg.contains("'tau_w_mni'") && msg.contains("tau_w_min"),
        "{msg}"
    );
    assert!(msg.contains("config/test.yaml:4:5"), "{msg}");
    let (_, msg) = err(&block("zzzzzzzzzz: 1"));
    assert!(!msg.contains("did you mean"), "{msg}");
}

#[test]
fn nested_maps_flatten_with_dots() {
    let (e, msg) = err(&block("bank:\n  tau_w_min: 5.0"));
    match &e {
        ParamError::UnknownKey {
            key, suggestion, ..
        } => {
            assert_eq!(key, "bank.tau_w_min");
            assert_eq!(suggestion.as_deref(), Some("tau_w_min"));
        }
        other => panic!("{other:?}"),
    }
    assert!(msg.contains(FILE), "{msg}");
}

#[test]
fn wrong_types() {
    for (body, key, expected) in [
        ("tau_w_cells: 13.0", "tau_w_cells", "integer"),
        ("aid_timeout: \"2\"", "aid_timeout", "number"),
        ("use_sim_time: 1", "use_sim_time", "boolean"),
        ("ins_topic: 5", "ins_topic", "string"),
        ("gravity: [9.8]", "gravity", "number"),
    ] {
        let (e, msg) = err(&block(body));
        assert!(matches!(e, ParamError::WrongType { .. }), "{msg}");
        assert!(msg.contains(&format!("'{key}'")), "{msg}");
        assert!(msg.contains(expected) && msg.contains("found"), "{msg}");
        assert!(msg.contains(FILE), "{msg}");
    }
}

#[test]
fn impossible_values() {
    for (body, key) in [
        ("tau_w_min: -5", "tau_w_min"),
        ("gravity: 0.0", "gravity"),
        ("earth_radius: .nan", "earth_radius"),
        ("forgetting_time: .inf", "forgetting_time"),
        ("tau_w_cells: 1", "tau_w_cells"),
        ("sigma_w_cells: 201", "sigma_w_cells"),
        ("nis_blocks: 0", "nis_blocks"),
        ("nis_raise_count: -1", "nis_raise_count"),
        ("max_pending_aid: 100001", "max_pending_aid"),
        ("weight_floor: 1.0", "weight_floor"),
        ("gain_freeze_tolerance: -1.0e-3", "gain_freeze_tolerance"),
        ("diagnostics_period: 0", "diagnostics_period"),
        ("ins_topic: \"\"", "ins_topic"),
        ("aid_topic: \"1abc\"", "aid_topic"),
        ("aid_topic: \"a b\"", "aid_topic"),
        ("aid_topic: \"a//b\"", "aid_topic"),
        ("ins_frame: xyz", "ins_frame"),
        ("aid_type: \"sensor_msgs/msg/Imu\"", "aid_type"),
        // Cross-parameter rules.
        ("tau_w_min: 40000.0", "tau_w_min"),
        ("sigma_w_min_deg_h: 10.0", "sigma_w_min"),
        ("nis_clear_threshold: 60.0", "nis_clear_threshold"),
        ("ins_max_gap: 3.0", "ins_max_gap"),
    ] {
        let (e, msg) = err(&block(body));
        assert!(
            matches!(e, ParamError::InvalidValue { .. }),
            "{body}: {msg}"
        );
        assert!(msg.contains(&format!("'{key}'")), "{msg}");
        assert!(msg.contains(FILE), "{msg}");
    }
    let (_, msg) = err(&block("tau_w_min: -5"));
    assert!(
        msg.contains("must be a finite number > 0 s, got -5"),
        "{msg}"
    );
    let (_, msg) = err(&block("sigma_w_nominal_deg_h: -1"));
    assert!(msg.contains("deg/h, got -1"), "{msg}");
}

#[test]
fn nominal_outside_box_is_allowed() {
    let p = load(&block("sigma_w_nominal_deg_h: 100.0\ntau_w_nominal: 10.0")).unwrap();
    assert_eq!(p.estimator.tau_w_nominal, 10.0);
}

#[test]
fn enums() {
    let p = load(&block(
        "ins_frame: NED\naid_frame: enu\nins_type: nav_msgs/Odometry\n\
         aid_type: geometry_msgs/msg/TwistWithCovarianceStamped",
    ))
    .unwrap();
    assert_eq!(p.io.ins_frame, Frame::Ned);
    assert_eq!(p.io.aid_frame, Frame::Enu);
    assert_eq!(p.io.ins_type, VelocityMsgType::Odometry);
    assert_eq!(p.io.aid_type, VelocityMsgType::TwistWithCovarianceStamped);
    for t in VelocityMsgType::ALL {
        assert_eq!(VelocityMsgType::parse(t.ros_name()), Some(t));
    }
}

#[test]
fn syntax_error_has_line_and_file() {
    let (e, msg) = err("/**:\n  ros__parameters:\n    a: [1\n");
    match e {
        ParamError::Syntax { line, column, .. } => {
            assert!(line.is_some() && column.is_some());
        }
        other => panic!("{other:?}"),
    }
    assert!(msg.contains(FILE) && msg.contains("line"), "{msg}");
}

#[test]
fn duplicate_yaml_key_is_an_error() {
    let (_, msg) = err(&block("aid_timeout: 1.0\naid_timeout: 2.0"));
    assert!(msg.contains(FILE) && msg.contains("aid_timeout"), "{msg}");
}

#[test]
fn unreadable_file() {
    let path = Path::new("config/does_not_exist.yaml");
    let e = Params::from_yaml_file(path, "ins_health").unwrap_err();
    assert!(matches!(e, ParamError::Read { .. }));
    assert!(e.to_string().contains("config/does_not_exist.yaml"), "{e}");
}

#[test]
fn no_block_for_node() {
    // rclcpp: a shared file without our block applies nothing and is no error.
    let p = load("other_node:\n  ros__parameters:\n    aid_timeout: 1.0\n").unwrap();
    assert_eq!(p, Params::default());
    assert_eq!(load("").unwrap(), Params::default());
    let (e, msg) = err("ins_health:\n  aid_timeout: 1.0\n");
    assert!(matches!(e, ParamError::Structure { .. }), "{msg}");
    assert!(msg.contains("aid_timeout") && msg.contains(FILE), "{msg}");
}

/// Under `/**` (a block for every node of a launch) keys we do not declare are
/// someone else's: ignored. Under our own name an unknown key is a typo: an error with
/// a suggestion. `qos_overrides.*` are ignored in both.
#[test]
fn wildcard_blocks_ignore_unknown_keys_own_block_does_not() {
    let shared = "/**:\n  ros__parameters:\n    aid_timeout: 3.0\n    other_nodes_rate: 5\n    \
                  qos_overrides:\n      /diagnostics:\n        publisher:\n          depth: 20\n";
    let p = load(shared).unwrap();
    assert_eq!(p.estimator.aid_timeout, 3.0);
    let star = "/*:\n  ros__parameters:\n    aid_timout: 3.0\n";
    assert_eq!(load(star).unwrap(), Params::default());
    let own = "ins_health:\n  ros__parameters:\n    aid_timout: 3.0\n";
    let (e, msg) = err(own);
    match &e {
        ParamError::UnknownKey { suggestion, .. } => {
            assert_eq!(suggestion.as_deref(), Some("aid_timeout"));
        }
        other => panic!("{other:?}"),
    }
    assert!(msg.contains("config/test.yaml:3:5"), "{msg}");
    let own_qos = "/**/ins_health:\n  ros__parameters:\n    qos_overrides.x.depth: 3\n";
    assert_eq!(load(own_qos).unwrap(), Params::default());
    // A wrong value is an error wherever it is.
    let (e, _) = err("/**:\n  ros__parameters:\n    aid_timeout: -1.0\n");
    assert!(matches!(e, ParamError::InvalidValue { .. }));
}

#[test]
fn node_name_patterns() {
    assert!(node_name_matches("ins_health", "/ins_health"));
    assert!(node_name_matches("/ins_health", "/ins_health"));
    assert!(!node_name_matches("ins_health", "/robot/ins_health"));
    assert!(node_name_matches("/robot/ins_health", "/robot/ins_health"));
    assert!(node_name_matches("/**", "/robot/ins_health"));
    assert!(node_name_matches("/**/ins_health", "/robot/ins_health"));
    assert!(!node_name_matches("other", "/ins_health"));
}

#[test]
fn other_nodes_are_ignored() {
    let text = "other:\n  ros__parameters:\n    bogus_key: 1\n\
                ins_health:\n  ros__parameters:\n    aid_timeout: 4.0\n";
    assert_eq!(load(text).unwrap().estimator.aid_timeout, 4.0);
}

#[test]
fn wildcard_then_node_specific() {
    // The node block comes first in the file but still overrides the wildcard.
    let text = "ins_health:\n  ros__parameters:\n    aid_timeout: 4.0\n\
                /**:\n  ros__parameters:\n    aid_timeout: 9.0\n    tau_w_cells: 7\n";
    let p = load(text).unwrap();
    assert_eq!(p.estimator.aid_timeout, 4.0);
    assert_eq!(p.estimator.tau_w_cells, 7);
}

#[test]
fn namespaced_node_names() {
    let text = "/**:\n  ros__parameters:\n    aid_timeout: 9.0\n\
                /ns/ins_health:\n  ros__parameters:\n    aid_timeout: 5.0\n\
                /ins_health:\n  ros__parameters:\n    aid_timeout: 6.0\n";
    let p = Params::from_yaml_str(text, FILE, "/ns/ins_health").unwrap();
    assert_eq!(p.estimator.aid_timeout, 5.0);
    let p = Params::from_yaml_str(text, FILE, "/ins_health").unwrap();
    assert_eq!(p.estimator.aid_timeout, 6.0);
    let p = Params::from_yaml_str(text, FILE, "/other/ins_health").unwrap();
    assert_eq!(p.estimator.aid_timeout, 9.0);
    // Nested namespace maps, and rcl wildcards within a name.
    let nested = "ns:\n  ins_health:\n    ros__parameters:\n      aid_timeout: 7.0\n";
    let p = Params::from_yaml_str(nested, FILE, "/ns/ins_health").unwrap();
    assert_eq!(p.estimator.aid_timeout, 7.0);
    let p = Params::from_yaml_str(nested, FILE, "ins_health").unwrap();
    assert_eq!(p, Params::default());
    let star = "/**/ins_health:\n  ros__parameters:\n    aid_timeout: 8.0\n";
    let p = Params::from_yaml_str(star, FILE, "/a/b/ins_health").unwrap();
    assert_eq!(p.estimator.aid_timeout, 8.0);
    let p = Params::from_yaml_str(star, FILE, "ins_health").unwrap();
    assert_eq!(p.estimator.aid_timeout, 8.0);
}

#[test]
fn overrides() {
    let mut p = Params::default();
    p.apply_override("aid_timeout", "3", "-p").unwrap();
    p.apply_override("ins_frame", "ned", "-p").unwrap();
    p.apply_override("hardware_id", "\"imu 7\"", "-p").unwrap();
    p.apply_override("use_sim_time", "true", "-p").unwrap();
    p.apply_override("sigma_w_nominal_deg_h", "0.01", "-p")
        .unwrap();
    assert_eq!(p.estimator.aid_timeout, 3.0);
    assert_eq!(p.io.ins_frame, Frame::Ned);
    assert_eq!(p.io.hardware_id, "imu 7");
    assert!(p.io.use_sim_time);
    assert_eq!(p.estimator.sigma_w_nominal, 0.01 * DEG_PER_HOUR);
    for (key, value, variant) in [
        ("tau_w_mn", "1.0", "unknown"),
        ("tau_w_cells", "2.5", "type"),
        ("tau_w_min", "-1", "invalid"),
        ("aid_timeout", "[1", "syntax"),
    ] {
        let before = p.clone();
        let e = p.apply_override(key, value, "command line").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(key) && msg.contains("command line"), "{msg}");
        let ok = match variant {
            "unknown" => matches!(e, ParamError::UnknownKey { .. }),
            "type" => matches!(e, ParamError::WrongType { .. }),
            "invalid" => matches!(e, ParamError::InvalidValue { .. }),
            _ => matches!(e, ParamError::Syntax { .. }),
        };
        assert!(ok, "{msg}");
        assert_eq!(p, before, "a failed override leaves the params unchanged");
    }
    // Cross-parameter rules are checked by validate, after all overrides.
    p.apply_override("tau_w_min", "50000", "-p").unwrap();
    let e = p.validate().unwrap_err();
    assert_eq!(e.key(), Some("tau_w_min"));
    p.apply_override("tau_w_max", "60000", "-p").unwrap();
    p.validate().unwrap();
}

#[test]
fn round_trip() {
    let mut p = Params::default();
    p.estimator.sigma_w_nominal = 0.01 * DEG_PER_HOUR;
    p.estimator.tau_w_nominal = 360.0;
    p.estimator.weight_floor = 1e-300;
    p.estimator.gain_freeze_tolerance = 0.0;
    p.estimator.earth_radius = 6.378137e6;
    p.io.aid_type = VelocityMsgType::Odometry;
    p.io.aid_frame = Frame::Ned;
    p.io.hardware_id = "a \"quoted\" \\ id: #1".into();
    p.io.ins_topic = "/ins/velocity".into();
    p.io.use_sim_time = true;
    for params in [Params::default(), p] {
        let text = params.to_ros_yaml();
        let back = Params::from_yaml_str(&text, "generated.yaml", "ins_health")
            .unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(back, params, "{text}");
        for info in parameter_table() {
            // Set, or (unset) commented out.
            let named = |k: &str| {
                text.contains(&format!("    {k}: ")) || text.contains(&format!("    # {k}: "))
            };
            assert!(
                named(info.key) || info.alt_key.as_ref().is_some_and(|a| named(a)),
                "{}",
                info.key
            );
        }
    }
}

#[test]
fn float_format_always_has_a_point() {
    assert_eq!(format_f64(1e-12), "1.0e-12");
    assert_eq!(format_f64(2.0), "2.0");
    assert_eq!(format_f64(6.371e6), "6371000.0");
    assert_eq!(format_f64(0.5), "0.5");
}

#[test]
fn topic_names() {
    for ok in [
        "ins/velocity",
        "/ins/velocity",
        "~/vel",
        "~",
        "a_1/b2",
        "_x",
    ] {
        names::check_topic(ok).unwrap_or_else(|e| panic!("{ok}: {e}"));
    }
    for bad in [
        "", "1a", "a/1b", "a//b", "a/", "a b", "a~", "~a", "a-b", "a__b", "/", "~/", "{node}/x",
    ] {
        assert!(names::check_topic(bad).is_err(), "{bad}");
    }
}

#[test]
fn shipped_default_file_is_complete_and_loads_to_defaults() {
    let path = shipped("ins_health.yaml");
    let text = std::fs::read_to_string(&path).unwrap();
    for info in parameter_table() {
        // Set, or (unset) commented out.
        let mentioned = |key: &str| {
            text.contains(&format!("    {key}: ")) || text.contains(&format!("    # {key}: "))
        };
        let mentioned =
            mentioned(info.key) || info.alt_key.as_ref().is_some_and(|alt| mentioned(alt));
        assert!(
            mentioned,
            "config/ins_health.yaml does not set '{}'",
            info.key
        );
        assert!(
            text.contains(info.key),
            "config/ins_health.yaml never names '{}'",
            info.key
        );
    }
    assert_eq!(
        Params::from_yaml_file(&path, "ins_health").unwrap(),
        Params::default()
    );
    assert_eq!(
        Params::from_yaml_file(&path, "/some/ns/ins_health").unwrap(),
        Params::default()
    );
}

/// `config/ins_health.yaml` is generated from the declarations (`ins-health params`):
/// the committed copy must be what the code writes today.
#[test]
fn shipped_default_file_is_the_generated_one() {
    let path = shipped("ins_health.yaml");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(
        text == Params::default().to_ros_yaml(),
        "config/ins_health.yaml differs from the declarations; regenerate it with \
         `cargo run -- params > config/ins_health.yaml`"
    );
}

#[test]
fn shipped_paper_mismatch_file() {
    let p = Params::from_yaml_file(&shipped("paper_mismatch.yaml"), "ins_health").unwrap();
    let mut expected = Params::paper();
    expected.estimator.sigma_w_nominal = 0.01 * DEG_PER_HOUR;
    expected.estimator.tau_w_nominal = 360.0;
    assert_eq!(p, expected);
    let p = Params::from_yaml_file(&shipped("paper_matched.yaml"), "ins_health").unwrap();
    assert_eq!(p, Params::paper());
}

/// The coupled model (the default) without a latitude: refused, naming both ways to
/// give one; with either, or with the paper's model, accepted.
#[test]
fn the_coupled_model_needs_a_latitude() {
    let e = Params::default()
        .require_latitude()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("site_latitude") && e.contains("position_topic"),
        "{e}"
    );
    let mut p = Params::default();
    p.io.position_topic = "ins/fix".into();
    p.require_latitude().unwrap();
    let mut p = Params::default();
    p.estimator.site_latitude = Some(0.9);
    p.require_latitude().unwrap();
    Params::paper().require_latitude().unwrap();
    // An empty value in a file leaves it unset; a number sets it.
    let p = load(&block("site_latitude_deg:")).unwrap();
    assert_eq!(p.estimator.site_latitude, None);
    let p = load(&block("site_latitude: 0.5")).unwrap();
    assert_eq!(p.estimator.site_latitude, Some(0.5));
}

/// A choice parameter's spellings come from its one table: each variant's spelling
/// parses back to it (ASCII case aside), `choices` lists them in order, anything else is
/// refused and leaves the value as it was.
#[test]
fn choice_parameters_spell_and_parse_from_one_table() {
    assert_eq!(
        InputReliability::parse("RELIABLE"),
        Some(InputReliability::Reliable)
    );
    assert_eq!(Frame::parse("Ned"), Some(Frame::Ned));
    assert_eq!(ErrorModel::Paper.as_str(), "paper");
    let mut r = InputReliability::BestEffort;
    assert_eq!(Choice::choices(&r), ["best_effort", "reliable"]);
    assert!(!r.set_str("best-effort"));
    assert_eq!(r, InputReliability::BestEffort);
    assert!(r.set_str("reliable"));
    assert_eq!(r, InputReliability::Reliable);
    for o in [OdomTwistFrame::Child, OdomTwistFrame::Header] {
        assert_eq!(OdomTwistFrame::parse(o.as_str()), Some(o));
    }
}
