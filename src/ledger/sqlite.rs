//! The ledger's storage: an embedded SQLite file (the library compiled in, `rusqlite`
//! with `bundled`), one row per flight and channel. `docs/ledger.md` documents the
//! schema and its migrations.
//!
//! - **Write-ahead log** (`journal_mode=WAL`, `synchronous=NORMAL`): a flight is
//!   written in one transaction, so a process killed during the write leaves the
//!   flight either all there or not there at all; readers do not block the writer.
//! - **Several writers** (two nodes on one file): each write takes the write lock at
//!   its start (`BEGIN IMMEDIATE`) and waits for the other's up to [`BUSY_TIMEOUT`];
//!   SQLite's locking keeps the file consistent.
//! - **A flight written again** (the node writes every `ledger_period`, a bag replayed
//!   twice) replaces its rows: the key is (hardware id, flight id, channel).
//! - **Versions**: a `schema_version` table; an older file is migrated in one
//!   transaction at open, a newer one refused ([`LedgerError::Newer`]).

use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::{Connection, OptionalExtension as _, TransactionBehavior, params};

use super::{ChannelRecord, FlightRecord, GridDef};
use crate::estimation::surface::Identification;

/// How long a write waits for another writer's lock.
pub const BUSY_TIMEOUT: Duration = Duration::from_secs(10);

/// The schema this build writes.
pub const SCHEMA_VERSION: i64 = 2;

/// The migrations, in order: `MIGRATIONS[i]` takes a file from version `i` to `i + 1`.
const MIGRATIONS: [&str; SCHEMA_VERSION as usize] = [
    // 1: the flights table.
    "CREATE TABLE flights (
        hardware_id TEXT NOT NULL,
        flight_id TEXT NOT NULL,
        channel TEXT NOT NULL,
        start_ns INTEGER NOT NULL,
        end_ns INTEGER NOT NULL,
        aid_hours REAL NOT NULL,
        tau_min REAL NOT NULL,
        tau_max REAL NOT NULL,
        tau_cells INTEGER NOT NULL,
        sigma_min REAL NOT NULL,
        sigma_max REAL NOT NULL,
        sigma_cells INTEGER NOT NULL,
        nominal_tau REAL NOT NULL,
        nominal_sigma REAL NOT NULL,
        interval_chi2 REAL NOT NULL,
        surface BLOB NOT NULL,
        tau REAL, tau_lo REAL, tau_hi REAL,
        sigma REAL, sigma_lo REAL, sigma_hi REAL,
        q REAL, q_lo REAL, q_hi REAL,
        flags TEXT NOT NULL,
        alarms TEXT NOT NULL,
        counters TEXT NOT NULL,
        software_version TEXT NOT NULL,
        params_digest TEXT NOT NULL,
        PRIMARY KEY (hardware_id, flight_id, channel)
    );",
    // 2: the time of writing, and an index for a unit's flights in order.
    "ALTER TABLE flights ADD COLUMN written_unix_s INTEGER NOT NULL DEFAULT 0;
     CREATE INDEX flights_by_unit ON flights (hardware_id, start_ns);",
];

/// What can go wrong with a ledger file.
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
    /// The file was written by a newer ins-health.
    #[error(
        "ledger {path}: schema version {found} is newer than this ins-health supports ({supported}); use a newer ins-health or another ledger file"
    )]
    Newer {
        /// The file.
        path: PathBuf,
        /// Its version.
        found: i64,
        /// Ours.
        supported: i64,
    },
    /// A row that cannot be a flight (a surface of the wrong length, bad JSON).
    #[error("ledger {path}: flight {flight_id} ({channel}): {detail}")]
    BadRow {
        /// The file.
        path: PathBuf,
        /// The flight.
        flight_id: String,
        /// The channel.
        channel: String,
        /// What is wrong.
        detail: String,
    },
}

/// An open ledger file.
#[derive(Debug)]
pub struct Ledger {
    conn: Connection,
    path: PathBuf,
}

impl Ledger {
    /// Opens (or creates) the ledger at `path` and migrates it to [`SCHEMA_VERSION`].
    ///
    /// # Errors
    /// [`LedgerError::Sqlite`] for a file that cannot be opened or is not a database,
    /// [`LedgerError::Newer`] for a newer schema.
    pub fn open(path: &Path) -> Result<Self, LedgerError> {
        let conn = Connection::open(path).map_err(|e| sql(path, e))?;
        let mut ledger = Self {
            conn,
            path: path.to_path_buf(),
        };
        ledger.configure()?;
        ledger.migrate(SCHEMA_VERSION)?;
        Ok(ledger)
    }

