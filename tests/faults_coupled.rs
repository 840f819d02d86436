//! Fault injection on the coupled model (the default): a short strapdown-simulated
//! flight (`ins_health::sim::strapdown`, reference profile at 55 deg N with turns; INS
//! velocity, IMU and position 10 Hz, GNSS velocity 2 Hz, fixed seed) goes through the
//! message pipeline as CDR messages, with one fault injected into the IMU
//! (`sensor_msgs/Imu`) or position (`sensor_msgs/NavSatFix`) input. Each test checks
//! what a user sees: the rejection counters and events, the level and the
//! `/diagnostics` inputs status (which names the input that went unused, since when
//! and what the model does without it), that no drift flag (mismatch, edge) is raised
//! by the input fault, and how far the estimate ends from the clean run's.

use std::sync::OnceLock;

use ins_health::convert::encode_velocity;
use ins_health::estimator::{
    Event, ImuSample, Input, InputCounters, PositionSample, RejectReason, Source, VelocitySample,
};
use ins_health::health::Level;
use ins_health::msgs::{
    self, DiagnosticArray, DiagnosticStatus, Header, Imu, InsHealth, NavSatFix, NavSatStatus,
    Quaternion, Time, Vector3,
};
use ins_health::params::{Frame, Params, VelocityMsgType};
use ins_health::pipeline::{INPUT_UNUSED_WARN_S, Output, Pipeline};
use ins_health::sim::{StrapdownInputs, strapdown};

/// One second, ns.
const S: i64 = 1_000_000_000;
/// The clean flight, s: long enough for minutes of silence and the way back after it.
const FLIGHT_S: f64 = 480.0;
/// `diagnostic_msgs/DiagnosticStatus` levels.
const OK: u8 = 0;
const WARN: u8 = 1;
const ERROR: u8 = 2;
/// `sensor_msgs/NavSatStatus.STATUS_NO_FIX`.
const STATUS_NO_FIX: i8 = -1;

const IMU_TOPIC: &str = "/ins/imu";
const FIX_TOPIC: &str = "/ins/fix";

/// One input message before encoding (velocities ENU).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Msg {
    Ins(VelocitySample),
    Aid(VelocitySample),
    Imu(ImuSample),
    Fix(PositionSample, i8),
}

impl Msg {
    fn stamp_ns(&self) -> i64 {
        match self {
            Msg::Ins(s) | Msg::Aid(s) => s.stamp_ns,
            Msg::Imu(s) => s.stamp_ns,
            Msg::Fix(s, _) => s.stamp_ns,
        }
    }
}

/// A message as delivered: at `time_ns` (the bag's log time, the node's receive time).
#[derive(Debug, Clone, Copy)]
struct Delivered {
    time_ns: i64,
    msg: Msg,
}

fn sim_config(duration_s: f64, ins_rate_hz: f64) -> strapdown::SimConfig {
    let mut c = strapdown::SimConfig::reference();
    c.duration_s = duration_s;
    c.imu_rate_hz = 2.0 * ins_rate_hz;
    c.ins_rate_hz = ins_rate_hz;
    c.gnss_rate_hz = 2.0;
    c.seed = 3;
    c
}

/// Stamp of the flight's start, ns.
fn t0() -> i64 {
    sim_config(1.0, 10.0).start_ns
}

/// Stamp `s` seconds into the flight, ns.
fn at(s: f64) -> i64 {
    t0() + (s * 1e9).round() as i64
}

/// Seconds into the flight of a stamp.
fn secs(t: i64) -> f64 {
    (t - t0()) as f64 / 1e9
}

fn enu(s: VelocitySample) -> VelocitySample {
    let v = s.velocity;
    VelocitySample {
        velocity: [v[1], v[0], -v[2]],
        frame: Frame::Enu,
        ..s
    }
}

