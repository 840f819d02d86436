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
use std::path::Path;

use super::FlightRecord;
use super::postgres::PgStore;
use super::schema::{LedgerError, SCHEMA_VERSION};
use super::sqlite::SqliteStore;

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