    /// Opens the ledger and migrates it to `version` only (tests of the migrations).
    ///
    /// # Errors
    /// As [`Ledger::open`].
    #[doc(hidden)]
    pub fn open_at_version(path: &Path, version: i64) -> Result<Self, LedgerError> {
        let conn = Connection::open(path).map_err(|e| sql(path, e))?;
        let mut ledger = Self {
            conn,
            path: path.to_path_buf(),
        };
        ledger.configure()?;
        ledger.migrate(version.clamp(0, SCHEMA_VERSION))?;
        Ok(ledger)
    }

    fn configure(&mut self) -> Result<(), LedgerError> {
        let p = self.path.clone();
        self.conn
            .busy_timeout(BUSY_TIMEOUT)
            .map_err(|e| sql(&p, e))?;
        // journal_mode returns the mode set; a query, not an execute.
        let _mode: String = self
            .conn
            .query_row("PRAGMA journal_mode=WAL", [], |r| r.get(0))
            .map_err(|e| sql(&p, e))?;
        self.conn
            .execute_batch("PRAGMA synchronous=NORMAL;")
            .map_err(|e| sql(&p, e))
    }

    /// The schema version of the file (0: empty).
    ///
    /// # Errors
    /// [`LedgerError::Sqlite`].
    pub fn schema_version(&self) -> Result<i64, LedgerError> {
        version_of(&self.conn).map_err(|e| sql(&self.path, e))
    }

    fn migrate(&mut self, target: i64) -> Result<(), LedgerError> {
        let p = self.path.clone();
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(|e| sql(&p, e))?;
        tx.execute_batch("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL);")
            .map_err(|e| sql(&p, e))?;
        let found = version_of(&tx).map_err(|e| sql(&p, e))?;
        if found > SCHEMA_VERSION {
            return Err(LedgerError::Newer {
                path: p,
                found,
                supported: SCHEMA_VERSION,
            });
        }
        for m in MIGRATIONS.iter().take(target as usize).skip(found as usize) {
            tx.execute_batch(m).map_err(|e| sql(&p, e))?;
        }
        if target > found {
            tx.execute("DELETE FROM schema_version", [])
                .map_err(|e| sql(&p, e))?;
            tx.execute("INSERT INTO schema_version (version) VALUES (?1)", [target])
                .map_err(|e| sql(&p, e))?;
        }
        tx.commit().map_err(|e| sql(&p, e))
    }

