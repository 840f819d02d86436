//! The report's logic on synthetic bags: which model a bag is, what the coupled report
//! draws for which bag contents, and the lines it writes for what a bag lacks.

use std::path::Path;

use super::coupled::{self, CoupledReport, Figure};
use super::data::{Data, Model};
use super::html_coupled;
use crate::io::msgs::{
    ChannelHealth, ChannelTruth, Header, InsHealth, NominalChannel, NominalEstimate, SimTruth, Time,
};

const T0_NS: i64 = 1_760_000_000_000_000_000;
/// States 1 s apart.
const STEP_NS: i64 = 1_000_000_000;
const STATES: usize = 120;

fn stamp(i: usize) -> i64 {
    T0_NS + i as i64 * STEP_NS
}

fn channel(axis: &str, i: usize) -> ChannelHealth {
    let x = i as f64;
    ChannelHealth {
        axis: axis.into(),
        state: [0.01, 1e-5 * (x * 0.1).sin(), 0.0, 0.0],
        covariance: [1e-10; 16],
        tau_w: 3000.0 + x,
        tau_w_lo: 1000.0,
        tau_w_hi: 9000.0,
        sigma_w: 4.8e-6,
        sigma_w_lo: 2e-6,
        sigma_w_hi: 9e-6,
        tau_w_nominal: 3600.0,
        sigma_w_nominal: 4.8e-6,
        q_w: 1.3e-14,
        q_w_lo: 1e-15,
        q_w_hi: 1e-13,
        glr: 2.0 + x * 0.01,
        glr_threshold: 18.4,
        // Per channel: the block NIS differs between the axes, the GLR does not.
        nis_block: if axis == "east" { 1.0 } else { 1.2 },
        nis_threshold: 2.5,
        innovation: 0.05,
        innovation_sigma: 0.1,
        level: InsHealth::OK,
        message: "ok".into(),
        ..ChannelHealth::default()
    }
}

/// A coupled state `i` with `len` entries in `coupled_state` and `coupled_sigma`.
fn coupled_state(i: usize, len: usize) -> InsHealth {
    let mut h = InsHealth {
        header: Header {
            stamp: Time::from_nanos(stamp(i)),
            frame_id: "enu".into(),
        },
        channels: vec![channel("east", i), channel("north", i)],
        error_model: "coupled".into(),
        aid_latency_compensated: 0.0,
        aid_latency: 0.1,
        aid_latency_lo: 0.09,
        aid_latency_hi: 0.11,
        coupled_state: (0..len).map(|k| 1e-5 * (k as f64 + 1.0)).collect(),
        coupled_sigma: vec![1e-5; len],
        edge_statistic: vec![0.5, 0.5],
        edge_threshold: 9.0,
        ..InsHealth::default()
    };
    h.inputs.imu.accepted = 10 * i as u64;
    h.inputs.position.accepted = 10 * i as u64;
    h
}

fn truth(i: usize, coupled: bool) -> SimTruth {
    let ch = |axis: &str| ChannelTruth {
        axis: axis.into(),
        state: [0.0; 4],
        tau_w: 3600.0,
        sigma_w: 4.8e-6,
    };
    SimTruth {
        header: Header {
            stamp: Time::from_nanos(stamp(i)),
            frame_id: "enu".into(),
        },
        channels: vec![ch("east"), ch("north")],
        coupled_state: if coupled { vec![2e-5; 13] } else { Vec::new() },
        aid_latency: if coupled { 0.1 } else { 0.0 },
    }
}

fn nominal(i: usize) -> NominalEstimate {
    let ch = |axis: &str, delta: f64| NominalChannel {
        axis: axis.into(),
        state: [0.0, delta, 0.0, 0.0],
        covariance: [1e-10; 16],
        innovation: 0.0,
        innovation_sigma: 0.1,
        tau_w: 360.0,
        sigma_w: 4.8e-8,
    };
    NominalEstimate {
        header: Header {
            stamp: Time::from_nanos(stamp(i)),
            frame_id: "enu".into(),
        },
        channels: vec![ch("east", 3e-5), ch("north", 7e-5)],
    }
}

/// What a bag holds besides its coupled states.
#[derive(Default, Clone, Copy)]
struct Bag {
    len: usize,
    truth: Option<bool>,
    nominal: bool,
    no_imu: bool,
}

