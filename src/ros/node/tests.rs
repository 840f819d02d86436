//! Tests of the node's pipeline without DDS: stamps from CDR, live equals replay,
//! STALE when the aid stalls.

use super::*;
use crate::io::msgs::header_stamp_ns;
use crate::io::msgs::{Header, Time, Twist, TwistStamped, Vector3, encode_cdr};
use crate::io::pipeline::{self, Pipeline};
use crate::sim::{SimConfig, Simulator};

fn twist(stamp_ns: i64, v: [f64; 3]) -> Vec<u8> {
    let m = TwistStamped {
        header: Header {
            stamp: Time::from_nanos(stamp_ns),
            frame_id: "enu".into(),
        },
        twist: Twist {
            linear: Vector3 {
                x: v[0],
                y: v[1],
                z: v[2],
            },
            ..Twist::default()
        },
    };
    encode_cdr(&m).unwrap_or_default()
}

#[test]
fn stamp_from_cdr() {
    assert_eq!(
        header_stamp_ns(&twist(12_345_678_901, [0.0; 3])),
        Some(12_345_678_901)
    );
    assert_eq!(header_stamp_ns(&[0, 1, 0, 0, 1]), None);
    assert_eq!(header_stamp_ns(&[]), None);
}

/// Same messages, node time anything: the same states as the pipeline fed log time
/// (= stamps) like replay does.
#[test]
fn live_equals_replay_states() {
    let params = Params::paper();
    let mut replay = Pipeline::new(&params).unwrap();
    let mut live = LivePipeline::new(&params).unwrap();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let mut wall = 1_000_000_000_000_i64;
    for ev in Simulator::new(SimConfig::paper(120.0, 3)) {
        let (topic, s) = ev.on_default_topic();
        let cdr = twist(s.stamp_ns, s.velocity);
        for o in replay.on_message(topic, s.stamp_ns, &cdr) {
            if let pipeline::Output::State(h) = o {
                a.push(*h);
            }
        }
        wall += 7_000_000; // played faster than real time
        for o in live.on_message(topic, wall, &cdr) {
            if let Output::State(h) = o {
                b.push(*h);
            }
        }
        let _ = live.on_time(wall + 1_000_000);
    }
    assert!(a.len() > 1000);
    assert_eq!(a, b);
}

/// Aid stops, INS goes on: STALE within aid_timeout (+ a tick); everything stops:
/// wall time carries the mapping on.
#[test]
fn stale_when_aid_stalls() {
    let params = Params::paper();
    let timeout = crate::estimation::units::s_to_ns(params.estimator.aid_timeout);
    let stale = |out: &[Output]| {
        out.iter().any(|o| {
            matches!(o, Output::Diagnostics(d)
                if d.status.iter().any(|s| s.level == crate::estimation::health::Level::Stale.as_u8()))
        })
    };
    for ins_goes_on in [true, false] {
        let mut live = LivePipeline::new(&params).unwrap();
        let mut stale_at = None;
        let mut last_aid = 0;
        let mut t0 = None;
        let wall0 = 5_000_000_000_000_i64;
        let mut wall = wall0;
        for ev in Simulator::new(SimConfig::paper(60.0, 4)) {
            let (topic, s) = ev.on_default_topic();
            let aid = topic.starts_with("/aid");
            let t0 = *t0.get_or_insert(s.stamp_ns);
            if s.stamp_ns - t0 > 30_000_000_000 && (aid || !ins_goes_on) {
                continue;
            }
            if aid {
                last_aid = s.stamp_ns;
            }
            wall = wall0 + (s.stamp_ns - t0);
            let mut out = live.on_message(topic, wall, &twist(s.stamp_ns, s.velocity));
            out.extend(live.on_time(wall));
            if stale_at.is_none() && stale(&out) {
                stale_at = live.stamp_time(wall);
            }
        }
        for k in 0..100 {
            let now = wall + k * 100_000_000;
            let out = live.on_time(now);
            if stale_at.is_none() && stale(&out) {
                stale_at = live.stamp_time(now);
            }
        }
        let t = stale_at.unwrap_or(i64::MAX);
        assert!(
            t - last_aid <= timeout + 200_000_000,
            "ins_goes_on {ins_goes_on}: stale {} ns after the last aid",
            t.saturating_sub(last_aid)
        );
    }
}

fn fly_live(params: &Params, seconds: f64, seed: u64) -> (LivePipeline, Vec<Output>) {
    let mut live = LivePipeline::new(params).unwrap();
    let mut out = Vec::new();
    for ev in Simulator::new(SimConfig::paper(seconds, seed)) {
        let (topic, s) = ev.on_default_topic();
        out.extend(live.on_message(topic, s.stamp_ns, &twist(s.stamp_ns, s.velocity)));
    }
    (live, out)
}