/// The flight's messages in publication order, delivered at their stamps.
fn simulate(cfg: strapdown::SimConfig) -> Vec<Delivered> {
    let inputs = StrapdownInputs {
        imu: true,
        position: true,
    };
    let sim = strapdown::Simulator::new(cfg).expect("valid simulator configuration");
    sim.flat_map(|ev| inputs.inputs(&ev))
        .map(|i| {
            let msg = match i {
                Input::Ins(s) => Msg::Ins(enu(s)),
                Input::Aid(s) => Msg::Aid(enu(s)),
                Input::Imu(s) => Msg::Imu(s),
                Input::Position(s) => Msg::Fix(s, 0),
            };
            Delivered {
                time_ns: msg.stamp_ns(),
                msg,
            }
        })
        .collect()
}

/// The clean flight's messages (shared).
fn clean_flight() -> &'static [Delivered] {
    static F: OnceLock<Vec<Delivered>> = OnceLock::new();
    F.get_or_init(|| simulate(sim_config(FLIGHT_S, 10.0)))
}

/// The coupled model with the IMU (orientation body to NED, as the simulator's) and
/// the INS position; a small identification grid keeps the debug tests to seconds.
fn params(site_latitude: Option<f64>) -> Params {
    let mut p = Params::default();
    p.io.imu_topic = IMU_TOPIC.into();
    p.io.position_topic = FIX_TOPIC.into();
    p.io.imu_frame = Frame::Ned;
    p.estimator.tau_w_cells = 3;
    p.estimator.sigma_w_cells = 3;
    p.estimator.site_latitude = site_latitude;
    p
}

fn header(stamp_ns: i64, frame_id: &str) -> Header {
    Header {
        stamp: Time::from_nanos(stamp_ns),
        frame_id: frame_id.into(),
    }
}

fn encode(m: &Msg) -> (&'static str, Vec<u8>) {
    let velocity = |s: &VelocitySample| {
        encode_velocity(VelocityMsgType::TwistStamped, Frame::Enu, s).expect("encodes")
    };
    match m {
        Msg::Ins(s) => ("/ins/velocity", velocity(s)),
        Msg::Aid(s) => ("/aid/velocity", velocity(s)),
        Msg::Imu(s) => {
            let [x, y, z, w] = s.orientation;
            let f = s.specific_force.unwrap_or_default();
            let imu = Imu {
                header: header(s.stamp_ns, "body"),
                orientation: Quaternion { x, y, z, w },
                linear_acceleration: Vector3 {
                    x: f[0],
                    y: f[1],
                    z: f[2],
                },
                ..Imu::default()
            };
            (IMU_TOPIC, msgs::encode_cdr(&imu).expect("encodes"))
        }
        Msg::Fix(s, status) => {
            let fix = NavSatFix {
                header: header(s.stamp_ns, "gnss"),
                status: NavSatStatus {
                    status: *status,
                    service: 1,
                },
                latitude: s.latitude.to_degrees(),
                longitude: s.longitude.to_degrees(),
                altitude: s.height,
                ..NavSatFix::default()
            };
            (FIX_TOPIC, msgs::encode_cdr(&fix).expect("encodes"))
        }
    }
}

/// What a run produced.
struct Run {
    states: Vec<InsHealth>,
    /// (message time, the inputs status).
    inputs: Vec<(i64, DiagnosticStatus)>,
    events: Vec<Event>,
    decode_errors: Vec<(Source, String)>,
    counters: InputCounters,
}

impl Run {
    fn rejected(&self, source: Source, reason: RejectReason) -> usize {
        self.events
            .iter()
            .filter(|e| {
                matches!(e, Event::Rejected { source: s, reason: r, .. } if *s == source && *r == reason)
            })
            .count()
    }

    /// Level changes as (s into the flight, channel, to).
    fn changes(&self) -> Vec<(f64, usize, Level)> {
        self.events
            .iter()
            .filter_map(|e| match e {
                Event::LevelChanged {
                    stamp_ns,
                    channel,
                    to,
                    ..
                } => Some((secs(*stamp_ns), *channel, *to)),
                _ => None,
            })
            .collect()
    }

    /// The inputs status at the first diagnostics at or after `s` seconds.
    fn inputs_at(&self, s: f64) -> &DiagnosticStatus {
        let t = at(s);
        &self
            .inputs
            .iter()
            .find(|(time, _)| *time >= t)
            .unwrap_or_else(|| panic!("no diagnostics after {s} s"))
            .1
    }