fn data(b: Bag) -> Data {
    let mut d = Data::default();
    for i in 0..STATES {
        let mut h = coupled_state(i, b.len);
        if b.no_imu {
            h.inputs.imu.accepted = 0;
        }
        d.push_state(h);
        if let Some(c) = b.truth {
            d.push_truth(truth(i, c));
        }
        if b.nominal {
            d.push_nominal(&nominal(i));
        }
    }
    d.finish(Path::new("synthetic.mcap")).unwrap()
}

fn bag(len: usize) -> Bag {
    Bag {
        len,
        ..Bag::default()
    }
}

fn stems(r: &CoupledReport) -> Vec<&str> {
    r.figures.iter().map(|f| f.stem).collect()
}

fn figure<'a>(r: &'a CoupledReport, stem: &str) -> &'a Figure {
    r.figures
        .iter()
        .find(|f| f.stem == stem)
        .unwrap_or_else(|| panic!("no figure {stem}"))
}

fn row_titles(f: &Figure, row: usize) -> Vec<&str> {
    f.rows[row].iter().map(|p| p.title.as_str()).collect()
}

fn lacks(r: &CoupledReport) -> Vec<&str> {
    r.lacks.iter().map(|(k, _)| *k).collect()
}

/// Every panel has a line with points: no panel is drawn empty.
fn assert_no_empty_panel(r: &CoupledReport) {
    for f in &r.figures {
        assert!(!f.rows.is_empty() || !f.levels.is_empty(), "{}", f.stem);
        for p in f.rows.iter().flatten() {
            assert!(
                p.lines.iter().any(|l| !l.points.is_empty()),
                "{}: panel {} is empty",
                f.stem,
                p.title
            );
        }
        for (c, l) in &f.levels {
            assert_eq!(l.len(), STATES, "{c}");
        }
    }
}

#[test]
fn the_model_is_the_first_states() {
    assert_eq!(Model::of("coupled"), Model::Coupled);
    assert_eq!(Model::of("paper"), Model::Paper);
    // Bags older than the field decode with it empty or "paper".
    assert_eq!(Model::of(""), Model::Paper);
    let mut d = Data::default();
    d.push_state(coupled_state(0, 13));
    let mut paper = coupled_state(1, 0);
    paper.error_model = "paper".into();
    d.push_state(paper);
    d.push_state(coupled_state(2, 13));
    let d = d.finish(Path::new("x")).unwrap();
    assert_eq!(d.model, Model::Coupled);
    assert_eq!((d.t.len(), d.other_model), (2, 1));
    assert!(
        coupled::build(&d)
            .lacks
            .iter()
            .any(|(k, _)| *k == "other_model")
    );
}

#[test]
fn a_paper_bag_keeps_no_coupled_series() {
    let mut d = Data::default();
    for i in 0..3 {
        let mut h = coupled_state(i, 0);
        h.error_model = "paper".into();
        d.push_state(h);
    }
    let d = d.finish(Path::new("x")).unwrap();
    assert_eq!(d.model, Model::Paper);
    assert_eq!(d.coupled.len(), 0);
    assert!(d.coupled.level.is_empty());
}

#[test]
fn a_bag_without_states_is_refused() {
    let mut d = Data::default();
    d.push_truth(truth(0, true));
    assert!(d.finish(Path::new("x")).is_err());
}

#[test]
fn the_published_layout_draws_every_group_and_says_what_is_missing() {
    let r = coupled::build(&data(bag(13)));
    assert_eq!(
        stems(&r),
        [
            "attitude",
            "velocity",
            "latency",
            "gyro",
            "accelerometer",
            "identification",
            "statistics"
        ]
    );
    let att = figure(&r, "attitude");
    assert_eq!(
        row_titles(att, 0),
        ["tilt east phi_E", "tilt north phi_N", "azimuth phi_U"]
    );
    // No truth: no error row, no true line.
    assert_eq!(att.rows.len(), 1);
    assert!(
        att.rows[0]
            .iter()
            .all(|p| p.lines.iter().all(|l| l.label != "true"))
    );
    // The band is 3 sigma: estimate 3e-5 rad +- 3e-5 rad, in arcsec.
    let tilt_e = &att.rows[0][0];
    let band_max = tilt_e.bands[0]
        .polygon
        .iter()
        .map(|p| p.1)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        (band_max - 6e-5 * super::ARCSEC_PER_RAD).abs() < 1e-9,
        "{band_max}"
    );
    assert_eq!(figure(&r, "gyro").rows.len(), 1);
    assert_eq!(
        row_titles(figure(&r, "gyro"), 0),
        ["gyro drift x", "gyro drift y", "gyro drift z"]
    );
    assert_eq!(figure(&r, "accelerometer").rows.len(), 1);
    assert_eq!(lacks(&r), ["truth", "nominal", "gyro_bias"]);
    let text: Vec<&str> = r.lacks.iter().map(|(_, l)| l.as_str()).collect();
    assert!(text[0].starts_with("no truth topic"), "{}", text[0]);
    assert!(
        text[1].contains("plain nominal filter not run"),
        "{}",
        text[1]
    );
    assert!(text[2].contains("13 entries"), "{}", text[2]);
    assert_no_empty_panel(&r);
}

