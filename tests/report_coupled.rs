//! `report` end to end on a coupled-model results bag: a short strapdown flight is
//! simulated (with its truth) and replayed with `error_model: coupled`, the IMU and the
//! INS position; the report must draw the coupled model's figures (valid PNG and SVG
//! naming their panels), and its page must name them, quote the last state and say
//! what the bag lacks.

mod common;

use common::{root, scratch};

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ins_health::bag::{BagReader, Compression, Layout};
use ins_health::msgs::{self, InsHealth};
use ins_health::params::Params;
use ins_health::replay::{self, BagOutput, ReplayOptions};
use ins_health::report::{self, ReportSummary};
use ins_health::sim::strapdown;
use ins_health::simulate::{self, StrapdownOptions};
use ins_health::topics::STATE_IN_BAG;

/// The coupled model with the strapdown simulator's IMU and position topics.
const PARAMS: &str = "ins_health:\n  ros__parameters:\n    error_model: coupled\n    \
                      imu_topic: /ins/imu\n    position_topic: /ins/fix\n";
/// Flight time, s: a few minutes at low rates keep the debug test to seconds.
const FLIGHT_S: f64 = 240.0;
/// The figures of a bag with the published 13-entry state, in page order.
const FIGURES: [&str; 7] = [
    "attitude",
    "velocity",
    "latency",
    "gyro",
    "accelerometer",
    "identification",
    "statistics",
];

struct Rendered {
    bag: PathBuf,
    dir: PathBuf,
    summary: ReportSummary,
}

fn bare(path: PathBuf) -> BagOutput {
    BagOutput {
        path,
        compression: Compression::Zstd,
        layout: Layout::Bare,
    }
}

fn params_period(p: &Params) -> f64 {
    p.estimator.coupled_update_period
}

fn rendered() -> &'static Rendered {
    static R: OnceLock<Rendered> = OnceLock::new();
    R.get_or_init(|| {
        let dir = scratch("coupled");
        let params = Params::from_yaml_str(PARAMS, "report_coupled.rs", "ins_health").unwrap();
        let mut sim = strapdown::SimConfig::reference();
        sim.duration_s = FLIGHT_S;
        sim.imu_rate_hz = 20.0;
        sim.ins_rate_hz = 10.0;
        sim.gnss_rate_hz = 2.0;
        let flight = dir.join("flight.mcap");
        simulate::simulate_strapdown(&StrapdownOptions {
            sim,
            params: params.clone(),
            output: bare(flight.clone()),
        })
        .unwrap();
        let bag = dir.join("results.mcap");
        let period = params_period(&params);
        let s = replay::replay(
            &flight,
            &ReplayOptions {
                params,
                output: bare(bag.clone()),
                progress: false,
                with_nominal: false,
            },
        )
        .unwrap();
        // One state per coupled_update_period (1 s) of aid samples.
        let periods = (FLIGHT_S / period) as u64;
        assert!(
            s.states + 2 >= periods,
            "{} states in {periods} periods",
            s.states
        );
        let out = dir.join("report");
        let summary = report::report(&bag, &out).unwrap();
        Rendered {
            bag,
            dir: out,
            summary,
        }
    })
}

fn last_state(bag: &Path) -> InsHealth {
    let reader = BagReader::open_recover(bag).unwrap();
    let m = reader
        .messages()
        .iter()
        .rev()
        .find(|m| &*m.topic == STATE_IN_BAG)
        .unwrap();
    msgs::decode_cdr(&m.data).unwrap()
}

fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let reader = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    (reader.info().width, reader.info().height)
}

fn svg_texts(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text())
        .map(|t| t.trim().to_string())
        .collect()
}

#[test]
fn a_coupled_bag_draws_the_coupled_figures() {
    let r = rendered();
    assert_eq!(r.summary.error_model, "coupled");
    assert!(r.summary.truth > 0);
    assert_eq!(r.summary.figures.len(), 2 * FIGURES.len());
    // Nothing of the paper model's report.
    assert!(!r.dir.join("delta_east.png").exists());
    for stem in FIGURES {
        let (w, h) = png_size(&r.dir.join(format!("{stem}.png")));
        assert_eq!(w, 1400, "{stem}");
        assert!((400..=2000).contains(&h), "{stem}: {h}");
        let texts = svg_texts(&r.dir.join(format!("{stem}.svg")));
        assert!(
            texts.iter().any(|t| t.contains("time from start (min)")),
            "{stem}"
        );
    }
    // The truth is there: the navigation figures have the error row (two rows of 400 px).
    assert_eq!(png_size(&r.dir.join("attitude.png")).1, 800);
    let att = svg_texts(&r.dir.join("attitude.svg"));
    for title in [
        "tilt east phi_E",
        "tilt north phi_N",
        "azimuth phi_U",
        "tilt east phi_E: estimate - truth",
    ] {
        assert!(att.iter().any(|t| t == title), "attitude lacks {title}");
    }
    let gyro = svg_texts(&r.dir.join("gyro.svg"));
    assert!(gyro.iter().any(|t| t == "gyro drift z"));
    // 16 entries: the gyro turn-on biases' row too.
    assert!(gyro.iter().any(|t| t.contains("turn-on bias")), "{gyro:?}");
    let stats = svg_texts(&r.dir.join("statistics.svg"));
    for title in [
        "windowed GLR against its threshold",
        "block NIS against its raise threshold",
        "edge statistic (score test at the box's edge)",
        "health level (OK green, WARN yellow, ERROR red, STALE grey)",
        "overall",
        "north",
    ] {
        assert!(stats.iter().any(|t| t == title), "statistics lacks {title}");
    }
}