    /// The first time (s into the flight) the inputs status was at `level`, and when it
    /// left it after that.
    fn inputs_level_span(&self, level: u8) -> Option<(f64, f64)> {
        let i = self.inputs.iter().position(|(_, d)| d.level == level)?;
        let end = self.inputs[i..]
            .iter()
            .find(|(_, d)| d.level != level)
            .map_or(f64::INFINITY, |(t, _)| secs(*t));
        Some((secs(self.inputs[i].0), end))
    }

    fn state_at(&self, s: f64) -> &InsHealth {
        let t = at(s);
        self.states
            .iter()
            .find(|h| h.header.stamp.as_nanos() >= t)
            .unwrap_or_else(|| panic!("no state after {s} s"))
    }

    /// No drift flag (mismatch, edge) in any state.
    fn assert_no_drift_flag(&self, label: &str) {
        for h in &self.states {
            for c in &h.channels {
                assert!(
                    !c.model_mismatch && !c.param_at_edge,
                    "{label}: drift flag at {} s: {}",
                    secs(h.header.stamp.as_nanos()),
                    c.message
                );
            }
        }
    }
}

fn run_with(flight: &[Delivered], p: &Params) -> Run {
    let mut order: Vec<&Delivered> = flight.iter().collect();
    // Delivery order: by delivery time, publication order among equals.
    order.sort_by_key(|d| d.time_ns);
    let mut pipe = Pipeline::new(p).expect("valid parameters");
    let mut run = Run {
        states: Vec::new(),
        inputs: Vec::new(),
        events: Vec::new(),
        decode_errors: Vec::new(),
        counters: InputCounters::default(),
    };
    for d in order {
        let (topic, cdr) = encode(&d.msg);
        for o in pipe.on_message(topic, d.time_ns, &cdr) {
            match o {
                Output::State(h) => run.states.push(*h),
                Output::Diagnostics(DiagnosticArray { status, .. }) => {
                    let s = status
                        .into_iter()
                        .find(|s| s.name == "ins_health: inputs")
                        .expect("an inputs status");
                    run.inputs.push((d.time_ns, s));
                }
                Output::Event(e) => run.events.push(e),
                Output::DecodeError { source, error, .. } => {
                    run.decode_errors.push((source, error));
                }
            }
        }
    }
    run.counters = *pipe.estimator().counters();
    run
}

fn run(flight: &[Delivered]) -> Run {
    run_with(flight, &params(None))
}

/// The clean flight's run (shared).
fn clean() -> &'static Run {
    static R: OnceLock<Run> = OnceLock::new();
    R.get_or_init(|| run(clean_flight()))
}

/// The largest difference of the coupled state from the clean run's at `s` seconds,
/// in the clean run's standard deviations.
fn distance(r: &Run, s: f64) -> f64 {
    let (a, b) = (r.state_at(s), clean().state_at(s));
    assert_eq!(a.header.stamp, b.header.stamp, "states at the same stamps");
    a.coupled_state
        .iter()
        .zip(&b.coupled_state)
        .zip(&b.coupled_sigma)
        .map(|((x, y), sd)| (x - y).abs() / sd)
        .fold(0.0, f64::max)
}

fn value<'a>(s: &'a DiagnosticStatus, key: &str) -> &'a str {
    s.values
        .iter()
        .find(|kv| kv.key == key)
        .map_or_else(|| panic!("no {key} in {s:?}"), |kv| kv.value.as_str())
}

fn in_window(d: &Delivered, from: f64, to: f64) -> bool {
    (at(from)..at(to)).contains(&d.msg.stamp_ns())
}

fn is_imu(d: &Delivered) -> bool {
    matches!(d.msg, Msg::Imu(_))
}

fn is_fix(d: &Delivered) -> bool {
    matches!(d.msg, Msg::Fix(..))
}

/// The flight with `f` applied to the messages `which` selects.
fn modified(which: impl Fn(&Delivered) -> bool, f: impl Fn(&mut Msg)) -> Vec<Delivered> {
    clean_flight()
        .iter()
        .map(|d| {
            let mut d = *d;
            if which(&d) {
                f(&mut d.msg);
            }
            d
        })
        .collect()
}