#[test]
fn appended_gyro_biases_get_their_row() {
    let r = coupled::build(&data(bag(16)));
    let gyro = figure(&r, "gyro");
    assert_eq!(gyro.rows.len(), 2);
    assert_eq!(
        row_titles(gyro, 1),
        [
            "gyro turn-on bias x",
            "gyro turn-on bias y",
            "gyro turn-on bias z"
        ]
    );
    // The drift panel also draws drift + bias, the total the truth would carry.
    assert!(
        gyro.rows[0][0]
            .lines
            .iter()
            .any(|l| l.label == "estimate + turn-on bias")
    );
    assert_eq!(figure(&r, "accelerometer").rows.len(), 1);
    assert!(!lacks(&r).contains(&"gyro_bias"));
    assert_no_empty_panel(&r);
}

#[test]
fn entries_beyond_the_layout_draw_no_panel() {
    // The accelerometer errors carry the turn-on bias: no bias row, and nothing said
    // missing, whatever follows the 16 entries.
    let r = coupled::build(&data(bag(19)));
    assert_eq!(figure(&r, "gyro").rows.len(), 2);
    assert_eq!(figure(&r, "accelerometer").rows.len(), 1);
    assert!(!lacks(&r).contains(&"gyro_bias"));
    assert_no_empty_panel(&r);
}

#[test]
fn strapdown_truth_draws_true_values_and_errors() {
    let r = coupled::build(&data(Bag {
        truth: Some(true),
        ..bag(13)
    }));
    assert!(!lacks(&r).contains(&"truth"));
    for stem in ["attitude", "velocity"] {
        let f = figure(&r, stem);
        assert_eq!(f.rows.len(), 2, "{stem}");
        assert!(f.rows[1][0].title.ends_with("estimate - truth"));
        assert!(f.rows[0][0].lines.iter().any(|l| l.label == "true"));
    }
    // estimate - truth of phi_E: 3e-5 - 2e-5 rad.
    let err = &figure(&r, "attitude").rows[1][0].lines[0];
    assert!(
        err.points
            .iter()
            .all(|p| (p.1 - 1e-5 * super::ARCSEC_PER_RAD).abs() < 1e-9)
    );
    let lat = &figure(&r, "latency").rows[0][0];
    assert!(lat.lines.iter().any(|l| l.label == "true"));
    assert!(
        figure(&r, "gyro").rows[0][0]
            .lines
            .iter()
            .any(|l| l.label == "true")
    );
    assert!(
        figure(&r, "identification").rows[0][0]
            .lines
            .iter()
            .any(|l| l.label == "true")
    );
    assert_no_empty_panel(&r);
}

#[test]
fn a_truth_without_the_coupled_state_is_said() {
    let r = coupled::build(&data(Bag {
        truth: Some(false),
        ..bag(13)
    }));
    let (_, line) = r.lacks.iter().find(|(k, _)| *k == "truth").unwrap();
    assert!(line.contains("carries no coupled state"), "{line}");
    assert_eq!(figure(&r, "attitude").rows.len(), 1);
    assert_no_empty_panel(&r);
}

