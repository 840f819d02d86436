//! The node's Foxglove live view, seen by Foxglove's own client library, inside a
//! network namespace of its own (loopback only): `ins-health node --params-file
//! config/paper_mismatch.yaml -p foxglove_port:=8765`, `ins-health play
//! bags/paper_mismatch_1h` (60 s of it, fast), and two viewers made of
//! `@foxglove/ws-protocol` + `@foxglove/rosmsg2-serialization` (`tests/js/`):
//! - one reads `/ins_health/state`, decodes each message with the schema the server
//!   advertises, and every state must equal replay's for the same samples (none lost);
//! - one subscribes and then reads nothing (a stuck viewer): the first must not notice
//!   (`INS_HEALTH_FOXGLOVE_STUCK=0` leaves it out, to compare the node's latency line,
//!   printed at the end, with and without it).
//!
//! Needs root (`ip netns add`) and `npm ci` run in `tests/js` (the `.ci/run` step does
//! both). Ignored by default:
//!
//! ```text
//! (cd tests/js && npm ci) && cargo test --release --test node_foxglove -- --ignored --nocapture
//! ```

mod common;

use common::netns::{Netns, Reap, is_root, replay_states};
use common::root;

use std::process::Command;
use std::time::Duration;

use ins_health::params::Params;

const BIN: &str = env!("CARGO_BIN_EXE_ins-health");
const PORT: u16 = 8765;
/// Seconds of the bag played: 3000 states, more than a stuck viewer's backlog in the
/// SDK (1024 messages) and the socket buffers hold.
const SECONDS: f64 = 300.0;

impl Netns {
    fn cmd(&self, program: &str) -> Command {
        self.ros(program, 42)
    }

    fn viewer(&self, extra: &[&str]) -> std::io::Result<Reap> {
        let mut c = self.cmd("node");
        c.arg("tests/js/foxglove_client.mjs")
            .args(["--url", &format!("ws://127.0.0.1:{PORT}")])
            .args(["--topic", "/ins_health/state"])
            .args(extra);
        c.spawn().map(Reap)
    }
}

/// Equal as f64 up to the last bit or two of a decimal round trip through JSON.
fn same(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 4.0 * f64::EPSILON * a.abs().max(b.abs())
}

