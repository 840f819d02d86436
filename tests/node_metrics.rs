//! The node's Prometheus endpoint scraped by a real Prometheus server, inside a network
//! namespace of its own (nothing but `lo`): `ins-health node --params-file
//! config/strapdown.yaml -p metrics_port:=9464` with a ledger, 120 s of
//! `bags/strapdown_20min` played into it at its recorded pace, Prometheus (Debian's
//! `prometheus`) scraping it every second with the shipped alert rules. Then, through
//! Prometheus's HTTP API:
//! - every metric of docs/metrics.md is there with its type and labels;
//! - the channels' level series equal the states' levels at the stamps scraped with
//!   them (replay's states of the same messages);
//! - every PromQL expression of the Grafana dashboard and of the alert rules returns
//!   data (`tests/python/promql_check.py`);
//! - the endpoint, read directly, parses with Python's `prometheus_client` in both
//!   formats (`tests/python/metrics_check.py`).
//!
//! Needs root (`ip netns add`) and `prometheus` on the PATH; skips with a message
//! otherwise, except under `CI`, where a missing Prometheus fails. Ignored by default:
//!
//! ```text
//! cargo test --release --test node_metrics -- --ignored --nocapture
//! ```
//!
//! `INS_HEALTH_METRICS_SECONDS` (default 120) sets how much of the bag is played.

mod common;

use common::netns::{Netns, Reap, is_root, replay_states};
use common::{root, scratch};

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ins_health::params::Params;

const BIN: &str = env!("CARGO_BIN_EXE_ins-health");
const NODE: &str = "127.0.0.1:9464";
const PROMETHEUS: &str = "127.0.0.1:9090";

type Error = Box<dyn std::error::Error>;

/// `GET url` from inside the namespace (curl, bounded), as JSON.
fn get_json(ns: &Netns, url: &str) -> Result<serde_json::Value, Error> {
    let out = ns
        .exec("curl")
        .args(["-sSf", "--max-time", "10", "-g", url])
        .stdin(Stdio::null())
        .output()?;
    if !out.status.success() {
        return Err(format!("curl {url}: {}", String::from_utf8_lossy(&out.stderr)).into());
    }
    Ok(serde_json::from_slice(&out.stdout)?)
}

/// Prometheus's `data` of an API answer with status "success".
fn api(ns: &Netns, path_and_query: &str) -> Result<serde_json::Value, Error> {
    let v = get_json(ns, &format!("http://{PROMETHEUS}{path_and_query}"))?;
    if v["status"] != "success" {
        return Err(format!("{path_and_query}: {v}").into());
    }
    Ok(v["data"].clone())
}

/// Percent-encodes a PromQL expression for a query string.
fn enc(q: &str) -> String {
    q.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                (b as char).to_string()
            }
            _ => format!("%{b:02X}"),
        })
        .collect()
}

/// `(time s, value)` of each series of a range query, keyed by the `channel` label.
fn range(
    ns: &Netns,
    query: &str,
    (start, end): (f64, f64),
) -> Result<BTreeMap<String, Vec<(f64, f64)>>, Error> {
    let data = api(
        ns,
        &format!(
            "/api/v1/query_range?query={}&start={start:.3}&end={end:.3}&step=1",
            enc(query)
        ),
    )?;
    let mut out = BTreeMap::new();
    for s in data["result"].as_array().into_iter().flatten() {
        let channel = s["metric"]["channel"].as_str().unwrap_or("").to_string();
        let points = s["values"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|p| {
                let t = p.get(0)?.as_f64()?;
                let v: f64 = p.get(1)?.as_str()?.parse().ok()?;
                Some((t, v))
            })
            .collect();
        out.insert(channel, points);
    }
    Ok(out)
}

