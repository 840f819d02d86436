//! The pipeline: analyzers.yaml against the published names, topic resolution, and
//! the outputs of a short flight (states, diagnostics, decode errors).

use super::*;
use crate::io::msgs::{Header, Time, Twist, TwistStamped, Vector3, encode_cdr};
use crate::sim::{SimConfig, Simulator};

fn twist(s: &crate::estimation::estimator::VelocitySample) -> Vec<u8> {
    let m = TwistStamped {
        header: Header {
            stamp: Time::from_nanos(s.stamp_ns),
            frame_id: "enu".into(),
        },
        twist: Twist {
            linear: Vector3 {
                x: s.velocity[0],
                y: s.velocity[1],
                z: s.velocity[2],
            },
            ..Twist::default()
        },
    };
    encode_cdr(&m).unwrap()
}

/// What diagnostic_aggregator's GenericAnalyzer matches (`startswith`, `contains`,
/// `name`, `expected`, `find_and_remove_prefix`), from the parsed analyzer.
fn analyzer_matches(a: &serde_json::Value, name: &str) -> bool {
    let list = |k: &str| -> Vec<String> {
        match a.get(k) {
            Some(serde_json::Value::String(s)) => vec![s.clone()],
            Some(serde_json::Value::Array(v)) => v
                .iter()
                .filter_map(|x| x.as_str().map(str::to_owned))
                .collect(),
            _ => Vec::new(),
        }
    };
    list("startswith")
        .iter()
        .chain(&list("find_and_remove_prefix"))
        .any(|p| name.starts_with(p.as_str()))
        || list("contains").iter().any(|c| name.contains(c.as_str()))
        || list("name")
            .iter()
            .chain(&list("expected"))
            .any(|n| n == name)
}

/// `config/analyzers.yaml` groups every status the node publishes (paper and
/// coupled models) under one GenericAnalyzer, and every name it expects is published.
#[test]
fn analyzers_yaml_matches_the_published_names() {
    let text = include_str!("../../../config/analyzers.yaml");
    let doc: serde_json::Value = serde_saphyr::from_str(text).unwrap();
    let params = &doc["analyzers"]["ros__parameters"];
    let analyzers: Vec<&serde_json::Value> = params
        .as_object()
        .unwrap()
        .values()
        .filter(|v| v["type"] == "diagnostic_aggregator/GenericAnalyzer")
        .collect();
    assert_eq!(analyzers.len(), 1);
    let mut coupled = Params::default();
    coupled.estimator.site_latitude = Some(0.0);
    let mut published = std::collections::BTreeSet::new();
    for p in [Params::paper(), coupled] {
        let mut pipe = Pipeline::new(&p).unwrap();
        let names = |d: &DiagnosticArray| -> Vec<String> {
            d.status.iter().map(|s| s.name.clone()).collect()
        };
        let first = names(&pipe.diagnostics(0));
        let coupled = p.estimator.error_model == crate::params::ErrorModel::Coupled;
        assert_eq!(
            first.contains(&"ins_health: coupled model".to_string()),
            coupled,
            "{first:?}"
        );
        // The same statuses after some updates: a dashboard (and the aggregator's
        // `expected` list) never sees one appear late.
        for ev in Simulator::new(SimConfig::paper(5.0, 1)) {
            let (topic, s) = ev.on_default_topic();
            pipe.on_message(topic, s.stamp_ns, &twist(&s));
        }
        let d = pipe.diagnostics(5_000_000_000);
        assert_eq!(names(&d), first);
        for st in &d.status {
            let n = analyzers
                .iter()
                .filter(|a| analyzer_matches(a, &st.name))
                .count();
            assert_eq!(n, 1, "{} is matched by {n} analyzers", st.name);
            published.insert(st.name.clone());
        }
    }
    for e in analyzers[0]["expected"].as_array().unwrap() {
        assert!(
            published.contains(e.as_str().unwrap()),
            "{e} is never published"
        );
    }
    // A renamed node's statuses carry its name (and need their own analyzer).
    let mut renamed = Pipeline::new(&Params::paper()).unwrap();
    renamed.set_node_name("ins_health_2");
    let d = renamed.diagnostics(0);
    assert!(
        d.status
            .iter()
            .all(|s| s.name.starts_with("ins_health_2: "))
    );
}

#[test]
fn resolves_relative_names() {
    assert_eq!(resolve_in_root("ins/velocity"), "/ins/velocity");
    assert_eq!(resolve_in_root("/a/b"), "/a/b");
    let p = Pipeline::new(&Params::paper()).unwrap();
    assert_eq!(p.source_of("/ins/velocity"), Some(Source::Ins));
    assert_eq!(p.source_of("aid/velocity"), Some(Source::Aid));
    assert_eq!(p.source_of("/other"), None);
}

#[test]
fn states_diagnostics_and_decode_errors() {
    let mut p = Pipeline::new(&Params::paper()).unwrap();
    let (mut states, mut diags, mut errors) = (0, 0, 0);
    for ev in Simulator::new(SimConfig::paper(20.0, 1)) {
        let (topic, s) = ev.on_default_topic();
        for o in p.on_message(topic, s.stamp_ns, &twist(&s)) {
            match o {
                Output::State(h) => {
                    states += 1;
                    assert_eq!(h.channels.len(), 2);
                }
                Output::Diagnostics(d) => {
                    diags += 1;
                    assert_eq!(d.status.len(), 4);
                    assert_eq!(d.status[0].name, "ins_health: east channel");
                    assert_eq!(d.status[3].name, "ins_health: overall");
                }
                _ => {}
            }
        }
    }
    for o in p.on_message("/aid/velocity", 0, &[0, 1, 0, 0, 7]) {
        if let Output::DecodeError { source, .. } = o {
            assert_eq!(source, Source::Aid);
            errors += 1;
        }
    }
    assert_eq!(states, 201);
    assert!((20..=22).contains(&diags), "{diags}");
    assert_eq!(errors, 1);
    assert_eq!(p.estimator().counters().aid.decode_error, 1);
}