#[test]
#[ignore = "needs root: creates a network namespace and runs DDS inside it"]
fn dds_foxglove_viewer_sees_replays_states() -> Result<(), Box<dyn std::error::Error>> {
    if !is_root() {
        eprintln!("SKIPPED foxglove_viewer: not root (it needs `ip netns add`)");
        return Ok(());
    }
    assert!(
        root()
            .join("tests/js/node_modules/@foxglove/ws-protocol")
            .is_dir(),
        "run `npm ci` in tests/js first (Foxglove's client libraries)"
    );
    let params_file = root().join("config/paper_mismatch.yaml");
    let params = Params::from_yaml_file(&params_file, "ins_health")?;
    let expected = replay_states(&root().join("bags/paper_mismatch_1h"), &params, SECONDS);
    let ns = Netns::new(&format!("insh-fox-{}", std::process::id()))?;

    let mut node = ns.cmd(BIN);
    node.arg("node")
        .args(["--ros-args", "--params-file"])
        .arg(&params_file)
        .args(["-p", &format!("foxglove_port:={PORT}")])
        // Every state of the played span is counted: the inputs must not lose one.
        .args(["-p", "input_reliability:=reliable"]);
    let node_log = common::scratch("node").join("stderr.txt");
    node.stderr(std::fs::File::create(&node_log)?);
    let mut node = Reap(node.spawn()?);
    std::thread::sleep(Duration::from_secs(3));
    let count = expected.len().to_string();
    let tmp = common::scratch("viewer");
    let seen_file = tmp.join("states.jsonl");
    let seen_arg = seen_file.to_string_lossy().into_owned();
    let mut reader = ns.viewer(&["--count", &count, "--timeout", "200", "--out", &seen_arg])?;
    // The stuck viewer: subscribed, never reads while the bag plays.
    let stuck = std::env::var("INS_HEALTH_FOXGLOVE_STUCK").map_or(true, |v| v != "0");
    let _stuck = if stuck {
        Some(ns.viewer(&["--count", "1000000", "--timeout", "300", "--stall", "300"])?)
    } else {
        None
    };
    std::thread::sleep(Duration::from_secs(2));
    let mut play = ns.cmd(BIN);
    play.arg("play")
        .arg(root().join("bags/paper_mismatch_1h"))
        .args(["--fast", "--max-rate", "1000", "--delay", "0.5"])
        .args(["--wait-for-subscribers", "1", "--reliable"])
        .args(["--until", &SECONDS.to_string()])
        .args(["--topics", "/ins/velocity", "/aid/velocity"]);
    let mut play = Reap(play.spawn()?);
    play.wait(Duration::from_secs(180))
        .map_err(|e| format!("play: {e}"))?;
    reader
        .wait(Duration::from_secs(30))
        .map_err(|e| format!("viewer: {e}"))?;
    let out = std::fs::read_to_string(&seen_file)?;
    // The node's own latency figures, logged at SIGTERM.
    let _ = Command::new("kill")
        .args(["-TERM", &node.0.id().to_string()])
        .status();
    node.wait(Duration::from_secs(5))
        .map_err(|e| format!("node: {e}"))?;
    let log = std::fs::read_to_string(&node_log)?;
    let latency = log
        .lines()
        .find(|l| l.contains("sample received -> state published"))
        .ok_or("the node logged no latency line")?;
    eprintln!(
        "node (stuck viewer {}): {}",
        if stuck { "connected" } else { "absent" },
        latency.split("INFO").last().unwrap_or(latency).trim()
    );
    let seen: Vec<serde_json::Value> = out
        .lines()
        .map(serde_json::from_str)
        .collect::<Result<_, _>>()?;
    eprintln!(
        "viewer decoded {} states; replay has {}",
        seen.len(),
        expected.len()
    );
    assert_eq!(seen.len(), expected.len(), "states lost on the way");
    for (i, (v, e)) in seen.iter().zip(&expected).enumerate() {
        let m = &v["msg"];
        let stamp = m["header"]["stamp"]["sec"].as_i64().unwrap_or(-1) * 1_000_000_000
            + m["header"]["stamp"]["nanosec"].as_i64().unwrap_or(-1);
        assert_eq!(stamp, e.header.stamp.as_nanos(), "state {i}: stamp");
        // Log time = message time.
        assert_eq!(
            v["logTime"].as_str().and_then(|s| s.parse::<i64>().ok()),
            Some(stamp),
            "state {i}: log time"
        );
        assert_eq!(m["level"].as_u64(), Some(u64::from(e.level)), "state {i}");
        for (k, c) in e.channels.iter().enumerate() {
            let j = &m["channels"][k];
            assert_eq!(j["axis"].as_str(), Some(c.axis.as_str()));
            assert_eq!(j["level"].as_u64(), Some(u64::from(c.level)), "state {i}");
            assert_eq!(j["model_mismatch"].as_bool(), Some(c.model_mismatch));
            for (name, want) in [
                ("glr", c.glr),
                ("glr_threshold", c.glr_threshold),
                ("nis_block", c.nis_block),
                ("tau_w", c.tau_w),
                ("tau_w_lo", c.tau_w_lo),
                ("tau_w_hi", c.tau_w_hi),
                ("sigma_w", c.sigma_w),
                ("sigma_w_lo", c.sigma_w_lo),
                ("sigma_w_hi", c.sigma_w_hi),
                ("q_w", c.q_w),
            ] {
                let got = j[name].as_f64().unwrap_or(f64::NAN);
                assert!(
                    same(got, want),
                    "state {i} {}: {name} {got} vs {want}",
                    c.axis
                );
            }
            for (n, want) in c.state.iter().enumerate() {
                let got = j["state"][n].as_f64().unwrap_or(f64::NAN);
                assert!(same(got, *want), "state {i} {}: state[{n}]", c.axis);
            }
        }
        let aid = &m["inputs"]["aid"]["accepted"];
        assert_eq!(
            aid.as_str().and_then(|s| s.parse::<u64>().ok()),
            Some(e.inputs.aid.accepted),
            "state {i}: aid accepted"
        );
    }
    Ok(())
}
