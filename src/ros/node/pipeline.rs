//! The pipeline behind the node: [`LivePipeline`], the replay's
//! [`Pipeline`] as a [`NodePipeline`], with the node's time mapped onto the stamps.

use super::ledger::NodeLedger;
use super::{NodePipeline, Output};
use crate::estimation::estimator::{AXES, Event};
use crate::io::msgs::header_stamp_ns;
use crate::io::pipeline::Pipeline;
use crate::params::{ParamError, Params};

/// [`Pipeline`] as the node's [`NodePipeline`].
///
/// # Time
/// The pipeline works in the stamp time base (replay passes a bag's log time, which for
/// our bags is the stamp). So that the node gives the same states as `replay` for the
/// same messages, the time passed with a message is **the newest input stamp seen so
/// far** (including this message's; a stamp more than `time_jump_reset` older than it
/// starts the count again, as the estimator resets then), not the receive time.
///
/// The timer ([`NodePipeline::on_time`], every [`TICK`](super::TICK)) needs a "now" in
/// the stamp base for STALE detection when inputs stop:
/// - with `use_sim_time`, the node's time is `/clock` and is passed as it is (nothing
///   happens before the first `/clock`);
/// - otherwise the node's time is the system clock and is mapped onto the stamps:
///   `now = newest stamp + (wall now - wall time at which that stamp arrived)`. While
///   inputs flow this is the newest stamp plus less than a tick; when the aid stalls but
///   the INS goes on the newest stamp still advances, and when everything stops wall
///   time carries it on, so a channel goes STALE `aid_timeout` after its last aid
///   either way (give or take a tick). Played faster than real time, wall time between
///   messages is smaller still, so the mapping never runs ahead of the stamps by more
///   than a tick of wall time.
#[derive(Debug)]
pub struct LivePipeline {
    pipeline: Pipeline,
    sim_time: bool,
    jump_ns: i64,
    /// Newest input stamp, and the node time (wall or sim) at which it arrived.
    newest: Option<(i64, i64)>,
    /// The unit ledger (`ledger_path`), when one is configured.
    ledger: Option<NodeLedger>,
}

impl LivePipeline {
    /// The pipeline for `params` of a node with the default name.
    ///
    /// # Errors
    /// [`ParamError`] when the parameters do not validate.
    #[cfg(test)]
    pub(crate) fn new(params: &Params) -> Result<Self, ParamError> {
        Self::named(params, super::NODE_NAME)
    }

    /// The pipeline for `params` of the node named `node_name` (after `__node`
    /// remapping): the diagnostic statuses are named after it.
    ///
    /// # Errors
    /// [`ParamError`] when the parameters do not validate.
    pub(crate) fn named(params: &Params, node_name: &str) -> Result<Self, ParamError> {
        let mut pipeline = Pipeline::new(params)?;
        pipeline.set_node_name(node_name);
        let ledger = NodeLedger::open(params, &mut pipeline);
        Ok(LivePipeline {
            pipeline,
            sim_time: params.io.use_sim_time,
            jump_ns: crate::estimation::units::s_to_ns(params.estimator.time_jump_reset).max(1),
            newest: None,
            ledger,
        })
    }

    /// The time in the stamp base that [`NodePipeline::on_time`] maps `now_ns` to, if any.
    #[must_use]
    pub(crate) fn stamp_time(&self, now_ns: i64) -> Option<i64> {
        if self.sim_time {
            return (now_ns > 0).then_some(now_ns);
        }
        let (stamp, at) = self.newest?;
        Some(stamp.saturating_add(now_ns.saturating_sub(at).max(0)))
    }

    /// The pipeline's outputs as the node's sinks take them: the ledger's status added
    /// to each diagnostics array, the events and decode errors logged (and kept: a
    /// sink that wants them has them).
    fn convert(&self, mut outputs: Vec<Output>) -> Vec<Output> {
        for o in &mut outputs {
            match o {
                Output::State(_) | Output::Event(Event::Update(_)) => {}
                Output::Diagnostics(d) => {
                    if let Some(l) = &self.ledger {
                        d.status.push(l.status(self.pipeline.node_name()));
                    }
                }
                Output::Event(Event::LevelChanged {
                    channel,
                    from,
                    to,
                    reason,
                    ..
                }) => tracing::info!(
                    "{} channel: {from} -> {to}: {reason}",
                    AXES.get(*channel).copied().unwrap_or("?")
                ),
                Output::Event(Event::Rejected {
                    source,
                    stamp_ns,
                    reason,
                }) => tracing::debug!("{source:?} input at {stamp_ns} ns rejected: {reason:?}"),
                Output::Event(Event::Reset { stamp_ns, jump_s }) => {
                    tracing::warn!(
                        "time jumped back {jump_s:.3} s at {stamp_ns} ns: estimator reset"
                    );
                }
                Output::DecodeError { topic, error, .. } => {
                    tracing::debug!("{topic}: message does not decode: {error}");
                }
            }
        }
        outputs
    }
}

impl NodePipeline for LivePipeline {
    fn on_message(&mut self, topic: &str, time_ns: i64, cdr: &[u8]) -> Vec<Output> {
        let stamp = header_stamp_ns(cdr);
        if let Some(s) = stamp {
            let advance = match self.newest {
                None => true,
                Some((n, _)) => s > n || s < n.saturating_sub(self.jump_ns),
            };
            if advance {
                self.newest = Some((s, time_ns));
            }
        }
        // An undecodable message still counts, at the newest stamp (or the node's time).
        let t = self.newest.map_or(time_ns, |(n, _)| n);
        let out = self.pipeline.on_message(topic, t, cdr);
        if let Some(l) = &mut self.ledger {
            l.write(&self.pipeline, t, false);
        }
        self.convert(out)
    }

    fn on_time(&mut self, now_ns: i64) -> Vec<Output> {
        match self.stamp_time(now_ns) {
            Some(t) => {
                let out = self.pipeline.on_time(t);
                self.convert(out)
            }
            None => Vec::new(),
        }
    }

    fn on_shutdown(&mut self, now_ns: i64) -> Vec<Output> {
        let t = self
            .stamp_time(now_ns)
            .or(self.newest.map(|(n, _)| n))
            .unwrap_or(now_ns);
        if let Some(l) = &mut self.ledger {
            l.write(&self.pipeline, t, true);
        }
        let mut d = self.pipeline.diagnostics(t);
        if let Some(l) = &self.ledger {
            d.status.push(l.status(self.pipeline.node_name()));
        }
        for s in &mut d.status {
            s.message.push_str(" (node shutting down)");
        }
        vec![Output::Diagnostics(d)]
    }
}
