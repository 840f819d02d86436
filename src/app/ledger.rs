//! `ledger`: a unit's flights from its ledger (`show`, `export`, `plot`), bags
//! replayed into it (`import`), a fleet's histories moved between ledgers (`copy`),
//! and `replay --ledger` (the [`LedgerSession`] of one flight). A ledger is a SQLite
//! file or a `postgresql://` URL ([`Ledger::open`]).

mod plot;

use std::fmt::Write as _;
use std::io::Read as _;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};

pub use crate::app::replay::LedgerSession;
use crate::app::replay::{self, BagOutput, ReplayError, ReplayOptions, ReplaySummary};
use crate::estimation::surface::Identification;
use crate::estimation::units::DEG_PER_HOUR;
use crate::io::bag::{Compression, Layout};
use crate::ledger::{CHANNELS, Combined, FlightRecord, Ledger, LedgerError, Trend, combine, trend};
use crate::params::Params;
pub use plot::{PlotSummary, plot};

/// Errors of the `ledger` commands and `replay --ledger`.
#[derive(Debug, thiserror::Error)]
pub enum LedgerCmdError {
    /// The ledger file.
    #[error(transparent)]
    Ledger(#[from] LedgerError),
    /// The replay of a bag.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// The unit has no flights.
    #[error("ledger {location}: no flights of hardware_id {hardware_id:?} (units in it: {units})")]
    NoSuchUnit {
        /// The file or server.
        location: String,
        /// The unit asked for.
        hardware_id: String,
        /// The units there.
        units: String,
    },
    /// `ledger copy`: the destination did not give back what was written.
    #[error(
        "ledger {to}: {missing} flight(s) of {hardware_id:?} read back differ from the source after the copy"
    )]
    CopyMismatch {
        /// The destination.
        to: String,
        /// The unit.
        hardware_id: String,
        /// Flights not given back as written.
        missing: usize,
    },
    /// Reading a bag for its digest, or writing an output.
    #[error("{what} {path}: {source}")]
    Io {
        /// What was being done.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
}

impl LedgerCmdError {
    /// Process exit code ([`crate::app::cli::exit`]): 2 for usage and parameter errors,
    /// 3 when an output cannot be written, 1 for the rest.
    pub fn exit_code(&self) -> u8 {
        match self {
            LedgerCmdError::Replay(e) => e.exit_code(),
            LedgerCmdError::Io { what, .. } if matches!(*what, "creating" | "writing") => 3,
            _ => 1,
        }
    }
}

/// SHA-256 (hex, prefixed `sha256:`) of a bag: its `.mcap` files in name order (a
/// rosbag2 directory) or the file.
///
/// # Errors
/// [`LedgerCmdError::Io`].
pub fn bag_digest(path: &Path) -> Result<String, LedgerCmdError> {
    use sha2::{Digest, Sha256};
    let io = |what, p: &Path| {
        let p = p.to_path_buf();
        move |source| LedgerCmdError::Io {
            what,
            path: p,
            source,
        }
    };
    let mut files = Vec::new();
    if path.is_dir() {
        for e in std::fs::read_dir(path).map_err(io("cannot list", path))? {
            let p = e.map_err(io("cannot list", path))?.path();
            if p.extension().is_some_and(|x| x == "mcap") {
                files.push(p);
            }
        }
        files.sort();
    } else {
        files.push(path.to_path_buf());
    }
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    for f in &files {
        let mut r = std::fs::File::open(f).map_err(io("cannot read", f))?;
        loop {
            let n = r.read(&mut buf).map_err(io("cannot read", f))?;
            if n == 0 {
                break;
            }
            h.update(&buf[..n]);
        }
    }
    let hex: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    Ok(format!("sha256:{hex}"))
}

/// The outcome of `replay --ledger`.
#[derive(Debug, Clone)]
pub struct LedgerReplay {
    /// The replay's summary.
    pub summary: ReplaySummary,
    /// The prior that was loaded, per channel.
    pub prior: [Option<Combined>; 2],
    /// The flight written (`None`: no aid update, nothing written).
    pub written: Option<FlightRecord>,
    /// The unit's combination after the flight, per channel.
    pub combined: [Option<Combined>; 2],
}