/// The inputs status is OK before the fault, WARN from `warn_from` to `ok_from`
/// seconds (within 1.5 s either way: the diagnostics and the updates come once a
/// second), and OK after.
fn assert_warned(r: &Run, warn_from: f64, ok_from: f64) {
    let (from, to) = r.inputs_level_span(WARN).expect("a WARN");
    assert!((from - warn_from).abs() <= 1.5, "WARN from {from} s");
    assert!((to - ok_from).abs() <= 1.5, "WARN until {to} s");
    assert!(
        r.inputs
            .iter()
            .all(|(t, d)| d.level == OK || (from..to).contains(&secs(*t))),
        "the inputs status is OK outside the fault"
    );
}

/// The clean flight: every input used, the inputs status OK throughout, the channels
/// OK (no flag), the coupled model on the IMU's attitude and the INS's latitude.
#[test]
fn the_clean_flight_uses_every_input_and_is_ok() {
    let r = clean();
    let n = |m: fn(&Delivered) -> bool| clean_flight().iter().filter(|d| m(d)).count() as u64;
    assert_eq!(r.counters.imu.accepted, n(is_imu));
    assert_eq!(r.counters.position.accepted, n(is_fix));
    assert_eq!(
        r.counters.imu.rejected() + r.counters.position.rejected(),
        0
    );
    assert!(r.inputs.iter().all(|(_, d)| d.level == OK));
    assert!(r.changes().is_empty(), "{:?}", r.changes());
    assert!(r.states.len() > 400);
    assert!(r.states.iter().all(|h| h.level == OK));
    assert!(
        r.states[1..]
            .iter()
            .all(|h| h.attitude_from_imu && h.position_from_ins)
    );
    r.assert_no_drift_flag("clean");
}

/// The IMU silent for 2 min (200-320 s) while the velocities flow: the attitude comes
/// from the flight path once the last one is 1 s old; the inputs status says so (WARN)
/// 10 s later (211 s) until the IMU is back; the channels stay OK; nothing is
/// rejected.
#[test]
fn a_silent_imu_is_reported_and_the_attitude_comes_from_the_flight_path() {
    let flight: Vec<Delivered> = clean_flight()
        .iter()
        .filter(|d| !(is_imu(d) && in_window(d, 200.0, 320.0)))
        .copied()
        .collect();
    let r = run(&flight);
    assert_eq!(
        r.counters.imu.accepted,
        clean().counters.imu.accepted - 1200
    );
    assert_eq!(r.counters.imu.rejected(), 0);
    assert_warned(&r, 201.0 + INPUT_UNUSED_WARN_S, 321.0);
    let d = r.inputs_at(319.0);
    assert!(
        d.message
            .contains("imu_topic /ins/imu silent for 119 s: attitude from the flight path"),
        "{}",
        d.message
    );
    let unused: f64 = value(d, "imu_unused_s").parse().expect("a number");
    assert!((117.0..120.0).contains(&unused), "{unused}");
    assert!(r.state_at(250.0).channels.iter().all(|c| c.level == OK));
    assert!(!r.state_at(250.0).attitude_from_imu);
    assert!(r.state_at(330.0).attitude_from_imu);
    assert!(r.changes().is_empty(), "{:?}", r.changes());
    r.assert_no_drift_flag("silent IMU");
    let end = distance(&r, FLIGHT_S - 1.0);
    eprintln!("silent IMU: at the end {end:.3} sd from the clean run");
    assert!(end < 0.2, "{end}");
}

/// Every `n`-th message of those `which` selects kept (by stamp on a grid of `period`
/// ns), the others dropped.
fn decimated(flight: &[Delivered], which: fn(&Delivered) -> bool, period: i64) -> Vec<Delivered> {
    flight
        .iter()
        .filter(|d| !which(d) || (d.msg.stamp_ns() - t0()) % period == 0)
        .copied()
        .collect()
}