#[test]
fn the_plain_nominal_filter_is_drawn_on_the_tilts() {
    let r = coupled::build(&data(Bag {
        nominal: true,
        ..bag(13)
    }));
    assert!(!lacks(&r).contains(&"nominal"));
    let att = figure(&r, "attitude");
    let nominal_of = |k: usize| {
        att.rows[0][k]
            .lines
            .iter()
            .find(|l| l.label.starts_with("plain nominal filter"))
            .map(|l| l.points[0].1)
    };
    // phi_E = -delta of the north channel, phi_N = delta of the east channel.
    let arcsec = super::ARCSEC_PER_RAD;
    assert!((nominal_of(0).unwrap() + 7e-5 * arcsec).abs() < 1e-9);
    assert!((nominal_of(1).unwrap() - 3e-5 * arcsec).abs() < 1e-9);
    assert_eq!(nominal_of(2), None);
}

#[test]
fn missing_inputs_and_short_states_are_said() {
    let r = coupled::build(&data(Bag {
        no_imu: true,
        ..bag(5)
    }));
    let keys = lacks(&r);
    assert!(keys.contains(&"imu"));
    assert!(!keys.contains(&"position"));
    assert!(keys.contains(&"coupled_state"));
    // Entries 0..=4 are there: the attitude is drawn, the latitude and the sensors not.
    assert_eq!(figure(&r, "attitude").rows[0].len(), 3);
    assert_eq!(
        row_titles(figure(&r, "velocity"), 0),
        ["velocity error east dV_E", "velocity error north dV_N"]
    );
    assert!(!stems(&r).contains(&"gyro"));
    assert!(
        r.lacks
            .iter()
            .any(|(_, l)| l.starts_with("gyro drift x: no finite value"))
    );
    assert_no_empty_panel(&r);
}

#[test]
fn joint_statistics_are_drawn_once() {
    let r = coupled::build(&data(bag(13)));
    let s = figure(&r, "statistics");
    let labels = |row: usize, k: usize| -> Vec<&str> {
        s.rows[row][k]
            .lines
            .iter()
            .map(|l| l.label.as_str())
            .collect()
    };
    assert_eq!(labels(0, 0), ["GLR (joint: east = north)", "threshold"]);
    assert_eq!(
        labels(0, 1),
        ["block NIS east", "block NIS north", "raise threshold"]
    );
    assert_eq!(
        s.rows[1][0].title,
        "edge statistic (score test at the box's edge)"
    );
    let strips: Vec<&str> = s.levels.iter().map(|(c, _)| c.as_str()).collect();
    assert_eq!(strips, ["overall", "east", "north"]);
    assert!(s.levels.iter().all(|(_, l)| l.len() == STATES));
}

#[test]
fn the_page_names_the_panels_the_lacks_and_every_input() {
    let d = data(bag(16));
    let r = coupled::build(&d);
    let html = html_coupled::index_html(&d, &r, "results.mcap");
    let opts = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..roxmltree::ParsingOptions::default()
    };
    let doc = roxmltree::Document::parse_with_options(&html, opts).unwrap();
    let figures: Vec<&str> = doc
        .descendants()
        .filter_map(|n| n.attribute("data-figure"))
        .collect();
    assert_eq!(figures, stems(&r));
    for panel in [
        "tilt east phi_E",
        "azimuth phi_U",
        "aid latency",
        "gyro turn-on bias z",
        "windowed GLR against its threshold",
        "health level, overall",
    ] {
        assert!(html.contains(panel), "{panel}");
    }
    let lacks: Vec<&str> = doc
        .descendants()
        .filter_map(|n| n.attribute("data-lacks"))
        .collect();
    assert_eq!(lacks, ["truth", "nominal"]);
    let inputs: Vec<&str> = doc
        .descendants()
        .filter_map(|n| n.attribute("data-input"))
        .collect();
    assert_eq!(inputs, ["ins", "aid", "imu", "position"]);
    // Every entry of the last state, the appended ones included, with its exact value.
    let rows: Vec<roxmltree::Node> = doc
        .descendants()
        .filter(|n| n.attribute("data-index").is_some())
        .collect();
    assert_eq!(rows.len(), 16);
    let estimate = rows[14]
        .children()
        .find(|n| n.attribute("data-key") == Some("estimate"))
        .and_then(|n| n.attribute("data-value"))
        .unwrap();
    assert_eq!(estimate.parse::<f64>().unwrap(), d.last.coupled_state[14]);
    assert!(
        rows[14]
            .children()
            .any(|n| n.text() == Some("gyro turn-on bias y"))
    );
}