/// `replay --ledger F`: the unit (`hardware_id`) loaded from `ledger` as the prior,
/// the bag replayed, the flight written (one transaction; a bag replayed twice is
/// stored once, under its digest).
///
/// A ledger that cannot be opened or read is an error here (the node, by contrast,
/// runs on without the prior).
///
/// # Errors
/// [`LedgerCmdError`].
pub fn replay_into_ledger(
    input: &Path,
    opts: &ReplayOptions,
    ledger: &Path,
) -> Result<LedgerReplay, LedgerCmdError> {
    let mut l = Ledger::open(ledger)?;
    let hardware_id = opts.params.io.hardware_id.clone();
    let mut session = LedgerSession {
        flights: l.flights(&hardware_id)?,
        flight_id: Some(bag_digest(input)?),
        half_life_h: opts.params.io.ledger_half_life,
        hardware_id: hardware_id.clone(),
        ..LedgerSession::default()
    };
    let summary = replay::replay_with_ledger(input, opts, &mut session)?;
    if let Some(r) = &session.record {
        l.write_flight(r)?;
    }
    let flights = l.flights(&hardware_id)?;
    let combined = combined_of(&flights, opts.params.io.ledger_half_life);
    Ok(LedgerReplay {
        summary,
        prior: session.prior,
        written: session.record,
        combined,
    })
}

fn combined_of(flights: &[FlightRecord], half_life_h: f64) -> [Option<Combined>; 2] {
    let Some(grid) = flights.last().map(|f| f.grid) else {
        return [None, None];
    };
    CHANNELS.map(|c| combine(flights, c, &grid, half_life_h))
}

