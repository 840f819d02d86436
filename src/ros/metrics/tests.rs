use std::io::{Read, Write};

use super::*;
use crate::io::msgs::Time;

/// `GET path` on the endpoint with an optional `Accept`, over a real socket:
/// (status line, content type, body).
fn get(port: u16, path: &str, accept: Option<&str>) -> (String, String, String) {
    let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).expect("connect");
    s.set_read_timeout(Some(std::time::Duration::from_secs(5)))
        .expect("timeout");
    let accept = accept.map_or(String::new(), |a| format!("Accept: {a}\r\n"));
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n{accept}Connection: close\r\n\r\n"
    )
    .expect("request");
    let mut text = String::new();
    s.read_to_string(&mut text).expect("response");
    let (head, body) = text.split_once("\r\n\r\n").expect("head and body");
    let status = head.lines().next().unwrap_or_default().to_string();
    let content_type = head
        .lines()
        .find_map(|l| {
            let (k, v) = l.split_once(':')?;
            k.eq_ignore_ascii_case("content-type")
                .then(|| v.trim().to_string())
        })
        .unwrap_or_default();
    (status, content_type, body.to_string())
}

fn started(hardware_id: &str) -> Metrics {
    let mut params = Params::default();
    params.io.hardware_id = hardware_id.into();
    Metrics::start_on(&params, 0).expect("endpoint on a free port")
}

/// A paper-model state with the east channel at WARN.
fn state(stamp_s: i32) -> InsHealth {
    let channel = |axis: &str, level: u8| ChannelHealth {
        axis: axis.into(),
        tau_w: 360.0,
        tau_w_lo: 100.0,
        tau_w_hi: 1000.0,
        sigma_w: 4.8e-8,
        glr: 20.5,
        glr_threshold: 18.4,
        level,
        model_mismatch: level == 1,
        ..ChannelHealth::default()
    };
    let mut h = InsHealth {
        header: crate::io::msgs::Header {
            stamp: Time {
                sec: stamp_s,
                nanosec: 500_000_000,
            },
            frame_id: "enu".into(),
        },
        level: 1,
        channels: vec![channel("east", 1), channel("north", 0)],
        error_model: "paper".into(),
        azimuth_error: f64::NAN,
        ..InsHealth::default()
    };
    h.inputs.ins.accepted = 10;
    h.inputs.aid.non_finite = 3;
    h
}

/// The value of the series `name{labels}` in a 0.0.4 or OpenMetrics text.
fn value(text: &str, series: &str) -> Option<f64> {
    text.lines()
        .find_map(|l| l.strip_prefix(series)?.strip_prefix(' '))
        .and_then(|v| v.parse().ok())
}

