//! `report` end to end: a replay (with the plain nominal filter) of a shipped bag is
//! rendered into a scratch directory; the files must be valid PNG and SVG of sensible
//! size, and the summary table must quote the bag's last `/ins_health/state`.

mod common;

use common::{root, scratch};

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ins_health::bag::{BagReader, Compression, Layout};
use ins_health::msgs::{self, InsHealth};
use ins_health::params::Params;
use ins_health::replay::{self, BagOutput, ReplayOptions};
use ins_health::report::{self, ReportSummary, decimate};
use ins_health::topics::{NOMINAL as NOMINAL_TOPIC, STATE_IN_BAG as STATE_TOPIC};
use ins_health::units::DEG_PER_HOUR;

struct Rendered {
    bag: PathBuf,
    dir: PathBuf,
    summary: ReportSummary,
}

fn rendered() -> &'static Rendered {
    static R: OnceLock<Rendered> = OnceLock::new();
    R.get_or_init(|| {
        let dir = scratch("paper");
        let bag = dir.join("results.mcap");
        let params =
            Params::from_yaml_file(&root().join("config/paper_mismatch.yaml"), "ins_health")
                .unwrap();
        let s = replay::replay(
            &root().join("bags/paper_mismatch_1h"),
            &ReplayOptions {
                params,
                output: BagOutput {
                    path: bag.clone(),
                    compression: Compression::Zstd,
                    layout: Layout::Bare,
                },
                progress: false,
                with_nominal: true,
            },
        )
        .unwrap();
        assert_eq!(s.nominal, s.states);
        let out = dir.join("report");
        let summary = report::report(&bag, &out).unwrap();
        Rendered {
            bag,
            dir: out,
            summary,
        }
    })
}

fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let reader = decoder.read_info().unwrap();
    let info = reader.info();
    (info.width, info.height)
}

#[test]
fn writes_valid_png_and_svg_for_every_figure() {
    let r = rendered();
    assert_eq!(r.summary.figures.len(), 16);
    assert_eq!(r.summary.states, r.summary.nominal);
    assert!(r.summary.truth > 0);
    for stem in ["delta", "error", "identification", "statistics"] {
        for axis in ["east", "north"] {
            let png = r.dir.join(format!("{stem}_{axis}.png"));
            let (w, h) = png_size(&png);
            assert!(
                (800..=4000).contains(&w) && (400..=4000).contains(&h),
                "{w}x{h}"
            );
            let len = std::fs::metadata(&png).unwrap().len();
            assert!(
                (20_000..2_000_000).contains(&len),
                "{}: {len}",
                png.display()
            );
            let svg = r.dir.join(format!("{stem}_{axis}.svg"));
            let text = std::fs::read_to_string(&svg).unwrap();
            assert!(
                (10_000..5_000_000).contains(&text.len()),
                "{}",
                svg.display()
            );
            let doc = roxmltree::Document::parse(&text).unwrap();
            assert_eq!(doc.root_element().tag_name().name(), "svg");
            // Text is there: titles and axis labels.
            let texts: Vec<&str> = doc
                .descendants()
                .filter(|n| n.has_tag_name("text"))
                .filter_map(|n| n.text())
                .collect();
            assert!(
                texts.iter().any(|t| t.contains("time from start (min)")),
                "{}",
                svg.display()
            );
        }
    }
}

fn last_state(bag: &Path) -> InsHealth {
    let reader = BagReader::open_recover(bag).unwrap();
    assert!(reader.topic(NOMINAL_TOPIC).is_some());
    let m = reader
        .messages()
        .iter()
        .rev()
        .find(|m| &*m.topic == STATE_TOPIC)
        .unwrap();
    msgs::decode_cdr(&m.data).unwrap()
}

#[test]
fn summary_table_quotes_the_last_state() {
    let r = rendered();
    let html = std::fs::read_to_string(r.dir.join("index.html")).unwrap();
    let opts = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..roxmltree::ParsingOptions::default()
    };
    let doc = roxmltree::Document::parse_with_options(&html, opts).unwrap();
    let last = last_state(&r.bag);
    let value = |row: roxmltree::Node, key: &str| -> f64 {
        row.descendants()
            .find(|n| n.attribute("data-key") == Some(key))
            .and_then(|n| n.attribute("data-value"))
            .unwrap_or_else(|| panic!("no {key}"))
            .parse()
            .unwrap()
    };
    for c in &last.channels {
        let row = doc
            .descendants()
            .find(|n| n.attribute("data-axis") == Some(c.axis.as_str()))
            .unwrap();
        assert_eq!(value(row, "sigma_w_deg_h"), c.sigma_w / DEG_PER_HOUR);
        assert_eq!(value(row, "sigma_w_lo_deg_h"), c.sigma_w_lo / DEG_PER_HOUR);
        assert_eq!(value(row, "sigma_w_hi_deg_h"), c.sigma_w_hi / DEG_PER_HOUR);
        assert_eq!(value(row, "tau_w_s"), c.tau_w);
        assert_eq!(value(row, "tau_w_lo_s"), c.tau_w_lo);
        assert_eq!(value(row, "tau_w_hi_s"), c.tau_w_hi);
        assert_eq!(value(row, "glr"), c.glr);
        assert_eq!(value(row, "nis_block"), c.nis_block);
        assert_eq!(value(row, "level"), f64::from(c.level));
    }
    for (name, n) in [("ins", &last.inputs.ins), ("aid", &last.inputs.aid)] {
        let row = doc
            .descendants()
            .find(|x| x.attribute("data-input") == Some(name))
            .unwrap();
        assert_eq!(value(row, "accepted") as u64, n.accepted);
        assert_eq!(value(row, "outlier") as u64, n.outlier);
    }
    // Images are referenced relatively and exist.
    for img in doc.descendants().filter(|n| n.has_tag_name("img")) {
        let src = img.attribute("src").unwrap();
        assert!(!src.contains('/') && !src.contains(':'), "{src}");
        assert!(r.dir.join(src).is_file(), "{src}");
    }
}

#[test]
fn decimation_keeps_every_extreme() {
    let t: Vec<f64> = (0..100_000).map(f64::from).collect();
    let mut y: Vec<f64> = t.iter().map(|x| (x * 0.01).sin()).collect();
    y[54_321] = 50.0;
    y[77_777] = -50.0;
    let d = decimate(&t, &y, 500);
    assert!(d.len() <= 1000);
    assert!(d.contains(&(54_321.0, 50.0)));
    assert!(d.contains(&(77_777.0, -50.0)));
    assert!(d.windows(2).all(|w| w[0].0 <= w[1].0));
}

#[test]
fn report_of_a_bag_without_states_says_what_to_do() {
    let dir = scratch("no-states");
    let err = report::report(&root().join("bags/matched_1h"), &dir.join("r")).unwrap_err();
    assert_eq!(err.exit_code(), 1);
    assert!(err.to_string().contains("ins-health replay"), "{err}");
}