/// The IMU at another rate than the INS velocity: 3x faster (30 Hz against 10 Hz) and
/// 4x slower (2.5 Hz). Every sample is taken; the attitude and specific force come
/// from the IMU throughout; the estimate stays with the run at the INS's rate.
#[test]
fn an_imu_at_another_rate_than_the_ins_is_used_as_it_comes() {
    // 3x faster: a 30 Hz INS whose velocity and position are kept at 10 Hz, against
    // the same flight with its IMU at 10 Hz too.
    let fast = simulate(sim_config(FLIGHT_S, 30.0));
    let at_10_hz = |d: &Delivered| matches!(d.msg, Msg::Ins(_) | Msg::Fix(..));
    let base = decimated(&fast, at_10_hz, S / 10);
    let reference = decimated(&base, is_imu, S / 10);
    let (f, r) = (run(&base), run(&reference));
    assert_eq!(f.counters.imu.accepted, 3 * r.counters.imu.accepted);
    assert_eq!(f.counters.imu.rejected(), 0);
    assert!(f.inputs.iter().all(|(_, d)| d.level == OK));
    assert!(f.states[1..].iter().all(|h| h.attitude_from_imu));
    assert!(f.changes().is_empty(), "{:?}", f.changes());
    f.assert_no_drift_flag("IMU 3x faster");
    let last = |x: &Run| x.states.last().cloned().expect("states");
    let (a, b) = (last(&f), last(&r));
    let d = a
        .coupled_state
        .iter()
        .zip(&b.coupled_state)
        .zip(&b.coupled_sigma)
        .map(|((x, y), sd)| (x - y).abs() / sd)
        .fold(0.0, f64::max);
    eprintln!("IMU 3x faster: at the end {d:.3} sd from the IMU at the INS rate");
    assert!(d < 0.05, "{d}");

    // 4x slower: every 4th IMU sample of the clean flight (2.5 Hz).
    let slow = decimated(clean_flight(), is_imu, 4 * S / 10);
    let s = run(&slow);
    assert_eq!(s.counters.imu.rejected(), 0);
    assert!(s.inputs.iter().all(|(_, d)| d.level == OK));
    // The attitude is at most 0.4 s old: always within the 1 s it may be.
    assert!(s.states[1..].iter().all(|h| h.attitude_from_imu));
    assert!(s.changes().is_empty(), "{:?}", s.changes());
    s.assert_no_drift_flag("IMU 4x slower");
    let d = distance(&s, FLIGHT_S - 1.0);
    eprintln!("IMU 4x slower: at the end {d:.3} sd from the clean run");
    assert!(d < 0.1, "{d}");
}

/// IMU samples out of order. Swapped in pairs (each pair's first delivered after the
/// second, 0.15 s late): a late sample is inserted where it belongs until an aid sample
/// has used its time, after which it is rejected `backwards` (counted, reported); no
/// level change. All 2 s late (a latency beyond the 1 s an attitude may be old): each
/// is taken (it is the newest) but none is recent at an aid sample's time; the inputs
/// status names the IMU unusable, late or on another clock, and the attitude comes
/// from the flight path.
#[test]
fn late_and_reordered_imu_samples_are_inserted_or_counted() {
    let swapped = modified_delivery(
        |d| is_imu(d) && ((d.msg.stamp_ns() - t0()) / (S / 10)) % 2 == 0,
        3 * S / 20,
    );
    let r = run(&swapped);
    let late = r.counters.imu.backwards;
    assert_eq!(r.counters.imu.rejected(), late);
    assert_eq!(
        r.rejected(Source::Imu, RejectReason::Backwards) as u64,
        late
    );
    assert_eq!(
        r.counters.imu.accepted + late,
        clean().counters.imu.accepted
    );
    // Only the samples whose time an aid sample (2 Hz) used before they came.
    assert!(late > 0 && late <= 2 * FLIGHT_S as u64, "{late}");
    assert!(r.inputs.iter().all(|(_, d)| d.level == OK));
    assert!(r.changes().is_empty(), "{:?}", r.changes());
    r.assert_no_drift_flag("swapped IMU");
    let d = distance(&r, FLIGHT_S - 1.0);
    eprintln!(
        "IMU pairs swapped: {late} late samples rejected; at the end {d:.4} sd from the clean run"
    );
    assert!(d < 0.05, "{d}");

    let delayed = modified_delivery(is_imu, 2 * S);
    let r = run(&delayed);
    assert_eq!(r.counters.imu.accepted, clean().counters.imu.accepted);
    let (from, _) = r.inputs_level_span(WARN).expect("a WARN");
    assert!(
        from <= 1.0 + INPUT_UNUSED_WARN_S + 1.5,
        "WARN from {from} s"
    );
    let d = r.inputs_at(FLIGHT_S - 2.0);
    assert_eq!(d.level, WARN);
    assert!(
        d.message.contains("imu_topic /ins/imu unusable for 478 s (")
            && d.message.contains(" taken but none within 1 s before an aid sample's INS time (late, or stamped on another clock)): attitude from the flight path"),
        "{}",
        d.message
    );
    assert!(r.states[10..].iter().all(|h| !h.attitude_from_imu));
    assert!(r.changes().is_empty(), "{:?}", r.changes());
    r.assert_no_drift_flag("IMU 2 s late");
    let d = distance(&r, FLIGHT_S - 1.0);
    eprintln!("IMU 2 s late: at the end {d:.3} sd from the clean run");
    assert!(d < 1.0, "{d}");
}

