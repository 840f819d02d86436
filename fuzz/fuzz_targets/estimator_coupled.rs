//! Arbitrary sample sequences into the coupled estimator (the default error model):
//! any interleaving of INS and aid velocities, IMU samples and INS positions, with any
//! stamps (extremes included), any f64 bit patterns, ticks and resets, with or without
//! a site latitude, at several update periods and compensated latencies. Never panics;
//! every input is accepted, rejected or waiting; buffers stay within their bounds.
#![no_main]

use arbitrary::Arbitrary;
use ins_health::estimator::{
    Estimator, Event, ImuSample, Input, MAX_INS_SAMPLES, MAX_JUMP_HOLD, PositionSample,
    VelocitySample,
};
use ins_health::health::Level;
use ins_health::params::{EstimatorParams, Frame};
use libfuzzer_sys::fuzz_target;

/// A stamp as an offset from the previous one (small steps are likelier to reach the
/// filter), or absolute.
#[derive(Debug, Arbitrary)]
struct Stamp {
    value: i64,
    absolute: bool,
}

#[derive(Debug, Arbitrary)]
struct Velocity {
    stamp: Stamp,
    velocity: [u64; 3],
    small: bool,
    ned: bool,
    variance: Option<[u64; 2]>,
}

#[derive(Debug, Arbitrary)]
struct Imu {
    stamp: Stamp,
    orientation: [u64; 4],
    specific_force: Option<[u64; 3]>,
    small: bool,
    ned: bool,
}

#[derive(Debug, Arbitrary)]
struct Position {
    stamp: Stamp,
    lat_lon_height: [u64; 3],
    small: bool,
}

#[derive(Debug, Arbitrary)]
enum Op {
    Ins(Velocity),
    Aid(Velocity),
    Imu(Imu),
    Position(Position),
    Tick(i64),
    Reset,
}

#[derive(Debug, Arbitrary)]
struct Case {
    /// Site latitude, as a fraction of +-pi/2; None: wait for the INS position.
    site: Option<i16>,
    /// Index into PERIODS.
    period: u8,
    /// Compensated aid latency, 10 ms steps.
    latency: i8,
    ops: Vec<Op>,
}

/// Update periods tried, s (0: every aid sample).
const PERIODS: [f64; 4] = [0.0, 0.1, 1.0, 10.0];

fn stamp(s: &Stamp, last: &mut i64) -> i64 {
    let t = if s.absolute {
        s.value
    } else {
        // Steps of up to ~65 s either way.
        last.saturating_add(s.value % 65_536_000_000)
    };
    *last = t;
    t
}

/// A plausible value (+-32 scaled by `scale`) or any bit pattern.
fn value(bits: u64, small: bool, scale: f64) -> f64 {
    if small {
        f64::from(bits as i16) / 1024.0 * scale
    } else {
        f64::from_bits(bits)
    }
}

fn frame(ned: bool) -> Frame {
    if ned { Frame::Ned } else { Frame::Enu }
}

fn velocity(s: &Velocity, last: &mut i64) -> VelocitySample {
    VelocitySample {
        stamp_ns: stamp(&s.stamp, last),
        velocity: s.velocity.map(|b| value(b, s.small, 8.0)),
        frame: frame(s.ned),
        variance: s.variance.map(|v| v.map(f64::from_bits)),
    }
}

fn input(op: &Op, last: &mut i64) -> Option<Input> {
    Some(match op {
        Op::Ins(s) => Input::Ins(velocity(s, last)),
        Op::Aid(s) => Input::Aid(velocity(s, last)),
        Op::Imu(s) => Input::Imu(ImuSample {
            stamp_ns: stamp(&s.stamp, last),
            // Small: components within +-1 (norms near 1 among them).
            orientation: s.orientation.map(|b| value(b, s.small, 1.0 / 32.0)),
            specific_force: s.specific_force.map(|f| f.map(|b| value(b, s.small, 1.0))),
            frame: frame(s.ned),
        }),
        Op::Position(s) => {
            let [lat, lon, h] = s.lat_lon_height;
            Input::Position(PositionSample {
                stamp_ns: stamp(&s.stamp, last),
                latitude: value(lat, s.small, std::f64::consts::FRAC_PI_2 / 32.0),
                longitude: value(lon, s.small, std::f64::consts::PI / 32.0),
                height: value(h, s.small, 300.0),
            })
        }
        Op::Tick(_) | Op::Reset => return None,
    })
}

fuzz_target!(|case: Case| {
    let params = EstimatorParams {
        tau_w_cells: 3,
        sigma_w_cells: 3,
        max_pending_aid: 8,
        site_latitude: case
            .site
            .map(|s| f64::from(s) / 32768.0 * std::f64::consts::FRAC_PI_2),
        coupled_update_period: PERIODS[usize::from(case.period) % PERIODS.len()],
        aid_latency: f64::from(case.latency) * 0.01,
        ..EstimatorParams::default()
    };
    if params.validate().is_err() {
        return;
    }
    let mut est = Estimator::new(&params);
    let mut pushed = [0u64; 4];
    let mut last = 0i64;
    for op in case.ops.iter().take(4096) {
        let events = match (op, input(op, &mut last)) {
            (_, Some(i)) => {
                pushed[match i {
                    Input::Ins(_) => 0,
                    Input::Aid(_) => 1,
                    Input::Imu(_) => 2,
                    Input::Position(_) => 3,
                }] += 1;
                est.push(i)
            }
            (Op::Tick(t), None) => est.tick(*t),
            _ => {
                est.reset();
                Vec::new()
            }
        };
        for e in &events {
            if let Event::Update(u) = e {
                // The overall level is the channels' as diagnostic_aggregator combines them.
                assert_eq!(u.level, Level::combine(u.channels.iter().map(|c| c.level)));
                assert!(u.coupled.is_some(), "a coupled update without its outputs");
            }
        }
        let c = est.counters();
        let (ins, pending) = est.buffered();
        assert!(ins <= MAX_INS_SAMPLES, "INS buffer {ins}");
        assert!(pending <= params.max_pending_aid, "aid queue {pending}");
        // Every input pushed is accepted, rejected, or still waiting: an aid for its
        // INS partner or in the open update period, either behind a suspected time
        // jump. IMU and position samples are judged at once.
        let (wait_ins, wait_aid) = est.waiting();
        assert!(
            wait_ins + wait_aid
                <= MAX_JUMP_HOLD
                    + params.max_pending_aid
                    + ins_health::estimation::coupled::updates::MAX_SAMPLES_PER_UPDATE,
            "waiting {wait_ins} + {wait_aid}"
        );
        assert_eq!(
            c.ins.accepted + c.ins.rejected() + wait_ins as u64,
            pushed[0],
            "INS counts"
        );
        assert_eq!(
            c.aid.accepted + c.aid.rejected() + wait_aid as u64,
            pushed[1],
            "aid counts"
        );
        assert_eq!(c.imu.accepted + c.imu.rejected(), pushed[2], "IMU counts");
        assert_eq!(
            c.position.accepted + c.position.rejected(),
            pushed[3],
            "position counts"
        );
    }
});
