//! `simulate`: a simulated flight written to a bag, the inputs on the configured topics,
//! types and frames, and the truth on [`topics::TRUTH`].
//!
//! Deterministic: the same options give the same bytes.

use std::path::PathBuf;

use crate::app::replay::{BagOutput, ReplayError};
use crate::io::bag::{BagError, BagWriter, Qos, TopicId};
use crate::io::convert::{encode_velocity, truth_msg};
use crate::io::msgs::{self, SimTruth};
use crate::io::topics::{self, resolve_in_root};
use crate::params::{Params, VelocityMsgType};
use crate::sim::{SimConfig, SimEvent, Simulator};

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
    let enc = |e: msgs::CdrError, topic: &str| {
        ReplayError::Write(BagError::Encode {
            path: opts.output.path.clone(),
            topic: topic.to_string(),
            source: e,
        })
    };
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
    let summary = w.finish().map_err(ReplayError::Write)?;
    Ok(SimulateSummary {
        mcap_path: summary.mcap_path,
        ins_messages: n[0],
        aid_messages: n[1],
        truth_messages: n[2],
    })
}