/// The clean flight with the messages `which` selects delivered `delay` ns late.
fn modified_delivery(which: impl Fn(&Delivered) -> bool, delay: i64) -> Vec<Delivered> {
    clean_flight()
        .iter()
        .map(|d| {
            let mut d = *d;
            if which(&d) {
                d.time_ns += delay;
            }
            d
        })
        .collect()
}

/// A bad IMU orientation for a minute each: NaN (100-160 s), all zeros (200-260 s),
/// norm 1.5 (300-360 s). Each sample is rejected `non_finite`; the inputs status
/// names the IMU unusable for that reason from 10 s into each minute until good
/// samples come back; the attitude comes from the flight path meanwhile; no level
/// change.
#[test]
fn a_nan_zero_or_non_unit_orientation_is_rejected_and_reported() {
    let bad = |d: &Delivered| {
        is_imu(d)
            && [100.0, 200.0, 300.0]
                .iter()
                .any(|&s| in_window(d, s, s + 60.0))
    };
    let flight = modified(bad, |m| {
        if let Msg::Imu(s) = m {
            let t = secs(s.stamp_ns);
            s.orientation = if t < 200.0 {
                [f64::NAN, 0.0, 0.0, 1.0]
            } else if t < 300.0 {
                [0.0; 4]
            } else {
                s.orientation.map(|q| 1.5 * q)
            };
        }
    });
    let r = run(&flight);
    assert_eq!(r.counters.imu.non_finite, 1800);
    assert_eq!(r.rejected(Source::Imu, RejectReason::NonFinite), 1800);
    assert_eq!(r.counters.imu.rejected(), 1800);
    for from in [100.0, 200.0, 300.0] {
        let d = r.inputs_at(from + 59.0);
        assert_eq!(d.level, WARN, "{from}: {}", d.message);
        // The messages since the last update that used the IMU: 59 s of them at 10 Hz,
        // less those that came while that update waited for the IMU at its time
        // (at most MAX_OPTIONAL_WAIT_NS, 0.5 s).
        let since = (585..=590).find(|n| {
            d.message.contains(&format!(
                "imu_topic /ins/imu unusable for 59 s ({n} messages since: {n} rejected non-finite): attitude from the flight path"
            ))
        });
        assert!(since.is_some(), "{}", d.message);
        assert_eq!(r.inputs_at(from + 5.0).level, OK);
        assert_eq!(r.inputs_at(from + 62.0).level, OK);
        assert!(!r.state_at(from + 30.0).attitude_from_imu);
    }
    assert!(r.changes().is_empty(), "{:?}", r.changes());
    r.assert_no_drift_flag("bad orientation");
    let d = distance(&r, FLIGHT_S - 1.0);
    eprintln!("bad orientations: at the end {d:.3} sd from the clean run");
    assert!(d < 0.3, "{d}");
}

