//! The ledger on an embedded SQLite file (the library compiled in, `rusqlite` with
//! `bundled`), one row per flight and channel; [`super::store`] has what both backends
//! guarantee.
//!
//! - **Write-ahead log** (`journal_mode=WAL`, `synchronous=NORMAL`): readers do not
//!   block the writer.
//! - **Several writers** (two nodes on one file): each write takes the write lock at
//!   its start (`BEGIN IMMEDIATE`) and waits for the other's up to [`BUSY_TIMEOUT`].

use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::{Connection, OptionalExtension as _, TransactionBehavior, params};

use super::FlightRecord;
use super::schema::{COLUMNS, ColumnValue, Columns, LedgerError, Row, SCHEMA_VERSION, now_unix_s};

/// How long a write waits for another writer's lock.
pub const BUSY_TIMEOUT: Duration = Duration::from_secs(10);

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

/// An open SQLite ledger file.
#[derive(Debug)]
pub(super) struct SqliteStore {
    conn: Connection,
    path: PathBuf,
}

impl SqliteStore {
    /// Opens (or creates) the file and migrates it to `version`.
    ///
    /// Several processes opening a new file at once race to switch it to WAL, and
    /// SQLite answers the loser "database is locked" at once (its busy handler is not
    /// called for that switch): the open is retried until [`BUSY_TIMEOUT`].
    pub(super) fn open(path: &Path, version: i64) -> Result<Self, LedgerError> {
        let deadline = std::time::Instant::now() + BUSY_TIMEOUT;
        loop {
            match Self::try_open(path, version) {
                Err(LedgerError::Sqlite { source, .. })
                    if is_busy(&source) && std::time::Instant::now() < deadline =>
                {
                    std::thread::sleep(Duration::from_millis(5));
                }
                other => return other,
            }
        }
    }

    fn try_open(path: &Path, version: i64) -> Result<Self, LedgerError> {
        let conn = Connection::open(path).map_err(|e| sql(path, e))?;
        let mut store = Self {
            conn,
            path: path.to_path_buf(),
        };
        store.configure()?;
        store.migrate(version)?;
        Ok(store)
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

    pub(super) fn schema_version(&self) -> Result<i64, LedgerError> {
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
                location: p.display().to_string(),
                found,
                supported: SCHEMA_VERSION,
            });
        }
        for m in MIGRATIONS.iter().take(target as usize).skip(found as usize) {
            tx.execute_batch(m).map_err(|e| sql(&p, e))?;
        }
        if target > found {
            set_version(&tx, target).map_err(|e| sql(&p, e))?;
        }
        tx.commit().map_err(|e| sql(&p, e))
    }

    pub(super) fn force_schema_version(&mut self, version: i64) -> Result<(), LedgerError> {
        set_version(&self.conn, version).map_err(|e| sql(&self.path, e))
    }

    pub(super) fn write_flight(&mut self, f: &FlightRecord) -> Result<(), LedgerError> {
        let p = self.path.clone();
        let written = now_unix_s();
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
                .prepare_cached(&format!(
                    "INSERT INTO flights ({COLUMNS}, written_unix_s)
                     VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14,
                     ?15, ?16, ?17, ?18, ?19, ?20, ?21, ?22, ?23, ?24, ?25, ?26, ?27,
                     ?28, ?29, ?30, ?31)"
                ))
                .map_err(|e| sql(&p, e))?;
            for r in Row::of_flight(f) {
                let g = r.grid;
                stmt.execute(params![
                    r.hardware_id,
                    r.flight_id,
                    r.channel,
                    r.start_ns,
                    r.end_ns,
                    r.aid_hours,
                    g[0],
                    g[1],
                    g[2] as i64,
                    g[3],
                    g[4],
                    g[5] as i64,
                    g[6],
                    g[7],
                    g[8],
                    r.surface,
                    r.id[0],
                    r.id[1],
                    r.id[2],
                    r.id[3],
                    r.id[4],
                    r.id[5],
                    r.id[6],
                    r.id[7],
                    r.id[8],
                    r.flags,
                    r.alarms,
                    r.counters,
                    r.software_version,
                    r.params_digest,
                    written,
                ])
                .map_err(|e| sql(&p, e))?;
            }
        }
        tx.commit().map_err(|e| sql(&p, e))
    }

    pub(super) fn units(&self) -> Result<Vec<String>, LedgerError> {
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

    /// The unit's rows in start order (then flight id, channel).
    pub(super) fn rows(&self, hardware_id: &str) -> Result<Vec<Row>, LedgerError> {
        let p = &self.path;
        let mut stmt = self
            .conn
            .prepare_cached(&format!(
                "SELECT {COLUMNS} FROM flights WHERE hardware_id = ?1
                 ORDER BY start_ns, flight_id, channel"
            ))
            .map_err(|e| sql(p, e))?;
        let mut rows = stmt.query([hardware_id]).map_err(|e| sql(p, e))?;
        let mut out = Vec::new();
        while let Some(r) = rows.next().map_err(|e| sql(p, e))? {
            out.push(Row::read(r).map_err(|e| sql(p, e))?);
        }
        Ok(out)
    }

    pub(super) fn path(&self) -> &Path {
        &self.path
    }

    pub(super) fn integrity_check(&self) -> Result<String, LedgerError> {
        self.conn
            .query_row("PRAGMA integrity_check", [], |r| r.get(0))
            .map_err(|e| sql(&self.path, e))
    }
}

fn is_busy(e: &rusqlite::Error) -> bool {
    matches!(
        e.sqlite_error_code(),
        Some(rusqlite::ErrorCode::DatabaseBusy | rusqlite::ErrorCode::DatabaseLocked)
    )
}

fn set_version(conn: &Connection, version: i64) -> rusqlite::Result<()> {
    conn.execute("DELETE FROM schema_version", [])?;
    conn.execute(
        "INSERT INTO schema_version (version) VALUES (?1)",
        [version],
    )?;
    Ok(())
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

impl Columns for rusqlite::Row<'_> {
    type Error = rusqlite::Error;
    fn get<T: ColumnValue>(&self, i: usize) -> rusqlite::Result<T> {
        rusqlite::Row::get(self, i)
    }
}
