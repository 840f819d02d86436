//! Fleet replay end to end: several bags, and a directory of bags, replayed on two
//! workers, each output the bytes a replay of that bag alone writes; a bag that fails
//! is reported in its line and the exit code, and does not stop the others.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::{root, scratch};
use ins_health::bag::{Compression, Layout};
use ins_health::params::Params;
use ins_health::replay::BagOutput;
use ins_health::sim::SimConfig;
use ins_health::simulate::{self, SimulateOptions};

const BIN: &str = env!("CARGO_BIN_EXE_ins-health");

/// A short simulated flight (10 Hz INS to keep the test quick).
fn bag(path: &Path, minutes: f64, seed: u64, layout: Layout) {
    let mut sim = SimConfig::paper(minutes * 60.0, seed);
    sim.ins_rate = 10.0;
    simulate::simulate(&SimulateOptions {
        sim,
        params: Params::paper(),
        output: BagOutput {
            path: path.to_path_buf(),
            compression: Compression::Zstd,
            layout,
        },
    })
    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn params() -> String {
    root()
        .join("config/paper_mismatch.yaml")
        .to_string_lossy()
        .into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_fleet_replays_every_bag_as_alone_and_survives_a_bad_one() {
    let dir = scratch("fleet");
    let (a, b, c) = (dir.join("a.mcap"), dir.join("b.mcap"), dir.join("c"));
    bag(&a, 2.0, 1, Layout::Bare);
    bag(&b, 1.5, 2, Layout::Bare);
    bag(&c, 1.0, 3, Layout::Rosbag2Dir);
    let bad = dir.join("bad.mcap");
    std::fs::write(&bad, b"not a bag").unwrap();
    let out = dir.join("out");
    let p = params();
    let o = run(&[
        "replay",
        s(&a),
        s(&bad),
        s(&b),
        s(&c),
        "--output",
        s(&out),
        "--bare",
        "--jobs",
        "2",
        "--params-file",
        &p,
    ]);
    let text = stdout(&o);
    assert_eq!(o.status.code(), Some(1), "{text}");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 5, "{text}");
    assert!(
        lines[0].starts_with("ok ") && lines[0].contains("a.mcap"),
        "{text}"
    );
    assert!(
        lines[1].starts_with("FAILED") && lines[1].contains("not an MCAP file"),
        "{text}"
    );
    assert!(
        lines[2].starts_with("ok ") && lines[2].contains("b.mcap"),
        "{text}"
    );
    assert!(lines[3].starts_with("ok "), "{text}");
    assert!(
        lines[4].starts_with("total: 4 bags, 3 ok, 1 failed"),
        "{text}"
    );
    // Each output is the bytes of a replay of that bag alone.
    for (input, name) in [(&a, "a.mcap"), (&b, "b.mcap"), (&c, "c.mcap")] {
        let alone = dir.join("alone").join(name);
        std::fs::create_dir_all(alone.parent().unwrap()).unwrap();
        let o = run(&[
            "replay",
            s(input),
            "--output",
            s(&alone),
            "--bare",
            "--params-file",
            &p,
        ]);
        assert!(o.status.success(), "{}", stdout(&o));
        let (x, y) = (
            std::fs::read(&alone).unwrap(),
            std::fs::read(out.join(name)).unwrap(),
        );
        assert!(x == y, "{name}: fleet output differs from a replay alone");
    }
    // The JSON summary: one object per bag, and the totals.
    let o = run(&[
        "replay",
        s(&a),
        s(&bad),
        "--output",
        s(&dir.join("out_json")),
        "--bare",
        "--json",
        "--params-file",
        &p,
    ]);
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["bags"][0]["ok"], true);
    assert_eq!(v["bags"][0]["summary"]["states"], 1201);
    assert_eq!(v["bags"][1]["ok"], false);
    assert_eq!(v["total"]["failed"], 1);
}

#[test]
fn a_directory_of_bags_is_a_fleet() {
    let dir = scratch("fleet_dir");
    let flights = dir.join("flights");
    for (name, seed) in [("one", 4), ("two", 5)] {
        bag(&flights.join(name), 1.0, seed, Layout::Rosbag2Dir);
    }
    let out = dir.join("out");
    let o = run(&[
        "replay",
        s(&flights),
        "--output",
        s(&out),
        "--params-file",
        &params(),
    ]);
    let text = stdout(&o);
    assert!(o.status.success(), "{text}");
    assert!(text.contains("total: 2 bags, 2 ok, 0 failed"), "{text}");
    for name in ["one", "two"] {
        assert!(out.join(name).join("metadata.yaml").is_file(), "{name}");
    }
}