/// Fixes without a fix for a minute (`status.status = STATUS_NO_FIX`, 100-160 s), then
/// with a NaN latitude for a minute (250-310 s): none is used as a position. A NO_FIX
/// fix is refused by the decoder (`decode_error`, the reason quoted), a NaN latitude
/// rejected `non_finite`; the inputs status names the position topic unusable with
/// the reason from 10 s in; the latitude is held at the last good fix; no level change.
#[test]
fn a_no_fix_or_nan_latitude_fix_is_never_a_position() {
    let flight = modified(
        |d| is_fix(d) && (in_window(d, 100.0, 160.0) || in_window(d, 250.0, 310.0)),
        |m| {
            if let Msg::Fix(s, status) = m {
                if secs(s.stamp_ns) < 200.0 {
                    *status = STATUS_NO_FIX;
                } else {
                    s.latitude = f64::NAN;
                }
            }
        },
    );
    let r = run(&flight);
    assert_eq!(r.counters.position.decode_error, 600);
    assert_eq!(r.counters.position.non_finite, 600);
    assert_eq!(r.counters.position.rejected(), 1200);
    assert_eq!(r.rejected(Source::Position, RejectReason::NonFinite), 600);
    assert_eq!(r.decode_errors.len(), 600);
    assert!(r.decode_errors.iter().all(|(s, e)| *s == Source::Position
        && e == "sensor_msgs/msg/NavSatFix without a fix (status < 0)"));
    let d = r.inputs_at(159.0);
    assert_eq!(d.level, WARN);
    assert!(
        d.message.contains("position_topic /ins/fix unusable for")
            && d.message.contains("rejected decode error, last: sensor_msgs/msg/NavSatFix without a fix (status < 0)): latitude held at the last INS fix"),
        "{}",
        d.message
    );
    let d = r.inputs_at(309.0);
    assert_eq!(d.level, WARN);
    assert!(
        d.message
            .contains("rejected non-finite): latitude held at the last INS fix"),
        "{}",
        d.message
    );
    for (from, to) in [(100.0, 160.0), (250.0, 310.0)] {
        assert_eq!(r.inputs_at(from + 5.0).level, OK);
        assert_eq!(r.inputs_at(to + 2.0).level, OK);
        assert!(!r.state_at(from + 30.0).position_from_ins);
        assert!(r.state_at(to + 2.0).position_from_ins);
    }
    assert!(r.changes().is_empty(), "{:?}", r.changes());
    r.assert_no_drift_flag("no fix");
    let d = distance(&r, FLIGHT_S - 1.0);
    eprintln!("NO_FIX and NaN latitude: at the end {d:.4} sd from the clean run");
    assert!(d < 0.01, "{d}");
}

/// A latitude jump of 1 deg: one fix (150 s) is rejected as an `outlier` and nothing
/// else changes; a step that stays (from 300 s, the INS re-setting its position) is
/// rejected for 10 s (100 fixes), then taken, the fixes agreeing with each other. No
/// level change, no WARN (the last good fix is at most 10 s old meanwhile).
#[test]
fn a_latitude_jump_of_1_deg_is_rejected_and_a_step_that_stays_taken_after_10_s() {
    let jump = 1f64.to_radians();
    let flight = modified(
        |d| is_fix(d) && (d.msg.stamp_ns() == at(150.0) || d.msg.stamp_ns() >= at(300.0)),
        |m| {
            if let Msg::Fix(s, _) = m {
                s.latitude += jump;
            }
        },
    );
    let r = run(&flight);
    assert_eq!(r.counters.position.outlier, 101);
    assert_eq!(r.counters.position.rejected(), 101);
    let rejected: Vec<f64> = r
        .events
        .iter()
        .filter_map(|e| match e {
            Event::Rejected {
                source: Source::Position,
                stamp_ns,
                reason: RejectReason::Outlier,
            } => Some(secs(*stamp_ns)),
            _ => None,
        })
        .collect();
    assert_eq!(rejected[0], 150.0);
    assert!((rejected[1] - 300.0).abs() < 1e-9 && (rejected[100] - 309.9).abs() < 1e-6);
    assert!(r.inputs.iter().all(|(_, d)| d.level == OK));
    assert!(
        r.states
            .iter()
            .all(|h| h.position_from_ins || h == &r.states[0])
    );
    assert!(r.changes().is_empty(), "{:?}", r.changes());
    r.assert_no_drift_flag("latitude jump");
    let one = distance(&r, 299.0);
    let step = distance(&r, FLIGHT_S - 1.0);
    eprintln!(
        "latitude jump: one fix, {one:.2e} sd from the clean run before the step; \
         the step that stays, {step:.3} sd at the end"
    );
    assert!(one < 1e-6, "{one}");
    assert!(step < 0.1, "{step}");
}