    /// Writes a flight, every channel, in one transaction; a flight already there
    /// (same hardware id and flight id) is replaced.
    ///
    /// # Errors
    /// [`LedgerError::Sqlite`] (the file is left as it was).
    pub fn write_flight(&mut self, f: &FlightRecord) -> Result<(), LedgerError> {
        let p = self.path.clone();
        let written = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs() as i64);
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(|e| sql(&p, e))?;
        tx.execute(
            "DELETE FROM flights WHERE hardware_id = ?1 AND flight_id = ?2",
            params![f.hardware_id, f.flight_id],
        )
        .map_err(|e| sql(&p, e))?;
        {
            let mut stmt = tx
                .prepare_cached(
                    "INSERT INTO flights (hardware_id, flight_id, channel, start_ns, end_ns,
                     aid_hours, tau_min, tau_max, tau_cells, sigma_min, sigma_max,
                     sigma_cells, nominal_tau, nominal_sigma, interval_chi2, surface,
                     tau, tau_lo, tau_hi, sigma, sigma_lo, sigma_hi, q, q_lo, q_hi,
                     flags, alarms, counters, software_version, params_digest,
                     written_unix_s)
                     VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14,
                     ?15, ?16, ?17, ?18, ?19, ?20, ?21, ?22, ?23, ?24, ?25, ?26, ?27,
                     ?28, ?29, ?30, ?31)",
                )
                .map_err(|e| sql(&p, e))?;
            let g = &f.grid;
            let counters = f.counters.to_string();
            for c in &f.channels {
                let id = &c.identification;
                let blob: Vec<u8> = c.surface.iter().flat_map(|v| v.to_le_bytes()).collect();
                stmt.execute(params![
                    f.hardware_id,
                    f.flight_id,
                    c.channel,
                    f.start_ns,
                    f.end_ns,
                    f.aid_hours,
                    g.tau_min,
                    g.tau_max,
                    g.tau_cells as i64,
                    g.sigma_min,
                    g.sigma_max,
                    g.sigma_cells as i64,
                    g.nominal_tau,
                    g.nominal_sigma,
                    g.interval_chi2,
                    blob,
                    id.tau,
                    id.tau_lo,
                    id.tau_hi,
                    id.sigma,
                    id.sigma_lo,
                    id.sigma_hi,
                    id.q,
                    id.q_lo,
                    id.q_hi,
                    c.flags.to_string(),
                    c.alarms.to_string(),
                    counters,
                    f.software_version,
                    f.params_digest,
                    written,
                ])
                .map_err(|e| sql(&p, e))?;
            }
        }
        tx.commit().map_err(|e| sql(&p, e))
    }

    /// The units in the ledger, sorted.
    ///
    /// # Errors
    /// [`LedgerError::Sqlite`].
    pub fn units(&self) -> Result<Vec<String>, LedgerError> {
        let p = &self.path;
        let mut stmt = self
            .conn
            .prepare("SELECT DISTINCT hardware_id FROM flights ORDER BY hardware_id")
            .map_err(|e| sql(p, e))?;
        let rows = stmt
            .query_map([], |r| r.get::<_, String>(0))
            .map_err(|e| sql(p, e))?;
        rows.collect::<Result<_, _>>().map_err(|e| sql(p, e))
    }

    /// The unit's flights in start order, each with its channels (east, north).
    ///
    /// # Errors
    /// [`LedgerError::Sqlite`], [`LedgerError::BadRow`].
    pub fn flights(&self, hardware_id: &str) -> Result<Vec<FlightRecord>, LedgerError> {
        let p = &self.path;
        let mut stmt = self
            .conn
            .prepare_cached(
                "SELECT hardware_id, flight_id, channel, start_ns, end_ns, aid_hours,
                 tau_min, tau_max, tau_cells, sigma_min, sigma_max, sigma_cells,
                 nominal_tau, nominal_sigma, interval_chi2, surface,
                 tau, tau_lo, tau_hi, sigma, sigma_lo, sigma_hi, q, q_lo, q_hi,
                 flags, alarms, counters, software_version, params_digest
                 FROM flights WHERE hardware_id = ?1
                 ORDER BY start_ns, flight_id, channel",
            )
            .map_err(|e| sql(p, e))?;
        let mut rows = stmt.query([hardware_id]).map_err(|e| sql(p, e))?;
        let mut out: Vec<FlightRecord> = Vec::new();
        while let Some(r) = rows.next().map_err(|e| sql(p, e))? {
            let row = Row::read(r).map_err(|e| sql(p, e))?;
            let (flight, channel) = row.into_records(p)?;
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

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// SQLite's `PRAGMA integrity_check`: `"ok"` for a sound file.
    ///
    /// # Errors
    /// [`LedgerError::Sqlite`].
    pub fn integrity_check(&self) -> Result<String, LedgerError> {
        self.conn
            .query_row("PRAGMA integrity_check", [], |r| r.get(0))
            .map_err(|e| sql(&self.path, e))
    }
}

fn version_of(conn: &Connection) -> rusqlite::Result<i64> {
    let exists: Option<String> = conn
        .query_row(
            "SELECT name FROM sqlite_master WHERE type = 'table' AND name = 'schema_version'",
            [],
            |r| r.get(0),
        )
        .optional()?;
    if exists.is_none() {
        return Ok(0);
    }
    Ok(conn
        .query_row("SELECT MAX(version) FROM schema_version", [], |r| {
            r.get::<_, Option<i64>>(0)
        })
        .optional()?
        .flatten()
        .unwrap_or(0))
}

fn sql(path: &Path, source: rusqlite::Error) -> LedgerError {
    LedgerError::Sqlite {
        path: path.to_path_buf(),
        source,
    }
}

/// One row, as read.
struct Row {
    hardware_id: String,
    flight_id: String,
    channel: String,
    start_ns: i64,
    end_ns: i64,
    aid_hours: f64,
    grid: [f64; 9],
    surface: Vec<u8>,
    id: [Option<f64>; 9],
    flags: String,
    alarms: String,
    counters: String,
    software_version: String,
    params_digest: String,
}

impl Row {
    fn read(r: &rusqlite::Row<'_>) -> rusqlite::Result<Self> {
        let mut grid = [0.0; 9];
        for (k, g) in grid.iter_mut().enumerate() {
            *g = match k {
                2 | 5 => r.get::<_, i64>(6 + k)? as f64,
                _ => r.get(6 + k)?,
            };
        }
        let mut id = [None; 9];
        for (k, v) in id.iter_mut().enumerate() {
            *v = r.get(16 + k)?;
        }
        Ok(Self {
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

    fn into_records(self, path: &Path) -> Result<(FlightRecord, ChannelRecord), LedgerError> {
        let bad = |detail: String| LedgerError::BadRow {
            path: path.to_path_buf(),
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
