//! `simulate`: a simulated flight written to a bag, the inputs on the configured topics,
//! types and frames, and the truth on [`topics::TRUTH`]: the paper's experiment
//! ([`simulate`]) or a strapdown INS ([`simulate_strapdown`]).
//!
//! Deterministic: the same options give the same bytes.

use std::path::{Path, PathBuf};

use crate::app::replay::{BagOutput, ReplayError};
use crate::estimation::estimator::VelocitySample;
use crate::io::bag::{BagError, BagWriter, Qos, TopicId};
use crate::io::convert::{encode_velocity, fix_msg, imu_msg, strapdown_truth_msg, truth_msg};
use crate::io::msgs::{self, Imu, NavSatFix, SimTruth};
use crate::io::topics::{self, resolve_in_root};
use crate::params::{Frame, Params, VelocityMsgType};
use crate::sim::strapdown;
use crate::sim::{SimConfig, SimEvent, Simulator};

/// The IMU topic `simulate --scenario strapdown` writes when `imu_topic` is empty.
pub const DEFAULT_IMU_TOPIC: &str = "ins/imu";
/// The INS position topic it writes when `position_topic` is empty.
pub const DEFAULT_POSITION_TOPIC: &str = "ins/fix";

/// What to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulateOptions {
    /// Scenario (truth, rates, seed).
    pub sim: SimConfig,
    /// Topics, types and frames of the inputs.
    pub params: Params,
    /// Output.
    pub output: BagOutput,
}

/// What [`simulate`] wrote.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SimulateSummary {
    /// The `.mcap` written.
    pub mcap_path: PathBuf,
    /// INS messages.
    pub ins_messages: u64,
    /// Aid messages.
    pub aid_messages: u64,
    /// Truth messages.
    pub truth_messages: u64,
}

impl SimulateSummary {
    /// Closes the bag `w` whose INS, aid and truth messages number `n`.
    fn finish(w: BagWriter, n: [u64; 3]) -> Result<Self, ReplayError> {
        let summary = w.finish().map_err(ReplayError::Write)?;
        Ok(Self {
            mcap_path: summary.mcap_path,
            ins_messages: n[0],
            aid_messages: n[1],
            truth_messages: n[2],
        })
    }
}

/// The error of a sample that does not encode, for `map_err` on the bag at `path`.
fn encode_error(path: &Path) -> impl Fn(msgs::CdrError, &str) -> ReplayError + '_ {
    move |source, topic| {
        ReplayError::Write(BagError::Encode {
            path: path.to_path_buf(),
            topic: topic.to_string(),
            source,
        })
    }
}

fn add_velocity_topic(
    w: &mut BagWriter,
    name: &str,
    ty: VelocityMsgType,
) -> Result<TopicId, ReplayError> {
    let schema = msgs::schema_text(ty.ros_name()).unwrap_or_default();
    w.add_topic(name, ty.ros_name(), &schema, &[Qos::sensor_data()])
        .map_err(ReplayError::Write)
}

/// Writes the simulated flight: INS and aid velocities on the configured topics, types
/// and frames (header stamp = log time = publish time = sample time) and
/// [`topics::TRUTH`] at the aid rate.
///
/// # Errors
/// [`ReplayError::Usage`] for rates or a duration that are not positive,
/// [`ReplayError::Write`] when the bag cannot be written.
pub fn simulate(opts: &SimulateOptions) -> Result<SimulateSummary, ReplayError> {
    let cfg = &opts.sim;
    let positive = |x: f64| x.is_finite() && x > 0.0;
    if !(positive(cfg.duration) && positive(cfg.ins_rate) && positive(cfg.aid_rate)) {
        return Err(ReplayError::Usage(
            "duration and rates must be positive numbers".into(),
        ));
    }
    if cfg.aid_rate > cfg.ins_rate {
        return Err(ReplayError::Usage(format!(
            "the aid rate ({} Hz) must not exceed the INS rate ({} Hz)",
            cfg.aid_rate, cfg.ins_rate
        )));
    }
    if !(positive(cfg.gyro.sigma) && positive(cfg.gyro.tau)) {
        return Err(ReplayError::Usage(
            "the true sigma and tau must be positive numbers".into(),
        ));
    }
    let io = &opts.params.io;
    let mut w = opts.output.create()?;
    let ins = add_velocity_topic(&mut w, &resolve_in_root(&io.ins_topic), io.ins_type)?;
    let aid = add_velocity_topic(&mut w, &resolve_in_root(&io.aid_topic), io.aid_type)?;
    let truth = w
        .add_topic_for::<SimTruth>(topics::TRUTH, &[Qos::default()])
        .map_err(ReplayError::Write)?;
    let mut n = [0u64; 3];
    let enc = encode_error(&opts.output.path);
    for ev in Simulator::new(cfg.clone()) {
        match ev {
            SimEvent::Ins(s) => {
                let t = s.stamp_ns.max(0).unsigned_abs();
                let b = encode_velocity(io.ins_type, io.ins_frame, &s)
                    .map_err(|e| enc(e, &io.ins_topic))?;
                w.write(ins, t, t, &b).map_err(ReplayError::Write)?;
                n[0] += 1;
            }
            SimEvent::Aid(s, tr) => {
                let t = s.stamp_ns.max(0).unsigned_abs();
                let b = encode_velocity(io.aid_type, io.aid_frame, &s)
                    .map_err(|e| enc(e, &io.aid_topic))?;
                w.write(aid, t, t, &b).map_err(ReplayError::Write)?;
                w.write_msg(truth, t, t, &truth_msg(&tr, cfg))
                    .map_err(ReplayError::Write)?;
                n[1] += 1;
                n[2] += 1;
            }
        }
    }
    SimulateSummary::finish(w, n)
}

