//! The node's unit ledger (`ledger_path`): the prior at start, the flight written
//! periodically and at shutdown, its status in `/diagnostics`.

use crate::io::msgs;
use crate::io::pipeline::Pipeline;
use crate::params::Params;

/// The node's unit ledger: the prior loaded at start, the flight written every
/// `ledger_period` of message time and at shutdown. A ledger that cannot be opened or
/// written is reported (WARN status `<node name>: ledger` in every `/diagnostics`)
/// and the node runs on without it: nothing else is lost.
#[derive(Debug)]
pub(super) struct NodeLedger {
    file: Option<crate::ledger::Ledger>,
    hardware_id: String,
    period_ns: i64,
    next_write_ns: Option<i64>,
    /// The last problem, for `/diagnostics`.
    problem: Option<String>,
    /// Flights of the unit in the prior.
    prior_flights: usize,
}

impl NodeLedger {
    pub(super) fn open(params: &Params, pipeline: &mut Pipeline) -> Option<Self> {
        let io = &params.io;
        if io.ledger_path.is_empty() {
            return None;
        }
        let mut l = NodeLedger {
            file: None,
            hardware_id: io.hardware_id.clone(),
            period_ns: crate::estimation::units::s_to_ns(io.ledger_period).max(1),
            next_write_ns: None,
            problem: None,
            prior_flights: 0,
        };
        let opened = crate::ledger::Ledger::open(std::path::Path::new(&io.ledger_path))
            .and_then(|f| f.flights(&io.hardware_id).map(|fl| (f, fl)));
        match opened {
            Ok((file, flights)) => {
                let prior = pipeline.load_prior(&flights, None, io.ledger_half_life);
                l.prior_flights = prior.iter().flatten().map(|c| c.flights).max().unwrap_or(0);
                tracing::info!(
                    "ledger {}: unit {} has {} earlier flight(s) in the prior",
                    io.ledger_path,
                    io.hardware_id,
                    l.prior_flights
                );
                l.file = Some(file);
            }
            Err(e) => {
                tracing::warn!("{e}; running without the unit's prior and ledger");
                l.problem = Some(format!("{e}; running without the unit's prior and ledger"));
            }
        }
        Some(l)
    }

    /// Writes the flight when due (`force`: now).
    pub(super) fn write(&mut self, pipeline: &Pipeline, now_ns: i64, force: bool) {
        let due = force || self.next_write_ns.is_none_or(|t| now_ns >= t);
        if !due {
            return;
        }
        let Some(file) = &mut self.file else { return };
        let Some(record) = pipeline.flight_record(&self.hardware_id, None) else {
            return;
        };
        self.next_write_ns = Some(now_ns.saturating_add(self.period_ns));
        match file.write_flight(&record) {
            Ok(()) => self.problem = None,
            Err(e) => {
                tracing::warn!("{e}");
                self.problem = Some(format!("cannot write the flight: {e}"));
            }
        }
    }

    pub(super) fn status(&self, node_name: &str) -> msgs::DiagnosticStatus {
        let (level, message) = match &self.problem {
            Some(p) => (msgs::DiagnosticStatus::WARN, p.clone()),
            None => (
                msgs::DiagnosticStatus::OK,
                format!("{} earlier flight(s) in the prior", self.prior_flights),
            ),
        };
        msgs::DiagnosticStatus {
            level,
            name: format!("{node_name}: ledger"),
            message,
            hardware_id: self.hardware_id.clone(),
            values: vec![msgs::KeyValue {
                key: "prior_flights".into(),
                value: self.prior_flights.to_string(),
            }],
        }
    }
}