/// `ledger import BAGS...`: each bag replayed as a flight of the unit `hardware_id`
/// into the ledger (raw bags with the input topics; the results bags go through the
/// same path when they carry the input topics, as `replay` copies them). Returns one
/// line per bag.
///
/// # Errors
/// [`LedgerCmdError`] on the first bag that fails.
pub fn import(
    bags: &[PathBuf],
    params: &Params,
    ledger: &Path,
) -> Result<Vec<String>, LedgerCmdError> {
    let bags = replay::expand_inputs(bags)?;
    let tmp = std::env::temp_dir().join(format!("ins-health-import-{}", std::process::id()));
    let mut lines = Vec::new();
    for (i, bag) in bags.iter().enumerate() {
        let out = tmp.join(format!("{i}.mcap"));
        let _ = std::fs::create_dir_all(&tmp);
        let opts = ReplayOptions {
            params: params.clone(),
            output: BagOutput {
                path: out.clone(),
                compression: Compression::Lz4,
                layout: Layout::Bare,
            },
            progress: false,
            with_nominal: false,
        };
        let r = replay_into_ledger(bag, &opts, ledger);
        let _ = std::fs::remove_file(&out);
        let r = r?;
        lines.push(match &r.written {
            Some(f) => format!(
                "{}: flight {} of {}, {:.2} h",
                bag.display(),
                f.flight_id,
                f.hardware_id,
                f.aid_hours
            ),
            None => format!("{}: no aid update, nothing written", bag.display()),
        });
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(lines)
}

fn ident_json(id: &Identification) -> Value {
    json!({
        "tau_w": id.tau, "tau_w_lo": id.tau_lo, "tau_w_hi": id.tau_hi,
        "sigma_w": id.sigma, "sigma_w_lo": id.sigma_lo, "sigma_w_hi": id.sigma_hi,
        "q_w": id.q, "q_w_lo": id.q_lo, "q_w_hi": id.q_hi,
    })
}

/// A unit's history: its flights, combination and trend.
#[derive(Debug, Clone)]
pub struct UnitHistory {
    /// The unit.
    pub hardware_id: String,
    /// Its flights in start order.
    pub flights: Vec<FlightRecord>,
    /// Per channel.
    pub combined: [Option<Combined>; 2],
    /// Per channel.
    pub trend: [Trend; 2],
}

impl UnitHistory {
    /// The unit `hardware_id` of the ledger at `path`, combined with `half_life_h` and
    /// tested at `false_alarms_per_hour`.
    ///
    /// # Errors
    /// [`LedgerCmdError`]; [`LedgerCmdError::NoSuchUnit`] when it has no flights.
    pub fn load(
        path: &Path,
        hardware_id: &str,
        half_life_h: f64,
        false_alarms_per_hour: f64,
    ) -> Result<Self, LedgerCmdError> {
        let l = Ledger::open(path)?;
        let flights = l.flights(hardware_id)?;
        if flights.is_empty() {
            return Err(LedgerCmdError::NoSuchUnit {
                location: l.location(),
                hardware_id: hardware_id.to_owned(),
                units: l.units()?.join(", "),
            });
        }
        Ok(Self::of(
            hardware_id,
            flights,
            half_life_h,
            false_alarms_per_hour,
        ))
    }

    /// The history of `flights`.
    pub fn of(
        hardware_id: &str,
        flights: Vec<FlightRecord>,
        half_life_h: f64,
        false_alarms_per_hour: f64,
    ) -> Self {
        Self {
            hardware_id: hardware_id.to_owned(),
            combined: combined_of(&flights, half_life_h),
            trend: CHANNELS.map(|c| trend(&flights, c, false_alarms_per_hour)),
            flights,
        }
    }

    /// The JSON object of `ledger show --json` (SI units).
    pub fn to_json(&self) -> Value {
        let flights: Vec<Value> = self
            .flights
            .iter()
            .map(|f| {
                let mut channels = serde_json::Map::new();
                for (k, name) in CHANNELS.iter().enumerate() {
                    if let Some(c) = f.channel(name) {
                        let mut v = ident_json(&c.identification);
                        if let Some(t) = self.trend[k]
                            .tests
                            .iter()
                            .find(|t| t.flight_id == f.flight_id)
                        {
                            v["trend_statistic"] = json!(t.statistic);
                            v["trend_threshold"] = json!(t.threshold);
                        }
                        v["flags"] = c.flags.clone();
                        channels.insert((*name).to_owned(), v);
                    }
                }
                json!({
                    "id": f.flight_id,
                    "start_ns": f.start_ns,
                    "end_ns": f.end_ns,
                    "hours": f.aid_hours,
                    "software_version": f.software_version,
                    "params_digest": f.params_digest,
                    "channels": channels,
                })
            })
            .collect();
        let mut combined = serde_json::Map::new();
        let mut changed = serde_json::Map::new();
        for (k, name) in CHANNELS.iter().enumerate() {
            let v = match &self.combined[k] {
                Some(c) => {
                    let mut v = ident_json(&c.identification);
                    v["hours"] = json!(c.hours);
                    v["flights"] = json!(c.flights);
                    v["skipped"] = json!(c.skipped);
                    v
                }
                None => Value::Null,
            };
            combined.insert((*name).to_owned(), v);
            changed.insert((*name).to_owned(), json!(self.trend[k].changed_at));
        }
        json!({
            "hardware_id": self.hardware_id,
            "flights": flights,
            "combined": combined,
            "drift_model_changed": changed,
        })
    }

    /// The table of `ledger show`: per flight and channel the flight's values, then
    /// the combination and the trend (tau in s, sigma in deg/h, q in (deg/h)^2/h).
    pub fn to_table(&self) -> String {
        let q_unit = DEG_PER_HOUR * DEG_PER_HOUR / 3600.0;
        let fmt = |id: &Identification| {
            format!(
                "{:>7.0} [{:>6.0}, {:>6.0}]  {:>6.3} [{:>6.3}, {:>6.3}]  {:>8.4} [{:>8.4}, {:>8.4}]",
                id.tau,
                id.tau_lo,
                id.tau_hi,
                id.sigma / DEG_PER_HOUR,
                id.sigma_lo / DEG_PER_HOUR,
                id.sigma_hi / DEG_PER_HOUR,
                id.q / q_unit,
                id.q_lo / q_unit,
                id.q_hi / q_unit
            )
        };
        let mut s = String::new();
        let _ = writeln!(
            s,
            "unit {}: {} flight(s); tau_w s [95 %], sigma_w deg/h [95 %], q_w (deg/h)^2/h [95 %]",
            self.hardware_id,
            self.flights.len()
        );
        for f in &self.flights {
            for (k, name) in CHANNELS.iter().enumerate() {
                let Some(c) = f.channel(name) else { continue };
                let trend = self.trend[k]
                    .tests
                    .iter()
                    .find(|t| t.flight_id == f.flight_id)
                    .map_or(String::new(), |t| {
                        format!(
                            "  trend {:.1}/{:.1}{}",
                            t.statistic,
                            t.threshold,
                            if t.statistic > t.threshold {
                                " CHANGED"
                            } else {
                                ""
                            }
                        )
                    });
                let _ = writeln!(
                    s,
                    "{:<24.24} {:>6.2} h {:<5} {}{}",
                    f.flight_id,
                    f.aid_hours,
                    name,
                    fmt(&c.identification),
                    trend
                );
            }
        }
        for (k, name) in CHANNELS.iter().enumerate() {
            match &self.combined[k] {
                Some(c) => {
                    let _ = writeln!(
                        s,
                        "combined {:<5} {:>7.2} h {} flight(s)  {}",
                        name,
                        c.hours,
                        c.flights,
                        fmt(&c.identification)
                    );
                    for sk in &c.skipped {
                        let _ = writeln!(s, "  skipped {}: {}", sk.flight_id, sk.reason);
                    }
                }
                None => {
                    let _ = writeln!(s, "combined {name}: no compatible flight");
                }
            }
            let _ = writeln!(
                s,
                "drift_model_changed {:<5} {}",
                name,
                self.trend[k].changed_at.as_deref().unwrap_or("no")
            );
        }
        s
    }
}

/// `ledger export --format csv`: one line per flight and channel, every unit (no
/// surfaces: `--format json` has them).
///
/// # Errors
/// [`LedgerCmdError`].
pub fn export_csv(path: &Path) -> Result<String, LedgerCmdError> {
    let l = Ledger::open(path)?;
    let mut s = String::from(
        "hardware_id,flight_id,channel,start_ns,end_ns,aid_hours,tau_w,tau_w_lo,tau_w_hi,sigma_w,sigma_w_lo,sigma_w_hi,q_w,q_w_lo,q_w_hi,software_version,params_digest\n",
    );
    let quote = |t: &str| {
        if t.contains([',', '"', '\n']) {
            format!("\"{}\"", t.replace('"', "\"\""))
        } else {
            t.to_owned()
        }
    };
    for unit in l.units()? {
        for f in l.flights(&unit)? {
            for c in &f.channels {
                let id = &c.identification;
                let _ = writeln!(
                    s,
                    "{},{},{},{},{},{},{},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{},{}",
                    quote(&f.hardware_id),
                    quote(&f.flight_id),
                    c.channel,
                    f.start_ns,
                    f.end_ns,
                    f.aid_hours,
                    id.tau,
                    id.tau_lo,
                    id.tau_hi,
                    id.sigma,
                    id.sigma_lo,
                    id.sigma_hi,
                    id.q,
                    id.q_lo,
                    id.q_hi,
                    quote(&f.software_version),
                    f.params_digest
                );
            }
        }
    }
    Ok(s)
}

/// `ledger export --format json`: every unit's flights with their surfaces,
/// combinations and trends.
///
/// # Errors
/// [`LedgerCmdError`].
pub fn export_json(
    path: &Path,
    half_life_h: f64,
    false_alarms_per_hour: f64,
) -> Result<Value, LedgerCmdError> {
    let l = Ledger::open(path)?;
    let mut units = Vec::new();
    for unit in l.units()? {
        let flights = l.flights(&unit)?;
        let records = serde_json::to_value(&flights).unwrap_or_default();
        let mut v = UnitHistory::of(&unit, flights, half_life_h, false_alarms_per_hour).to_json();
        v["records"] = records;
        units.push(v);
    }
    Ok(json!({ "units": units }))
}

/// What `ledger copy` did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CopySummary {
    /// Per unit copied: its hardware id and flights.
    pub units: Vec<(String, usize)>,
    /// The source, as shown (password hidden).
    pub from: String,
    /// The destination, as shown.
    pub to: String,
}

