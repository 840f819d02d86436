//! What both ledger backends share: the schema's version, the columns of a row and
//! their conversion to and from [`FlightRecord`]s, and the errors.

use std::path::PathBuf;

use super::{ChannelRecord, FlightRecord, GridDef};
use crate::estimation::surface::Identification;

/// The schema this build writes.
pub const SCHEMA_VERSION: i64 = 2;

/// What can go wrong with a ledger.
#[derive(Debug, thiserror::Error)]
pub enum LedgerError {
    /// SQLite failed (unreadable, not a database, locked for longer than the timeout).
    #[error("ledger {path}: {source}")]
    Sqlite {
        /// The file.
        path: PathBuf,
        /// SQLite's error.
        #[source]
        source: rusqlite::Error,
    },
    /// PostgreSQL failed (server unreachable, authentication, a query).
    #[error("ledger {location}: {detail}")]
    Postgres {
        /// The server's URL, password hidden.
        location: String,
        /// The error and its causes, in one line.
        detail: String,
    },
    /// The ledger was written by a newer ins-health.
    #[error(
        "ledger {location}: schema version {found} is newer than this ins-health supports ({supported}); use a newer ins-health or another ledger"
    )]
    Newer {
        /// The file or server.
        location: String,
        /// Its version.
        found: i64,
        /// Ours.
        supported: i64,
    },
    /// A row that cannot be a flight (a surface of the wrong length, bad JSON).
    #[error("ledger {location}: flight {flight_id} ({channel}): {detail}")]
    BadRow {
        /// The file or server.
        location: String,
        /// The flight.
        flight_id: String,
        /// The channel.
        channel: String,
        /// What is wrong.
        detail: String,
    },
}

/// The columns of a row, in the order both backends select them.
pub(super) const COLUMNS: &str = "hardware_id, flight_id, channel, start_ns, end_ns, aid_hours,
     tau_min, tau_max, tau_cells, sigma_min, sigma_max, sigma_cells,
     nominal_tau, nominal_sigma, interval_chi2, surface,
     tau, tau_lo, tau_hi, sigma, sigma_lo, sigma_hi, q, q_lo, q_hi,
     flags, alarms, counters, software_version, params_digest";

/// One row (one flight's channel), as read or to be written, the same for both
/// backends.
pub(super) struct Row {
    pub hardware_id: String,
    pub flight_id: String,
    pub channel: String,
    pub start_ns: i64,
    pub end_ns: i64,
    pub aid_hours: f64,
    /// tau_min, tau_max, tau_cells, sigma_min, sigma_max, sigma_cells, nominal_tau,
    /// nominal_sigma, interval_chi2 (the cell counts as numbers).
    pub grid: [f64; 9],
    /// The surface, f64 little-endian.
    pub surface: Vec<u8>,
    /// tau, tau_lo, tau_hi, sigma, sigma_lo, sigma_hi, q, q_lo, q_hi.
    pub id: [Option<f64>; 9],
    pub flags: String,
    pub alarms: String,
    pub counters: String,
    pub software_version: String,
    pub params_digest: String,
}

/// A backend's row as [`Row::read`] reads it: the value of column `i` (0-based, in
/// [`COLUMNS`]'s order) as the type asked for.
pub(super) trait Columns {
    type Error;
    fn get<T: ColumnValue>(&self, i: usize) -> Result<T, Self::Error>;
}

/// The Rust types of the ledger's columns, readable from both backends.
pub(super) trait ColumnValue:
    rusqlite::types::FromSql + for<'a> ::postgres::types::FromSql<'a>
{
}
impl<T: rusqlite::types::FromSql + for<'a> ::postgres::types::FromSql<'a>> ColumnValue for T {}

impl Row {
    /// Reads a row selected with [`COLUMNS`].
    pub(super) fn read<C: Columns>(r: &C) -> Result<Row, C::Error> {
        let mut grid = [0.0; 9];
        for (k, g) in grid.iter_mut().enumerate() {
            *g = match k {
                2 | 5 => r.get::<i64>(6 + k)? as f64,
                _ => r.get(6 + k)?,
            };
        }
        let mut id = [None; 9];
        for (k, v) in id.iter_mut().enumerate() {
            *v = r.get(16 + k)?;
        }
        Ok(Row {
            hardware_id: r.get(0)?,
            flight_id: r.get(1)?,
            channel: r.get(2)?,
            start_ns: r.get(3)?,
            end_ns: r.get(4)?,
            aid_hours: r.get(5)?,
            grid,
            surface: r.get(15)?,
            id,
            flags: r.get(25)?,
            alarms: r.get(26)?,
            counters: r.get(27)?,
            software_version: r.get(28)?,
            params_digest: r.get(29)?,
        })
    }