#[test]
fn the_page_names_the_coupled_panels_and_quotes_the_last_state() {
    let r = rendered();
    let html = std::fs::read_to_string(r.dir.join("index.html")).unwrap();
    let opts = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..roxmltree::ParsingOptions::default()
    };
    let doc = roxmltree::Document::parse_with_options(&html, opts).unwrap();
    let figures: Vec<&str> = doc
        .descendants()
        .filter_map(|n| n.attribute("data-figure"))
        .collect();
    assert_eq!(figures, FIGURES);
    for panel in [
        "tilt east phi_E",
        "tilt north phi_N",
        "azimuth phi_U",
        "aid latency",
        "gyro drift x",
        "accelerometer error z",
        "q_w = 2 sigma_w^2 / tau_w (shared by the axes)",
        "block NIS against its raise threshold",
    ] {
        assert!(html.contains(panel), "page does not name {panel}");
    }
    // The bag has truth, IMU, position and the gyro turn-on biases, not the nominal
    // filter (the accelerometer errors carry their turn-on bias: nothing is missing).
    let lacks: Vec<&str> = doc
        .descendants()
        .filter_map(|n| n.attribute("data-lacks"))
        .collect();
    assert_eq!(lacks, ["nominal"]);
    assert_eq!(r.summary.lacks.len(), 1);
    assert!(r.summary.lacks[0].contains("plain nominal filter not run"));

    let last = last_state(&r.bag);
    assert_eq!(last.error_model, "coupled");
    let value = |n: roxmltree::Node, key: &str| -> f64 {
        n.descendants()
            .find(|x| x.attribute("data-key") == Some(key))
            .and_then(|x| x.attribute("data-value"))
            .unwrap_or_else(|| panic!("no {key}"))
            .parse()
            .unwrap()
    };
    let by = |attr: &str, v: &str| {
        doc.descendants()
            .find(|n| n.attribute(attr) == Some(v))
            .unwrap_or_else(|| panic!("no {attr}={v}"))
    };
    for (i, (x, sd)) in last
        .coupled_state
        .iter()
        .zip(&last.coupled_sigma)
        .enumerate()
    {
        let row = by("data-index", &i.to_string());
        assert_eq!(value(row, "estimate"), *x, "entry {i}");
        assert_eq!(value(row, "sigma"), *sd, "entry {i}");
    }
    let lat = by("id", "latency");
    assert_eq!(value(lat, "aid_latency_s"), last.aid_latency);
    assert_eq!(value(lat, "aid_latency_lo_s"), last.aid_latency_lo);
    let i = &last.inputs;
    for (name, n) in [
        ("ins", &i.ins),
        ("aid", &i.aid),
        ("imu", &i.imu),
        ("position", &i.position),
    ] {
        let row = by("data-input", name);
        assert_eq!(value(row, "accepted") as u64, n.accepted, "{name}");
        assert!(n.accepted > 0, "{name}: nothing accepted");
    }
    for c in &last.channels {
        let row = doc
            .descendants()
            .filter(|n| n.attribute("data-axis") == Some(c.axis.as_str()))
            .find(|n| {
                n.descendants()
                    .any(|x| x.attribute("data-key") == Some("glr"))
            })
            .unwrap();
        assert_eq!(value(row, "glr"), c.glr);
        assert_eq!(value(row, "nis_block"), c.nis_block);
    }
    for img in doc.descendants().filter(|n| n.has_tag_name("img")) {
        let src = img.attribute("src").unwrap();
        assert!(!src.contains('/') && !src.contains(':'), "{src}");
        assert!(r.dir.join(src).is_file(), "{src}");
    }
    // The page keeps the IMU and the INS position apart from the flight path's.
    assert!(last.attitude_from_imu && last.position_from_ins);
    assert!(html.contains("Attitude from the INS's IMU"));
}

#[test]
fn the_shipped_paper_bag_still_draws_the_paper_report() {
    let dir = scratch("paper-still");
    let params =
        Params::from_yaml_file(&root().join("config/paper_mismatch.yaml"), "ins_health").unwrap();
    let bag = dir.join("results.mcap");
    replay::replay(
        &root().join("bags/live_paper_10min"),
        &ReplayOptions {
            params,
            output: bare(bag.clone()),
            progress: false,
            with_nominal: false,
        },
    )
    .unwrap();
    let s = report::report(&bag, &dir.join("report")).unwrap();
    assert_eq!(s.error_model, "paper");
    assert!(s.lacks.is_empty());
    assert_eq!(s.figures.len(), 16);
    assert!(dir.join("report/delta_east.png").is_file());
    assert!(!dir.join("report/attitude.png").exists());
}
