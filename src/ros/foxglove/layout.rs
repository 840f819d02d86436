//! The shipped Foxglove layouts (`config/foxglove/ins_health.json` for the paper's
//! error model, `config/foxglove/ins_health_coupled.json` for the coupled one) name only
//! topics we publish and message paths that exist in their `.msg` definitions (`msg/`
//! for ours).

use crate::io::msgs::{self, DiagnosticArray, InsHealth, RosMsg};

/// Topics the layout may use, with their types (as the node and `replay` write them).
const TOPICS: &[(&str, &str)] = &[
    (crate::io::topics::STATE_IN_BAG, InsHealth::TYPE_NAME),
    (crate::io::topics::DIAGNOSTICS, DiagnosticArray::TYPE_NAME),
];

/// Foxglove's math modifiers the layout may end a numeric path with.
const MODIFIERS: &[&str] = &["@sqrt", "@negative", "@log10", "@abs", "@rad2deg"];

/// Variable-length arrays of `InsHealth` and the entries they can have: one per channel,
/// and the coupled state's 13 published entries plus the turn-on biases a newer
/// estimator appends (gyro 13..=15, accelerometer 16..=18).
const DOCUMENTED_LEN: &[(&str, usize)] = &[
    ("channels", 2),
    ("coupled_state", 19),
    ("coupled_sigma", 19),
    ("glr_since_start", 2),
    ("edge_statistic", 2),
    ("drift_below_box", 2),
];

const NUMERIC: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64",
];

fn full_type(base: &str, owner: &str) -> String {
    if base.contains('/') {
        msgs::normalize_type_name(base)
    } else {
        let pkg = owner.split('/').next().unwrap_or(owner);
        format!("{pkg}/msg/{base}")
    }
}

/// The type a message path ends on (`Err`: why it does not resolve).
fn resolve(path: &str) -> Result<String, String> {
    let (topic, ty) = TOPICS
        .iter()
        .filter(|(t, _)| path == *t || path.starts_with(&format!("{t}.")))
        .max_by_key(|(t, _)| t.len())
        .ok_or_else(|| format!("{path}: topic not published by ins-health"))?;
    let mut ty = (*ty).to_owned();
    let rest = path[topic.len()..].trim_start_matches('.');
    if rest.is_empty() {
        return Ok(ty);
    }
    let mut segs: Vec<&str> = rest.split('.').collect();
    let mut modifiers = 0;
    while segs.last().is_some_and(|s| s.starts_with('@')) {
        let m = segs.pop().unwrap_or_default();
        if !MODIFIERS.contains(&m) {
            return Err(format!("{path}: unknown modifier {m}"));
        }
        modifiers += 1;
    }
    for seg in segs {
        let (name, index) = match seg.split_once('[') {
            Some((n, i)) => (n, Some(i.trim_end_matches(']'))),
            None => (seg, None),
        };
        let def = msgs::definition(&ty).ok_or_else(|| format!("{path}: {ty} is not a message"))?;
        let fields = msgs::parse_msg(&ty, def).map_err(|e| e.to_string())?;
        let f = fields
            .iter()
            .find(|f| f.constant.is_none() && f.name == name)
            .ok_or_else(|| format!("{path}: {ty} has no field '{name}'"))?;
        let (base, array) = match f.type_str.find('[') {
            Some(i) => f.type_str.split_at(i),
            None => (f.type_str.as_str(), ""),
        };
        match (index, array) {
            (None, "") => {}
            (Some(i), a) if !a.is_empty() => {
                let i: usize = i
                    .parse()
                    .map_err(|_| format!("{path}: index '{i}' is not a number"))?;
                // A fixed array's length bounds the index.
                let n = a.trim_start_matches('[').trim_end_matches(']');
                if let Ok(n) = n.parse::<usize>()
                    && i >= n
                {
                    return Err(format!("{path}: index {i} beyond {name}[{n}]"));
                }
                // An unbounded array of ours is bounded by what the .msg documents.
                if ty == InsHealth::TYPE_NAME
                    && let Some((_, n)) = DOCUMENTED_LEN.iter().find(|(f, _)| *f == name)
                    && i >= *n
                {
                    return Err(format!(
                        "{path}: index {i} beyond the {n} entries of {name}"
                    ));
                }
            }
            (None, _) => return Err(format!("{path}: '{name}' is an array; index it")),
            (Some(_), _) => return Err(format!("{path}: '{name}' is not an array")),
        }
        ty = if NUMERIC.contains(&base) || base.starts_with("string") {
            base.to_owned()
        } else {
            full_type(base, &ty)
        };
    }
    if modifiers > 0 && !NUMERIC.contains(&ty.as_str()) {
        return Err(format!("{path}: a math modifier on {ty}"));
    }
    Ok(ty)
}

/// Every string under a key that holds a topic or message path, anywhere in the layout.
fn paths(v: &serde_json::Value, out: &mut Vec<(String, String)>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, v) in m {
                match (k.as_str(), v) {
                    ("value" | "topicPath" | "topicToRender", serde_json::Value::String(s)) => {
                        out.push((k.clone(), s.clone()));
                    }
                    _ => paths(v, out),
                }
            }
        }
        serde_json::Value::Array(a) => a.iter().for_each(|v| paths(v, out)),
        _ => {}
    }
}

/// The paper model's layout and the coupled model's.
const LAYOUTS: [&str; 2] = ["ins_health.json", "ins_health_coupled.json"];