    /// The rows of a flight, one per channel.
    pub(super) fn of_flight(f: &FlightRecord) -> Vec<Row> {
        let g = &f.grid;
        let counters = f.counters.to_string();
        f.channels
            .iter()
            .map(|c| {
                let id = &c.identification;
                Row {
                    hardware_id: f.hardware_id.clone(),
                    flight_id: f.flight_id.clone(),
                    channel: c.channel.clone(),
                    start_ns: f.start_ns,
                    end_ns: f.end_ns,
                    aid_hours: f.aid_hours,
                    grid: [
                        g.tau_min,
                        g.tau_max,
                        g.tau_cells as f64,
                        g.sigma_min,
                        g.sigma_max,
                        g.sigma_cells as f64,
                        g.nominal_tau,
                        g.nominal_sigma,
                        g.interval_chi2,
                    ],
                    surface: c.surface.iter().flat_map(|v| v.to_le_bytes()).collect(),
                    id: [
                        id.tau,
                        id.tau_lo,
                        id.tau_hi,
                        id.sigma,
                        id.sigma_lo,
                        id.sigma_hi,
                        id.q,
                        id.q_lo,
                        id.q_hi,
                    ]
                    .map(Some),
                    flags: c.flags.to_string(),
                    alarms: c.alarms.to_string(),
                    counters: counters.clone(),
                    software_version: f.software_version.clone(),
                    params_digest: f.params_digest.clone(),
                }
            })
            .collect()
    }

    pub(super) fn into_records(
        self,
        location: &str,
    ) -> Result<(FlightRecord, ChannelRecord), LedgerError> {
        let bad = |detail: String| LedgerError::BadRow {
            location: location.to_owned(),
            flight_id: self.flight_id.clone(),
            channel: self.channel.clone(),
            detail,
        };
        let g = self.grid;
        let cells = |v: f64| {
            (0.0..=1e6)
                .contains(&v)
                .then_some(v as usize)
                .ok_or_else(|| bad(format!("cell count {v}")))
        };
        let grid = GridDef {
            tau_min: g[0],
            tau_max: g[1],
            tau_cells: cells(g[2])?,
            sigma_min: g[3],
            sigma_max: g[4],
            sigma_cells: cells(g[5])?,
            nominal_tau: g[6],
            nominal_sigma: g[7],
            interval_chi2: g[8],
        };
        if self.surface.len() != grid.cells() * 8 {
            return Err(bad(format!(
                "surface of {} bytes, the grid has {} cells",
                self.surface.len(),
                grid.cells()
            )));
        }
        let surface: Vec<f64> = self
            .surface
            .chunks_exact(8)
            .map(|b| {
                let mut a = [0u8; 8];
                a.copy_from_slice(b);
                f64::from_le_bytes(a)
            })
            .collect();
        let json = |s: &str| -> Result<serde_json::Value, LedgerError> {
            serde_json::from_str(s).map_err(|e| bad(format!("bad JSON: {e}")))
        };
        let v = self.id.map(|x| x.unwrap_or(f64::NAN));
        let identification = Identification {
            tau: v[0],
            tau_lo: v[1],
            tau_hi: v[2],
            sigma: v[3],
            sigma_lo: v[4],
            sigma_hi: v[5],
            q: v[6],
            q_lo: v[7],
            q_hi: v[8],
            d_tau: v[0] - grid.nominal_tau,
            d_sigma: v[3] - grid.nominal_sigma,
            at_edge: false,
            region_at_edge: false,
        };
        // The identification from the surface (the columns are for SQL readers).
        let identification = grid.identify(&surface).unwrap_or(identification);
        let channel = ChannelRecord {
            channel: self.channel.clone(),
            surface,
            identification,
            flags: json(&self.flags)?,
            alarms: json(&self.alarms)?,
        };
        let flight = FlightRecord {
            counters: json(&self.counters)?,
            hardware_id: self.hardware_id,
            flight_id: self.flight_id,
            start_ns: self.start_ns,
            end_ns: self.end_ns,
            aid_hours: self.aid_hours,
            grid,
            channels: Vec::new(),
            software_version: self.software_version,
            params_digest: self.params_digest,
        };
        Ok((flight, channel))
    }
}

/// The time of writing, s since the epoch (0 if the clock is before it).
pub(super) fn now_unix_s() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64)
}