fn ledger_status(out: &[Output]) -> Option<msgs::DiagnosticStatus> {
    out.iter().rev().find_map(|o| match o {
        Output::Diagnostics(d) => d
            .status
            .iter()
            .find(|s| s.name == "ins_health: ledger")
            .cloned(),
        _ => None,
    })
}

/// With `ledger_path` the node writes its flight (periodically and at shutdown), the
/// next flight loads it as the prior; a corrupt file is a WARN and the node runs on.
#[test]
fn the_node_writes_its_flight_and_a_corrupt_ledger_is_a_warning() {
    let dir = std::env::temp_dir().join(format!("ins-health-node-ledger-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut params = Params::paper();
    params.io.ledger_period = 30.0;
    let ledgers =
        crate::ledger::postgres::test_ledgers(&dir.join("ledger.sqlite"), "insh_unit_node")
            .unwrap();
    for location in ledgers {
        params.io.ledger_path = location;
        let (mut live, out) = fly_live(&params, 120.0, 5);
        let status = ledger_status(&out).unwrap();
        assert_eq!(status.level, msgs::DiagnosticStatus::OK, "{status:?}");
        // Written during the flight already (every 30 s of message time).
        let l = crate::ledger::Ledger::open(&params.io.ledger_path).unwrap();
        let during = l.flights("ins").unwrap();
        assert_eq!(during.len(), 1);
        assert!(during[0].aid_hours > 0.0 && during[0].aid_hours < 120.0 / 3600.0);
        let end = live.on_shutdown(0);
        assert!(ledger_status(&end).is_some());
        let after = l.flights("ins").unwrap();
        assert_eq!(after.len(), 1, "the same flight, rewritten");
        assert!(after[0].aid_hours > during[0].aid_hours);
        // The next flight: the first one is its prior, and the unit's values are out.
        let (_, out) = fly_live(&params, 30.0, 6);
        assert_eq!(ledger_status(&out).unwrap().values[0].value, "1");
        let unit = out.iter().rev().find_map(|o| match o {
            Output::Diagnostics(d) => d.status.iter().find_map(|s| {
                s.values
                    .iter()
                    .find(|kv| kv.key == "unit_tau_w_s")
                    .map(|kv| kv.value.clone())
            }),
            _ => None,
        });
        assert!(unit.is_some_and(|v| v.parse::<f64>().is_ok_and(|t| t > 0.0)));
        // And in the states: the unit (the first flight and this one) and the trend.
        let state = out
            .iter()
            .rev()
            .find_map(|o| match o {
                Output::State(h) => Some(h),
                _ => None,
            })
            .unwrap();
        assert_eq!(state.unit_flights, vec![1, 1]);
        for k in 0..2 {
            assert!(
                state.unit_tau_w_lo[k] <= state.unit_tau_w[k]
                    && state.unit_tau_w[k] <= state.unit_tau_w_hi[k]
                    && state.unit_sigma_w_lo[k] < state.unit_sigma_w_hi[k]
                    && state.unit_hours[k] > after[0].aid_hours,
                "{state:?}"
            );
            assert!(state.trend_statistic[k] >= 0.0 && state.trend_threshold[k] > 0.0);
            assert_eq!(
                state.drift_model_changed[k],
                state.trend_statistic[k] > state.trend_threshold[k]
            );
        }
    }
    // Without a ledger the unit's fields are empty.
    params.io.ledger_path = String::new();
    let (_, out) = fly_live(&params, 30.0, 6);
    assert!(out.iter().all(|o| match o {
        Output::State(h) => h.unit_flights.is_empty() && h.trend_statistic.is_empty(),
        _ => true,
    }));
    // A corrupt file: WARN naming it, and the node still runs.
    let bad = dir.join("bad.sqlite");
    std::fs::write(&bad, [7u8; 4096]).unwrap();
    params.io.ledger_path = bad.to_string_lossy().into_owned();
    let (_, out) = fly_live(&params, 30.0, 7);
    let status = ledger_status(&out).unwrap();
    assert_eq!(status.level, msgs::DiagnosticStatus::WARN);
    assert!(
        status.message.contains("bad.sqlite")
            && status.message.contains("without the unit's prior"),
        "{}",
        status.message
    );
    assert!(out.iter().any(|o| matches!(o, Output::State(_))));
    // A database server that is not there (nothing listens on port 1): the same.
    params.io.ledger_path = "postgresql://ins:secret@127.0.0.1:1/fleet".into();
    let (_, out) = fly_live(&params, 30.0, 7);
    let status = ledger_status(&out).unwrap();
    assert_eq!(status.level, msgs::DiagnosticStatus::WARN);
    assert!(
        status.message.contains("127.0.0.1:1") && !status.message.contains("secret"),
        "{}",
        status.message
    );
    assert!(out.iter().any(|o| matches!(o, Output::State(_))));
    let _ = std::fs::remove_dir_all(&dir);
}