/// The position silent for 5 min (150-450 s): the latitude is held at the last fix (the
/// aircraft flies about 60 km meanwhile, 0.5 deg); the inputs status says so (WARN)
/// from 10 s after the last fix went out of use (at 10 s of age, 160 s) until the fixes
/// are back; no level change.
#[test]
fn a_silent_position_is_reported_and_the_latitude_held() {
    let flight: Vec<Delivered> = clean_flight()
        .iter()
        .filter(|d| !(is_fix(d) && in_window(d, 150.0, 450.0)))
        .copied()
        .collect();
    let r = run(&flight);
    assert_eq!(r.counters.position.rejected(), 0);
    assert_eq!(
        r.counters.position.accepted,
        clean().counters.position.accepted - 3000
    );
    // Used until the last fix is 10 s old (160 s), WARN 10 s later.
    assert_warned(&r, 160.0 + INPUT_UNUSED_WARN_S, 451.0);
    let d = r.inputs_at(449.0);
    assert!(
        d.message.contains(
            "position_topic /ins/fix silent for 299 s: latitude held at the last INS fix"
        ),
        "{}",
        d.message
    );
    assert!(!r.state_at(300.0).position_from_ins);
    assert!(r.changes().is_empty(), "{:?}", r.changes());
    r.assert_no_drift_flag("silent position");
    let d = distance(&r, FLIGHT_S - 1.0);
    eprintln!("position silent 5 min: at the end {d:.3} sd from the clean run");
    assert!(d < 0.05, "{d}");
}

/// A flight whose position never comes, `site_latitude` unset: the coupled model cannot
/// run; every aid sample is rejected `ins_gap`, the channels are STALE saying they wait
/// for the INS position, the inputs status is ERROR naming the silent position topic.
/// With `site_latitude` set, the model runs on it and the inputs status warns that the
/// position topic is silent.
#[test]
fn a_position_that_never_comes_is_waited_for_and_said() {
    let flight: Vec<Delivered> = clean_flight()
        .iter()
        .filter(|d| !is_fix(d))
        .copied()
        .collect();
    let aids = flight
        .iter()
        .filter(|d| matches!(d.msg, Msg::Aid(_)))
        .count() as u64;
    let r = run(&flight);
    assert!(r.states.is_empty());
    assert_eq!(r.counters.aid.ins_gap, aids);
    assert_eq!(r.counters.aid.rejected(), aids);
    assert_eq!(r.rejected(Source::Aid, RejectReason::InsGap) as u64, aids);
    let stale = r.changes();
    assert_eq!(stale.len(), 2, "{stale:?}");
    assert!(
        stale.iter().all(|c| c.2 == Level::Stale && c.0 <= 3.0),
        "{stale:?}"
    );
    let reason = r
        .events
        .iter()
        .find_map(|e| match e {
            Event::LevelChanged { reason, .. } => Some(reason.clone()),
            _ => None,
        })
        .unwrap_or_default();
    assert!(reason.contains("waiting for the INS position"), "{reason}");
    let d = r.inputs_at(FLIGHT_S - 2.0);
    assert_eq!(d.level, ERROR);
    assert!(
        d.message.contains("position_topic /ins/fix silent for 478 s: no latitude: the coupled model waits, aid samples rejected as INS gap"),
        "{}",
        d.message
    );

    let site = run_with(&flight, &params(Some(55f64.to_radians())));
    assert_eq!(site.counters.aid.rejected(), 0);
    assert!(site.states.len() > 400);
    let d = site.inputs_at(FLIGHT_S - 2.0);
    assert_eq!(d.level, WARN);
    assert!(
        d.message
            .contains("position_topic /ins/fix silent for 478 s: latitude from site_latitude"),
        "{}",
        d.message
    );
    site.assert_no_drift_flag("site latitude");
    let dist = distance(&site, FLIGHT_S - 1.0);
    eprintln!("no position, site latitude 55 deg: at the end {dist:.3} sd from the clean run");
    assert!(dist < 0.1, "{dist}");
}