fn unix_now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The shipped Prometheus configuration with the test's scrape interval and the
/// shipped rules at their absolute path.
fn prometheus_config(dir: &Path) -> Result<std::path::PathBuf, Error> {
    let rules = root().join("config/prometheus/ins_health.rules.yml");
    let text = format!(
        "global:\n  scrape_interval: 1s\n  evaluation_interval: 1s\n\
         rule_files:\n  - {}\n\
         scrape_configs:\n  - job_name: ins_health\n    static_configs:\n      - targets: ['{NODE}']\n",
        rules.display()
    );
    let path = dir.join("prometheus.yml");
    std::fs::write(&path, text)?;
    Ok(path)
}

fn have(program: &str) -> bool {
    Command::new(program)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok()
}

#[test]
#[ignore = "needs root and Prometheus: a network namespace with a node and a Prometheus server"]
fn dds_prometheus_scrapes_the_node() -> Result<(), Error> {
    if !is_root() {
        eprintln!("SKIPPED prometheus_scrapes_the_node: not root (it needs `ip netns add`)");
        return Ok(());
    }
    if !have("prometheus") {
        assert!(
            std::env::var_os("CI").is_none(),
            "prometheus is not installed (.ci/run installs Debian's package)"
        );
        eprintln!("SKIPPED prometheus_scrapes_the_node: no `prometheus` on the PATH");
        return Ok(());
    }
    let seconds: f64 = std::env::var("INS_HEALTH_METRICS_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(120.0);
    let ns = Netns::new(&format!("insh-prom-{}", std::process::id()))?;
    let domain = 160 + u16::try_from(std::process::id() % 40)?;
    let tmp = scratch("prometheus");
    let bag = root().join("bags/strapdown_20min");
    // The shipped strapdown parameters for the unit `unit-ci`, whose ledger holds one
    // earlier flight (the whole bag, replayed), so that the unit's values are there.
    let params_file = tmp.join("params.yaml");
    let shipped = std::fs::read_to_string(root().join("config/strapdown.yaml"))?;
    std::fs::write(&params_file, format!("{shipped}    hardware_id: unit-ci\n"))?;
    let ledger = tmp.join("ledger.sqlite");
    let status = Command::new(BIN)
        .arg("replay")
        .arg(&bag)
        .arg("--params-file")
        .arg(&params_file)
        .arg("--ledger")
        .arg(&ledger)
        .arg("--output")
        .arg(tmp.join("earlier_flight"))
        .stdout(Stdio::null())
        .status()?;
    assert!(status.success(), "replay into the ledger: {status}");

    let mut prometheus = Reap(
        ns.exec("prometheus")
            .arg(format!(
                "--config.file={}",
                prometheus_config(&tmp)?.display()
            ))
            .arg(format!(
                "--storage.tsdb.path={}",
                tmp.join("tsdb").display()
            ))
            .arg(format!("--web.listen-address={PROMETHEUS}"))
            .arg("--log.level=warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()?,
    );
    let mut node = Reap(
        ns.ros(BIN, domain)
            .args(["node", "--ros-args", "--params-file"])
            .arg(&params_file)
            .args(["-p", "metrics_port:=9464", "-p", "hardware_id:=unit-ci"])
            .args(["-p", "input_reliability:=reliable", "-p"])
            .arg(format!("ledger_path:={}", ledger.display()))
            .spawn()?,
    );
    // Prometheus answers once its rules loaded and the node is its target.
    let t0 = Instant::now();
    loop {
        if let Ok(d) = api(&ns, "/api/v1/targets")
            && d["activeTargets"]
                .as_array()
                .is_some_and(|a| a.iter().any(|t| t["health"] == "up"))
        {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "Prometheus never scraped the node"
        );
        assert!(prometheus.0.try_wait()?.is_none(), "prometheus exited");
        assert!(node.0.try_wait()?.is_none(), "the node exited");
        std::thread::sleep(Duration::from_millis(250));
    }

    let start = unix_now();
    let mut play = Reap(
        ns.ros(BIN, domain)
            .stdout(Stdio::null())
            .arg("play")
            .arg(&bag)
            .args([
                "--reliable",
                "--delay",
                "0.5",
                "--wait-for-subscribers",
                "1",
            ])
            .args(["--until", &seconds.to_string(), "--topics"])
            .args(["/ins/velocity", "/aid/velocity", "/ins/imu", "/ins/fix"])
            .spawn()?,
    );
    play.wait(Duration::from_secs_f64(seconds + 90.0))?;
    // The aid stops: STALE after aid_timeout (2 s), seen by a few more scrapes.
    std::thread::sleep(Duration::from_secs(6));
    let end = unix_now();

    // The endpoint itself, parsed by another client library (both formats).
    let python = root().join(".venv/bin/python");
    let python = python
        .exists()
        .then(|| python.to_string_lossy().into_owned());
    if python.is_none() {
        assert!(
            std::env::var_os("CI").is_none(),
            "no .venv (tests/python/run.sh makes it): the Python checks cannot be skipped in CI"
        );
        eprintln!("SKIPPED the Python checks (the parse and the PromQL expressions): no .venv");
    }
    // A script of tests/python/ in the namespace (the node and Prometheus are there),
    // which must succeed.
    let check = |script: &str, args: &[&str]| -> Result<(), Error> {
        let Some(python) = &python else {
            return Ok(());
        };
        let status = ns
            .exec(python)
            .current_dir(root())
            .arg(format!("tests/python/{script}"))
            .args(args)
            .status()?;
        assert!(status.success(), "{script}: {status}");
        Ok(())
    };
    check(
        "metrics_check.py",
        &[
            "--url",
            &format!("http://{NODE}/metrics"),
            "--contract",
            "docs/metrics.md",
            "--hardware-id",
            "unit-ci",
        ],
    )?;

    // Every metric of the contract, with its type, from Prometheus's metadata.
    let metadata = api(&ns, "/api/v1/metadata")?;
    let types: HashMap<String, String> = metadata
        .as_object()
        .into_iter()
        .flatten()
        .filter_map(|(name, v)| Some((name.clone(), v.get(0)?["type"].as_str()?.to_string())))
        .collect();
    let contract = contract()?;
    let mut missing = Vec::new();
    for (name, ty, labels) in &contract {
        // OpenMetrics names a counter's family without `_total`, an info without `_info`.
        let family = match ty.as_str() {
            "counter" => name.trim_end_matches("_total"),
            "info" => name.trim_end_matches("_info"),
            _ => name.as_str(),
        };
        let got = types.get(family).or_else(|| types.get(name.as_str()));
        let type_ok = match (ty.as_str(), got.map(String::as_str)) {
            ("info", Some("info" | "gauge")) => true,
            (want, Some(got)) => want == got,
            (_, None) => false,
        };
        let series_name = if ty == "histogram" {
            format!("{name}_bucket")
        } else {
            name.clone()
        };
        let series = api(
            &ns,
            &format!("/api/v1/series?match[]={}&start={start}", enc(&series_name)),
        )?;
        let series = series.as_array().cloned().unwrap_or_default();
        let labels_ok = !series.is_empty()
            && series.iter().all(|s| {
                s["hardware_id"] == "unit-ci" && labels.iter().all(|l| s.get(l.as_str()).is_some())
            });
        if !type_ok || !labels_ok {
            missing.push(format!(
                "{name} ({ty}, labels {labels:?}): type {got:?}, {} series {:?}",
                series.len(),
                series.first()
            ));
        }
    }
    assert!(
        missing.is_empty(),
        "{} of {} metrics missing or wrong:\n{}",
        missing.len(),
        contract.len(),
        missing.join("\n")
    );
    eprintln!(
        "{} metrics of docs/metrics.md in Prometheus with their types and labels",
        contract.len()
    );

    // The level series against the states' levels at the stamps scraped with them.
    let params = Params::from_yaml_file(&params_file, "ins_health")?;
    let states = replay_states(&bag, &params, seconds);
    let by_stamp: HashMap<i64, [u8; 2]> = states
        .iter()
        .map(|h| {
            let l = |i: usize| h.channels.get(i).map_or(255, |c| c.level);
            (h.header.stamp.as_nanos() / 1_000_000, [l(0), l(1)])
        })
        .collect();
    let last_stamp = states
        .last()
        .map_or(0, |h| h.header.stamp.as_nanos() / 1_000_000);
    let stamps = range(
        &ns,
        "ins_health_state_timestamp_seconds{job=\"ins_health\"}",
        (start, end),
    )?;
    let stamps = stamps.values().next().cloned().unwrap_or_default();
    let last_scraped = stamps
        .iter()
        .map(|&(_, s)| (s * 1e3).round() as i64)
        .max()
        .unwrap_or(0);
    assert_eq!(
        last_scraped, last_stamp,
        "the last state scraped is not replay's last (ms)"
    );
    let levels = range(&ns, "ins_health_level{job=\"ins_health\"}", (start, end))?;
    let (mut compared, mut stale) = (0, 0);
    let mut seen = std::collections::BTreeSet::new();
    for (i, axis) in ["east", "north"].iter().enumerate() {
        let series: HashMap<u64, f64> = levels
            .get(*axis)
            .into_iter()
            .flatten()
            .map(|&(t, v)| (t.to_bits(), v))
            .collect();
        for &(t, stamp_s) in &stamps {
            let Some(&level) = series.get(&t.to_bits()) else {
                continue;
            };
            let stamp_ms = (stamp_s * 1e3).round() as i64;
            let Some(want) = by_stamp.get(&stamp_ms) else {
                panic!("a scraped stamp {stamp_s} s that replay has no state for");
            };
            seen.insert(stamp_ms);
            if level == 3.0 && stamp_ms == last_stamp {
                // STALE after the last state: decided at a tick, as it must be.
                stale += 1;
                continue;
            }
            assert_eq!(
                level,
                f64::from(want[i]),
                "{axis} level at t = {t} (stamp {stamp_s} s)"
            );
            compared += 1;
        }
    }
    eprintln!(
        "levels: {compared} scraped points equal to the states' at {} stamps, {stale} STALE after the last state; {} states replayed",
        seen.len(),
        states.len()
    );
    assert!(
        seen.len() as f64 >= 0.8 * seconds,
        "only {} distinct stamps scraped in {seconds} s",
        seen.len()
    );
    assert!(stale > 0, "no channel went STALE after the bag ended");

    // Every PromQL expression of the dashboard and of the alert rules returns data.
    check(
        "promql_check.py",
        &[
            "--prometheus",
            &format!("http://{PROMETHEUS}"),
            "--time",
            &format!("{end:.3}"),
        ],
    )?;

    node.term(Duration::from_secs(3))?;
    prometheus.term(Duration::from_secs(10))?;
    Ok(())
}

/// docs/metrics.md's table: (sample name, type, labels besides `hardware_id`), a row
/// for each name of a row that names several.
fn contract() -> Result<Vec<(String, String, Vec<String>)>, Error> {
    let text = std::fs::read_to_string(root().join("docs/metrics.md"))?;
    let mut out = Vec::new();
    for line in text.lines().filter(|l| l.starts_with("| `ins_health_")) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let (Some(names), Some(ty), Some(labels)) = (cells.get(1), cells.get(2), cells.get(3))
        else {
            continue;
        };
        let ty = if ty.contains("info") {
            "info"
        } else {
            ty.split_whitespace().next().unwrap_or("")
        };
        let labels: Vec<String> = labels
            .split(',')
            .map(|l| l.trim().trim_matches('`').to_string())
            .filter(|l| !l.is_empty())
            .collect();
        for name in expand(names) {
            out.push((name, ty.to_string(), labels.clone()));
        }
    }
    Ok(out)
}

/// The metric names of a table cell (every name spelled out, in backticks).
fn expand(cell: &str) -> Vec<String> {
    cell.split('`')
        .skip(1)
        .step_by(2)
        .filter(|n| n.starts_with("ins_health_"))
        .map(str::to_string)
        .collect()
}