/// `ledger copy`: every flight of `units` (every unit when empty) from the ledger
/// `from` into `to` (each flight in one transaction; a flight already there is
/// replaced, so a copy interrupted and run again completes it), then read back from
/// `to` and compared with the source, field for field.
///
/// # Errors
/// [`LedgerCmdError::NoSuchUnit`] for a unit named that `from` does not have (before
/// anything is written); [`LedgerCmdError::Ledger`]; [`LedgerCmdError::CopyMismatch`]
/// when the destination does not give back what was written.
pub fn copy(from: &Path, to: &Path, units: &[String]) -> Result<CopySummary, LedgerCmdError> {
    let src = Ledger::open(from)?;
    let mut dst = Ledger::open(to)?;
    let there = src.units()?;
    let units: Vec<String> = if units.is_empty() {
        there.clone()
    } else {
        units.to_vec()
    };
    if let Some(missing) = units.iter().find(|u| !there.contains(u)) {
        return Err(LedgerCmdError::NoSuchUnit {
            location: src.location(),
            hardware_id: missing.clone(),
            units: there.join(", "),
        });
    }
    let mut out = CopySummary {
        units: Vec::new(),
        from: src.location(),
        to: dst.location(),
    };
    for unit in &units {
        let flights = src.flights(unit)?;
        for f in &flights {
            dst.write_flight(f)?;
        }
        let back = dst.flights(unit)?;
        let missing = flights.iter().filter(|f| !back.contains(f)).count();
        if missing > 0 {
            return Err(LedgerCmdError::CopyMismatch {
                to: dst.location(),
                hardware_id: unit.clone(),
                missing,
            });
        }
        out.units.push((unit.clone(), flights.len()));
    }
    Ok(out)
}