/// What to simulate with the strapdown INS.
#[derive(Debug, Clone)]
pub struct StrapdownOptions {
    /// The flight, the IMU, the GNSS.
    pub sim: strapdown::SimConfig,
    /// Topics, types and frames of the inputs.
    pub params: Params,
    /// Output.
    pub output: BagOutput,
}

/// Writes a strapdown flight: the INS velocity and the GNSS velocity on the configured
/// topics, types and frames; the INS's IMU (`sensor_msgs/Imu`, orientation, rate and
/// specific force, in `imu_frame`) and position (`sensor_msgs/NavSatFix`) on the
/// configured topics or [`DEFAULT_IMU_TOPIC`], [`DEFAULT_POSITION_TOPIC`]; the truth
/// on [`topics::TRUTH`] at the GNSS rate.
///
/// # Errors
/// [`ReplayError::Usage`] for a configuration the simulator refuses,
/// [`ReplayError::Write`] when the bag cannot be written.
pub fn simulate_strapdown(opts: &StrapdownOptions) -> Result<SimulateSummary, ReplayError> {
    let sim = strapdown::Simulator::new(opts.sim.clone()).map_err(ReplayError::Usage)?;
    let io = &opts.params.io;
    let or =
        |name: &str, default: &str| resolve_in_root(if name.is_empty() { default } else { name });
    let mut w = opts.output.create()?;
    let ins = add_velocity_topic(&mut w, &resolve_in_root(&io.ins_topic), io.ins_type)?;
    let aid = add_velocity_topic(&mut w, &resolve_in_root(&io.aid_topic), io.aid_type)?;
    let imu = w
        .add_topic_for::<Imu>(&or(&io.imu_topic, DEFAULT_IMU_TOPIC), &[Qos::sensor_data()])
        .map_err(ReplayError::Write)?;
    let fix = w
        .add_topic_for::<NavSatFix>(
            &or(&io.position_topic, DEFAULT_POSITION_TOPIC),
            &[Qos::sensor_data()],
        )
        .map_err(ReplayError::Write)?;
    let truth = w
        .add_topic_for::<SimTruth>(topics::TRUTH, &[Qos::default()])
        .map_err(ReplayError::Write)?;
    let enc = encode_error(&opts.output.path);
    // The simulator's velocities are NED; `encode_velocity` takes ENU samples.
    let enu = |stamp_ns: i64, v: &nalgebra::Vector3<f64>| VelocitySample {
        stamp_ns,
        velocity: [v.y, v.x, -v.z],
        frame: Frame::Enu,
        variance: None,
    };
    let mut n = [0u64; 3];
    for ev in sim {
        let t = ev.stamp_ns().max(0).unsigned_abs();
        let write = |w: &mut BagWriter, id, bytes: Vec<u8>| {
            w.write(id, t, t, &bytes).map_err(ReplayError::Write)
        };
        match ev {
            strapdown::Event::Ins(s) => {
                let b =
                    encode_velocity(io.ins_type, io.ins_frame, &enu(s.stamp_ns, &s.velocity_ned))
                        .map_err(|e| enc(e, &io.ins_topic))?;
                write(&mut w, ins, b)?;
                w.write_msg(imu, t, t, &imu_msg(&s, io.imu_frame))
                    .map_err(ReplayError::Write)?;
                w.write_msg(fix, t, t, &fix_msg(&s))
                    .map_err(ReplayError::Write)?;
                n[0] += 1;
            }
            strapdown::Event::Gnss(g) => {
                let b =
                    encode_velocity(io.aid_type, io.aid_frame, &enu(g.stamp_ns, &g.velocity_ned))
                        .map_err(|e| enc(e, &io.aid_topic))?;
                write(&mut w, aid, b)?;
                n[1] += 1;
            }
            strapdown::Event::Truth(tr) => {
                w.write_msg(truth, t, t, &strapdown_truth_msg(&tr))
                    .map_err(ReplayError::Write)?;
                n[2] += 1;
            }
        }
    }
    SimulateSummary::finish(w, n)
}
