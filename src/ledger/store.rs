//! The ledger's storage, one schema on two backends: an embedded SQLite file (the
//! default: [`sqlite`](super::sqlite)) or a PostgreSQL server shared by a fleet
//! ([`postgres`](super::postgres)). [`Ledger::open`] chooses by the location: a
//! `postgresql://` (or `postgres://`) URL is a server, anything else a file.
//! `docs/ledger.md` documents the schema and its migrations.
//!
//! What both backends guarantee:
//! - **A flight is written in one transaction**: a writer killed during the write
//!   leaves the flight either all there or not there at all.
//! - **Several writers at once** (nodes and replays on one ledger): writes of one flight
//!   are serialised (SQLite's write lock; a PostgreSQL advisory lock per flight), so a
//!   flight is never doubled nor lost, and a flight written again (the node writes every
//!   `ledger_period`, a bag replayed twice) replaces its rows: the key is (hardware id,
//!   flight id, channel).
//! - **Versions**: a `schema_version` table; an older ledger is migrated in one
//!   transaction at open (serialised between openers), a newer one refused
//!   ([`LedgerError::Newer`]).

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

use super::postgres::PgStore;
use super::sqlite::SqliteStore;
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

/// An open ledger: a SQLite file or a PostgreSQL database.
#[derive(Debug)]
pub struct Ledger {
    store: Store,
}

#[derive(Debug)]
enum Store {
    Sqlite(SqliteStore),
    Postgres(PgStore),
}

/// Whether `location` names a PostgreSQL server rather than a file.
pub fn is_postgres_url(location: &str) -> bool {
    location.starts_with("postgresql://") || location.starts_with("postgres://")
}

impl Ledger {
    /// Opens (or creates) the ledger at `location` and migrates it to
    /// [`SCHEMA_VERSION`]: a `postgresql://user@host:port/db` URL (the database must
    /// exist; the tables are created) or a file path (created if missing).
    ///
    /// # Errors
    /// [`LedgerError::Sqlite`] for a file that cannot be opened or is not a database,
    /// [`LedgerError::Postgres`] for a server that cannot be reached or refuses,
    /// [`LedgerError::Newer`] for a newer schema.
    pub fn open(location: impl AsRef<OsStr>) -> Result<Self, LedgerError> {
        Self::open_at_version(location, SCHEMA_VERSION)
    }

    /// Opens the ledger and migrates it to `version` only (tests of the migrations).
    ///
    /// # Errors
    /// As [`Ledger::open`].
    #[doc(hidden)]
    pub fn open_at_version(location: impl AsRef<OsStr>, version: i64) -> Result<Self, LedgerError> {
        let location = location.as_ref();
        let version = version.clamp(0, SCHEMA_VERSION);
        let store = match location.to_str().filter(|l| is_postgres_url(l)) {
            Some(url) => Store::Postgres(PgStore::open(url, version)?),
            None => Store::Sqlite(SqliteStore::open(Path::new(location), version)?),
        };
        Ok(Self { store })
    }

    /// The schema version of the ledger (0: empty).
    ///
    /// # Errors
    /// [`LedgerError::Sqlite`], [`LedgerError::Postgres`].
    pub fn schema_version(&self) -> Result<i64, LedgerError> {
        match &self.store {
            Store::Sqlite(s) => s.schema_version(),
            Store::Postgres(s) => s.schema_version(),
        }
    }

    /// Writes a flight, every channel, in one transaction; a flight already there
    /// (same hardware id and flight id) is replaced.
    ///
    /// # Errors
    /// [`LedgerError::Sqlite`], [`LedgerError::Postgres`] (the ledger is left as it
    /// was).
    pub fn write_flight(&mut self, f: &FlightRecord) -> Result<(), LedgerError> {
        match &mut self.store {
            Store::Sqlite(s) => s.write_flight(f),
            Store::Postgres(s) => s.write_flight(f),
        }
    }

    /// The units in the ledger, sorted (bytewise).
    ///
    /// # Errors
    /// [`LedgerError::Sqlite`], [`LedgerError::Postgres`].
    pub fn units(&self) -> Result<Vec<String>, LedgerError> {
        match &self.store {
            Store::Sqlite(s) => s.units(),
            Store::Postgres(s) => s.units(),
        }
    }

    /// The unit's flights in start order, each with its channels (east, north).
    ///
    /// # Errors
    /// [`LedgerError::Sqlite`], [`LedgerError::Postgres`], [`LedgerError::BadRow`].
    pub fn flights(&self, hardware_id: &str) -> Result<Vec<FlightRecord>, LedgerError> {
        let rows = match &self.store {
            Store::Sqlite(s) => s.rows(hardware_id)?,
            Store::Postgres(s) => s.rows(hardware_id)?,
        };
        let location = self.location();
        let mut out: Vec<FlightRecord> = Vec::new();
        for row in rows {
            let (flight, channel) = row.into_records(&location)?;
            match out.last_mut() {
                Some(last) if last.flight_id == flight.flight_id => last.channels.push(channel),
                _ => {
                    let mut flight = flight;
                    flight.channels.push(channel);
                    out.push(flight);
                }
            }
        }
        Ok(out)
    }

    /// Where the ledger is: the file, or the server's URL with its password hidden.
    pub fn location(&self) -> String {
        match &self.store {
            Store::Sqlite(s) => s.path().display().to_string(),
            Store::Postgres(s) => s.location().to_owned(),
        }
    }

    /// A consistency check: SQLite's `PRAGMA integrity_check`; on PostgreSQL (which
    /// keeps its own files consistent) that the version row is single and every row is
    /// readable. `"ok"` for a sound ledger, else what is wrong.
    ///
    /// # Errors
    /// [`LedgerError::Sqlite`], [`LedgerError::Postgres`].
    pub fn integrity_check(&self) -> Result<String, LedgerError> {
        match &self.store {
            Store::Sqlite(s) => s.integrity_check(),
            Store::Postgres(s) => s.integrity_check(),
        }
    }

    /// Sets the stored schema version (tests of the version rules: a ledger "from a
    /// newer ins-health").
    ///
    /// # Errors
    /// [`LedgerError::Sqlite`], [`LedgerError::Postgres`].
    #[doc(hidden)]
    pub fn force_schema_version(&mut self, version: i64) -> Result<(), LedgerError> {
        match &mut self.store {
            Store::Sqlite(s) => s.force_schema_version(version),
            Store::Postgres(s) => s.force_schema_version(version),
        }
    }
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

    fn into_records(self, location: &str) -> Result<(FlightRecord, ChannelRecord), LedgerError> {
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