#[test]
fn metrics_follow_the_states_and_the_level_changes() {
    let m = started("unit-7");
    let (status, content_type, body) = get(m.port(), "/metrics", None);
    assert!(status.contains("200"), "{status}");
    assert!(
        content_type.starts_with("text/plain; version=0.0.4"),
        "{content_type}"
    );
    // Before any state: the build, the counters at 0, the histogram, no state gauges.
    assert_eq!(
        value(&body, r#"ins_health_states_total{hardware_id="unit-7"}"#),
        Some(0.0),
        "{body}"
    );
    assert!(body.contains(r#"ins_health_build_info{hardware_id="unit-7",version=""#));
    assert!(!body.contains("ins_health_glr{"), "{body}");

    m.observe(&[Output::State(Box::new(state(100)))]);
    m.latency(30e-6);
    let (_, _, body) = get(m.port(), "/metrics", None);
    let east = r#"{hardware_id="unit-7",channel="east"}"#;
    assert_eq!(value(&body, &format!("ins_health_level{east}")), Some(1.0));
    assert_eq!(value(&body, &format!("ins_health_glr{east}")), Some(20.5));
    assert_eq!(
        value(
            &body,
            "ins_health_state_timestamp_seconds{hardware_id=\"unit-7\"}"
        ),
        Some(100.5)
    );
    assert_eq!(
        value(
            &body,
            r#"ins_health_flag{hardware_id="unit-7",channel="east",flag="model_mismatch"}"#
        ),
        Some(1.0)
    );
    assert_eq!(
        value(
            &body,
            r#"ins_health_inputs_rejected_total{hardware_id="unit-7",source="aid",reason="non_finite"}"#
        ),
        Some(3.0)
    );
    assert!(body.contains("# TYPE ins_health_inputs_rejected_total counter"));
    assert!(body.contains("# TYPE ins_health_processing_latency_seconds histogram"));
    // 30 us: not in the 25 us bucket, in the 50 us one.
    for (le, n) in [("2.5e-05", 0.0), ("5e-05", 1.0)] {
        let series = format!(
            r#"ins_health_processing_latency_seconds_bucket{{hardware_id="unit-7",le="{le}"}}"#
        );
        assert_eq!(value(&body, &series), Some(n), "{series}");
    }
    // The paper model has no azimuth error, and a NaN is left out, not sent.
    assert!(!body.contains("ins_health_azimuth_error"), "{body}");
    assert!(!body.contains("NaN"), "{body}");

    // A STALE decided at a tick, with no state: the level follows, the change counts.
    m.observe(&[Output::Event(Event::LevelChanged {
        stamp_ns: 103_000_000_000,
        channel: 1,
        from: Level::Ok,
        to: Level::Stale,
        reason: "no aid".into(),
    })]);
    let (_, _, body) = get(m.port(), "/metrics", None);
    let north = r#"{hardware_id="unit-7",channel="north"}"#;
    assert_eq!(value(&body, &format!("ins_health_level{north}")), Some(3.0));
    assert_eq!(
        value(
            &body,
            r#"ins_health_level_changes_total{hardware_id="unit-7",channel="north",to="STALE"}"#
        ),
        Some(1.0)
    );
    assert_eq!(
        value(
            &body,
            r#"ins_health_flag{hardware_id="unit-7",channel="north",flag="stale"}"#
        ),
        Some(1.0)
    );
    assert_eq!(
        value(&body, "ins_health_states_total{hardware_id=\"unit-7\"}"),
        Some(1.0)
    );
}

#[test]
fn openmetrics_when_asked_and_404_elsewhere() {
    let m = started("ins");
    m.observe(&[Output::State(Box::new(state(5)))]);
    let (status, content_type, body) = get(
        m.port(),
        "/metrics",
        Some("application/openmetrics-text;version=1.0.0,text/plain;version=0.0.4;q=0.5"),
    );
    assert!(status.contains("200"), "{status}");
    assert!(
        content_type.starts_with("application/openmetrics-text; version=1.0.0"),
        "{content_type}"
    );
    assert!(body.ends_with("# EOF\n"), "{body}");
    // OpenMetrics names a counter's family without `_total`, its sample with it.
    assert!(body.contains("# TYPE ins_health_states counter"), "{body}");
    assert!(body.contains("ins_health_states_total{"), "{body}");
    assert!(body.contains("# TYPE ins_health_build info"), "{body}");

    let (status, _, body) = get(m.port(), "/other", None);
    assert!(status.contains("404"), "{status}");
    assert!(body.contains("/metrics"));
}

#[test]
fn off_by_default_and_a_bad_address_is_a_clear_error() {
    assert!(Metrics::start(&Params::default()).expect("off").is_none());
    let mut params = Params::default();
    params.io.metrics_port = 9464;
    params.io.metrics_address = "not-an-ip".into();
    let e = Metrics::start(&params).expect_err("bad address");
    assert!(e.to_string().contains("not-an-ip"), "{e}");
    // A port taken by another socket: the error names it.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let port = taken.local_addr().expect("addr").port();
    params.io.metrics_address = "127.0.0.1".into();
    params.io.metrics_port = usize::from(port);
    let e = Metrics::start(&params).expect_err("port in use");
    assert!(e.to_string().contains(&port.to_string()), "{e}");
}

#[test]
fn a_client_that_never_reads_stalls_only_itself() {
    let m = started("ins");
    m.observe(&[Output::State(Box::new(state(5)))]);
    // Requests pipelined without reading a byte: the answers fill its socket.
    let mut stuck = std::net::TcpStream::connect(("127.0.0.1", m.port())).expect("connect");
    let request = b"GET /metrics HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
    for _ in 0..200 {
        if stuck.write_all(request).is_err() {
            break;
        }
    }
    // Another scraper is answered meanwhile, every time.
    for _ in 0..20 {
        let (status, _, body) = get(m.port(), "/metrics", None);
        assert!(status.contains("200"), "{status}");
        assert!(body.contains("ins_health_glr{"), "{body}");
    }
    drop(stuck);
}