fn layout(file: &str) -> serde_json::Value {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("config/foxglove")
        .join(file);
    let text = std::fs::read_to_string(&path).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// Every topic and message path of the layout `file` resolves (a plotted one to a
/// number), and every panel is configured and placed. Returns the paths.
fn checked_paths(file: &str) -> Vec<String> {
    let l = layout(file);
    let mut found = Vec::new();
    paths(&l, &mut found);
    assert!(found.len() >= 30, "{file}: only {} paths", found.len());
    for (key, p) in &found {
        let ty = resolve(p).unwrap_or_else(|e| panic!("{file} {key}: {e}"));
        if key == "value" {
            assert!(NUMERIC.contains(&ty.as_str()), "{file}: {p} plots a {ty}");
        }
    }
    // Every panel the layout tree names is configured.
    let cfg = l["configById"].as_object().unwrap();
    let mut ids = Vec::new();
    fn leaves(v: &serde_json::Value, ids: &mut Vec<String>) {
        match v {
            serde_json::Value::String(s) => ids.push(s.clone()),
            serde_json::Value::Object(m) => {
                for k in ["first", "second", "layout"] {
                    if let Some(x) = m.get(k) {
                        leaves(x, ids);
                    }
                }
                if let Some(t) = m.get("tabs").and_then(|t| t.as_array()) {
                    t.iter().for_each(|t| leaves(t, ids));
                }
            }
            _ => {}
        }
    }
    leaves(&l["layout"], &mut ids);
    for t in cfg.values() {
        leaves(t, &mut ids);
    }
    for id in &ids {
        assert!(
            cfg.contains_key(id),
            "{file}: layout names panel {id} without config"
        );
    }
    assert_eq!(
        ids.iter().collect::<std::collections::BTreeSet<_>>().len(),
        cfg.len(),
        "{file}: a configured panel is not placed"
    );
    found.into_iter().map(|(_, p)| p).collect()
}

#[test]
fn every_path_of_the_layouts_exists_in_our_messages() {
    for file in LAYOUTS {
        checked_paths(file);
    }
}

#[test]
fn the_paper_layout_shows_each_channel() {
    let found = checked_paths("ins_health.json");
    let joined: Vec<&str> = found.iter().map(String::as_str).collect();
    for k in 0..2 {
        for field in [
            "state[1]",
            "covariance[5].@sqrt",
            "glr",
            "glr_threshold",
            "nis_block",
            "nis_threshold",
            "tau_w.@log10",
            "tau_w_lo.@log10",
            "tau_w_hi.@log10",
            "sigma_w.@log10",
            "sigma_w_lo.@log10",
            "sigma_w_hi.@log10",
            "level",
        ] {
            let want = format!("/ins_health/state.channels[{k}].{field}");
            assert!(joined.contains(&want.as_str()), "layout lacks {want}");
        }
    }
    assert!(joined.contains(&"/diagnostics"));
}

#[test]
fn the_coupled_layout_shows_what_the_coupled_model_estimates() {
    let found = checked_paths("ins_health_coupled.json");
    let joined: Vec<&str> = found.iter().map(String::as_str).collect();
    let mut want: Vec<String> = Vec::new();
    // Tilt east and north with their +-1 sigma, the azimuth likewise.
    for i in [2, 3] {
        want.push(format!("coupled_state[{i}]"));
        want.push(format!("coupled_sigma[{i}]"));
        want.push(format!("coupled_sigma[{i}].@negative"));
    }
    for f in [
        "azimuth_error",
        "azimuth_error_sigma",
        "azimuth_error_sigma.@negative",
        "aid_latency",
        "aid_latency_lo",
        "aid_latency_hi",
        "aid_latency_compensated",
        "level",
        "edge_statistic[0]",
        "edge_statistic[1]",
        "edge_threshold",
        "inputs.imu.accepted",
        "inputs.position.accepted",
        "inputs",
    ] {
        want.push(f.to_string());
    }
    // Gyro drifts and the turn-on biases a newer estimator appends; the accelerometer.
    for i in (6..=11).chain(13..=18) {
        want.push(format!("coupled_state[{i}]"));
    }
    for k in 0..2 {
        for f in ["glr", "nis_block", "level"] {
            want.push(format!("channels[{k}].{f}"));
        }
    }
    // The thresholds are the same for both channels.
    for f in ["glr_threshold", "nis_threshold"] {
        want.push(format!("channels[0].{f}"));
    }
    for f in [
        "tau_w",
        "tau_w_lo",
        "tau_w_hi",
        "sigma_w",
        "sigma_w_lo",
        "sigma_w_hi",
    ] {
        want.push(format!("channels[0].{f}.@log10"));
    }
    for w in want {
        let w = format!("/ins_health/state.{w}");
        assert!(joined.contains(&w.as_str()), "coupled layout lacks {w}");
    }
    assert!(joined.contains(&"/diagnostics"));
}

#[test]
fn the_checker_refuses_bad_paths() {
    for bad in [
        "/ins_health/state.channels[0].glrr",
        "/ins_health/state.channels.glr",
        "/ins_health/state.channels[0].state[4]",
        "/ins_health/state.level[0]",
        "/ins_health/state.channels[0].axis.@sqrt",
        "/ins_health/state.channels[0].glr.@cube",
        "/ins_health/state.coupled_state[19]",
        "/ins_health/state.edge_statistic[2]",
        "/ins_health/state.channels[2].glr",
        "/ins_health/statex.level",
        "/nope.level",
    ] {
        assert!(resolve(bad).is_err(), "{bad} accepted");
    }
    assert_eq!(
        resolve("/ins_health/state.inputs.aid.outlier").unwrap(),
        "uint64"
    );
    assert_eq!(
        resolve("/diagnostics.status[0].values[0].key").unwrap(),
        "string"
    );
}
