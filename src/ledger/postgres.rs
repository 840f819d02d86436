//! The ledger on a PostgreSQL server, for a fleet: every node and replay of the fleet
//! writes its flights to one database (`ledger_path` / `--ledger`
//! `postgresql://user@host:port/db`); the schema and its versions are the SQLite
//! file's ([`super::store`]), with PostgreSQL's types.
//!
//! - **Concurrency**: a write is one transaction that first takes an advisory lock on
//!   its (hardware id, flight id), so two writers of the same flight queue instead of
//!   both inserting it; writers of different flights do not wait for each other. The
//!   migration at open takes an advisory lock of its own, so that two nodes starting on
//!   an empty database do not both create the tables.
//! - **A killed writer**: the server rolls its open transaction back; what it wrote
//!   before is committed.
//! - **The connection lives on a thread of its own** (`ledger-postgres`): the
//!   `postgres` client drives its own Tokio runtime, which cannot run inside the node's;
//!   every call is sent to that thread and waited for.
//! - No TLS: the URL's `sslmode` must be `disable` or `prefer` (a plain connection);
//!   a server across a network is reached through an SSH tunnel or a TLS proxy.

use std::str::FromStr as _;
use std::sync::mpsc;
use std::time::Duration;

use postgres::{Client, Config, NoTls};

use super::FlightRecord;
use super::schema::{COLUMNS, ColumnValue, Columns, LedgerError, Row, SCHEMA_VERSION, now_unix_s};

/// How long opening waits for the server.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);

/// Advisory lock key of the migrations (any constant of this program's own).
const MIGRATION_LOCK: i64 = 0x696e_735f_6865_616c; // "ins_heal"

/// The migrations, in order: `MIGRATIONS[i]` takes a database from version `i` to
/// `i + 1`; the same columns as the SQLite file's.
const MIGRATIONS: [&str; SCHEMA_VERSION as usize] = [
    // 1: the flights table.
    "CREATE TABLE flights (
        hardware_id TEXT NOT NULL,
        flight_id TEXT NOT NULL,
        channel TEXT NOT NULL,
        start_ns BIGINT NOT NULL,
        end_ns BIGINT NOT NULL,
        aid_hours DOUBLE PRECISION NOT NULL,
        tau_min DOUBLE PRECISION NOT NULL,
        tau_max DOUBLE PRECISION NOT NULL,
        tau_cells BIGINT NOT NULL,
        sigma_min DOUBLE PRECISION NOT NULL,
        sigma_max DOUBLE PRECISION NOT NULL,
        sigma_cells BIGINT NOT NULL,
        nominal_tau DOUBLE PRECISION NOT NULL,
        nominal_sigma DOUBLE PRECISION NOT NULL,
        interval_chi2 DOUBLE PRECISION NOT NULL,
        surface BYTEA NOT NULL,
        tau DOUBLE PRECISION, tau_lo DOUBLE PRECISION, tau_hi DOUBLE PRECISION,
        sigma DOUBLE PRECISION, sigma_lo DOUBLE PRECISION, sigma_hi DOUBLE PRECISION,
        q DOUBLE PRECISION, q_lo DOUBLE PRECISION, q_hi DOUBLE PRECISION,
        flags TEXT NOT NULL,
        alarms TEXT NOT NULL,
        counters TEXT NOT NULL,
        software_version TEXT NOT NULL,
        params_digest TEXT NOT NULL,
        PRIMARY KEY (hardware_id, flight_id, channel)
    );",
    // 2: the time of writing, and an index for a unit's flights in order.
    "ALTER TABLE flights ADD COLUMN written_unix_s BIGINT NOT NULL DEFAULT 0;
     CREATE INDEX flights_by_unit ON flights (hardware_id, start_ns);",
];

/// A call on the connection's thread: run on the client with `last` = whether it is
/// the last try; `false` back means "the connection was lost, reconnect and run me
/// again".
type Job = Box<dyn FnMut(&mut Client, bool) -> bool + Send>;

/// An open PostgreSQL ledger: the handle of the thread that owns the connection.
#[derive(Debug)]
pub(super) struct PgStore {
    jobs: Option<mpsc::Sender<Job>>,
    worker: Option<std::thread::JoinHandle<()>>,
    location: String,
}

impl PgStore {
    /// Connects to `url` and migrates the database to `version`.
    pub(super) fn open(url: &str, version: i64) -> Result<Self, LedgerError> {
        let location = redact(url);
        let fail = |detail: String| LedgerError::Postgres {
            location: location.clone(),
            detail,
        };
        let mut config = Config::from_str(url).map_err(|e| fail(format!("bad URL: {e}")))?;
        if config.get_ssl_mode() == postgres::config::SslMode::Require {
            return Err(fail(
                "sslmode=require: this build connects without TLS (use sslmode=disable, or a TLS proxy)"
                    .into(),
            ));
        }
        if config.get_connect_timeout().is_none() {
            config.connect_timeout(CONNECT_TIMEOUT);
        }
        config.application_name("ins-health");
        let (jobs, rx) = mpsc::channel::<Job>();
        let (ready_tx, ready_rx) = mpsc::sync_channel(1);
        let worker = std::thread::Builder::new()
            .name("ledger-postgres".into())
            .spawn(move || match config.connect(NoTls) {
                Ok(mut client) => {
                    let _ = ready_tx.send(Ok(()));
                    // A server restarted or a connection cut: the next call reconnects
                    // (once; if that fails, the call's error says why).
                    let reconnect = |client: &mut Client| {
                        if let Ok(c) = config.connect(NoTls) {
                            *client = c;
                        }
                    };
                    for mut job in rx {
                        if client.is_closed() {
                            reconnect(&mut client);
                        }
                        if !job(&mut client, false) {
                            reconnect(&mut client);
                            job(&mut client, true);
                        }
                    }
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(detail(&e)));
                }
            })
            .map_err(|e| fail(format!("cannot start the connection's thread: {e}")))?;
        let store = Self {
            jobs: Some(jobs),
            worker: Some(worker),
            location: location.clone(),
        };
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(d)) => return Err(fail(d)),
            Err(_) => return Err(fail("the connection's thread ended".into())),
        }
        let found = store.call(move |c| migrate(c, version))?;
        if found > SCHEMA_VERSION {
            return Err(LedgerError::Newer {
                location,
                found,
                supported: SCHEMA_VERSION,
            });
        }
        Ok(store)
    }

    /// Runs `f` on the connection's thread and waits for its result; a call that
    /// failed because the connection was lost runs again on a new connection (every
    /// call is a whole transaction, and a write replaces its flight, so a second run is
    /// harmless).
    fn call<R: Send + 'static>(
        &self,
        mut f: impl FnMut(&mut Client) -> Result<R, postgres::Error> + Send + 'static,
    ) -> Result<R, LedgerError> {
        let lost = || LedgerError::Postgres {
            location: self.location.clone(),
            detail: "the connection's thread ended".into(),
        };
        let (tx, rx) = mpsc::sync_channel(1);
        let job: Job = Box::new(move |c, last| match f(c) {
            Err(e) if !last && (c.is_closed() || connection_lost(&e)) => false,
            r => {
                let _ = tx.send(r);
                true
            }
        });
        self.jobs
            .as_ref()
            .ok_or_else(lost)?
            .send(job)
            .map_err(|_| lost())?;
        rx.recv()
            .map_err(|_| lost())?
            .map_err(|e| LedgerError::Postgres {
                location: self.location.clone(),
                detail: detail(&e),
            })
    }

    pub(super) fn schema_version(&self) -> Result<i64, LedgerError> {
        self.call(version_of)
    }

    pub(super) fn force_schema_version(&mut self, version: i64) -> Result<(), LedgerError> {
        self.call(move |c| {
            let mut tx = c.transaction()?;
            set_version(&mut tx, version)?;
            tx.commit()
        })
    }

    pub(super) fn write_flight(&mut self, f: &FlightRecord) -> Result<(), LedgerError> {
        let rows = Row::of_flight(f);
        let (hw, id) = (f.hardware_id.clone(), f.flight_id.clone());
        let written = now_unix_s();
        self.call(move |c| {
            let mut tx = c.transaction()?;
            tx.execute(
                "SELECT pg_advisory_xact_lock(hashtextextended($1, 0))",
                &[&format!("{hw}\u{1f}{id}")],
            )?;
            tx.execute(
                "DELETE FROM flights WHERE hardware_id = $1 AND flight_id = $2",
                &[&hw, &id],
            )?;
            let insert = tx.prepare(&format!(
                "INSERT INTO flights ({COLUMNS}, written_unix_s)
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14,
                 $15, $16, $17, $18, $19, $20, $21, $22, $23, $24, $25, $26, $27,
                 $28, $29, $30, $31)"
            ))?;
            for r in &rows {
                let g = r.grid;
                let (tau_cells, sigma_cells) = (g[2] as i64, g[5] as i64);
                tx.execute(
                    &insert,
                    &[
                        &r.hardware_id,
                        &r.flight_id,
                        &r.channel,
                        &r.start_ns,
                        &r.end_ns,
                        &r.aid_hours,
                        &g[0],
                        &g[1],
                        &tau_cells,
                        &g[3],
                        &g[4],
                        &sigma_cells,
                        &g[6],
                        &g[7],
                        &g[8],
                        &r.surface,
                        &r.id[0],
                        &r.id[1],
                        &r.id[2],
                        &r.id[3],
                        &r.id[4],
                        &r.id[5],
                        &r.id[6],
                        &r.id[7],
                        &r.id[8],
                        &r.flags,
                        &r.alarms,
                        &r.counters,
                        &r.software_version,
                        &r.params_digest,
                        &written,
                    ],
                )?;
            }
            tx.commit()
        })
    }

    pub(super) fn units(&self) -> Result<Vec<String>, LedgerError> {
        self.call(|c| {
            let rows = c.query(
                "SELECT DISTINCT hardware_id COLLATE \"C\" AS h FROM flights ORDER BY h",
                &[],
            )?;
            rows.iter().map(|r| r.try_get(0)).collect()
        })
    }

    /// The unit's rows in start order (then flight id, channel; bytewise, as SQLite).
    pub(super) fn rows(&self, hardware_id: &str) -> Result<Vec<Row>, LedgerError> {
        let hw = hardware_id.to_owned();
        self.call(move |c| {
            let rows = c.query(
                &format!(
                    "SELECT {COLUMNS} FROM flights WHERE hardware_id = $1
                     ORDER BY start_ns, flight_id COLLATE \"C\", channel COLLATE \"C\""
                ),
                &[&hw],
            )?;
            rows.iter().map(Row::read).collect()
        })
    }

    pub(super) fn location(&self) -> &str {
        &self.location
    }

    pub(super) fn integrity_check(&self) -> Result<String, LedgerError> {
        self.call(|c| {
            let versions: i64 = c
                .query_one("SELECT count(*) FROM schema_version", &[])?
                .try_get(0)?;
            if versions != 1 {
                return Ok(format!("schema_version has {versions} rows, not 1"));
            }
            let rows = c.query(&format!("SELECT {COLUMNS} FROM flights"), &[])?;
            for r in &rows {
                Row::read(r)?;
            }
            Ok("ok".to_owned())
        })
    }
}

impl Drop for PgStore {
    fn drop(&mut self) {
        // The thread ends when its queue closes; it closes the connection.
        self.jobs = None;
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

/// Migrates to `target` under the migration lock; returns the version found (a
/// version above ours is left alone, for the caller to refuse).
fn migrate(c: &mut Client, target: i64) -> Result<i64, postgres::Error> {
    let mut tx = c.transaction()?;
    tx.execute("SELECT pg_advisory_xact_lock($1)", &[&MIGRATION_LOCK])?;
    tx.batch_execute("CREATE TABLE IF NOT EXISTS schema_version (version BIGINT NOT NULL)")?;
    let found = version_in(&mut tx)?;
    if found > SCHEMA_VERSION {
        return Ok(found);
    }
    for m in MIGRATIONS.iter().take(target as usize).skip(found as usize) {
        tx.batch_execute(m)?;
    }
    if target > found {
        set_version(&mut tx, target)?;
    }
    tx.commit()?;
    Ok(found)
}

fn version_of(c: &mut Client) -> Result<i64, postgres::Error> {
    let mut tx = c.transaction()?;
    let v = version_in(&mut tx)?;
    tx.commit()?;
    Ok(v)
}

fn version_in(tx: &mut postgres::Transaction<'_>) -> Result<i64, postgres::Error> {
    let exists: bool = tx
        .query_one("SELECT to_regclass('schema_version') IS NOT NULL", &[])?
        .try_get(0)?;
    if !exists {
        return Ok(0);
    }
    let v: Option<i64> = tx
        .query_one("SELECT MAX(version) FROM schema_version", &[])?
        .try_get(0)?;
    Ok(v.unwrap_or(0))
}

fn set_version(tx: &mut postgres::Transaction<'_>, version: i64) -> Result<(), postgres::Error> {
    tx.execute("DELETE FROM schema_version", &[])?;
    tx.execute(
        "INSERT INTO schema_version (version) VALUES ($1)",
        &[&version],
    )?;
    Ok(())
}

impl Columns for postgres::Row {
    type Error = postgres::Error;
    fn get<T: ColumnValue>(&self, i: usize) -> Result<T, postgres::Error> {
        self.try_get(i)
    }
}

/// Whether `e` says that the connection is gone (closed, or the server ended the
/// session: a restart, `pg_terminate_backend`).
fn connection_lost(e: &postgres::Error) -> bool {
    use postgres::error::SqlState;
    e.is_closed()
        || e.code().is_some_and(|c| {
            [
                SqlState::ADMIN_SHUTDOWN,
                SqlState::CRASH_SHUTDOWN,
                SqlState::CONNECTION_FAILURE,
            ]
            .contains(c)
        })
}

/// The error and its causes in one line (the server's message and detail when it sent
/// one).
fn detail(e: &postgres::Error) -> String {
    if let Some(db) = e.as_db_error() {
        let mut s = format!("{}: {}", db.severity(), db.message());
        if let Some(d) = db.detail() {
            s.push_str(&format!(" ({d})"));
        }
        return s;
    }
    let mut s = e.to_string();
    let mut cause = std::error::Error::source(e);
    while let Some(c) = cause {
        s.push_str(&format!(": {c}"));
        cause = c.source();
    }
    s
}

/// `url` with its password (if any) replaced by `***`, for messages and logs.
pub fn redact(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_owned();
    };
    let (authority, tail) = rest.split_at(rest.find('/').unwrap_or(rest.len()));
    match authority.rsplit_once('@') {
        Some((user, host)) => match user.split_once(':') {
            Some((name, _password)) => format!("{scheme}://{name}:***@{host}{tail}"),
            None => url.to_owned(),
        },
        None => url.to_owned(),
    }
}

/// Creates a fresh, empty database `name` on the server at `admin_url` (dropping one
/// of that name first) and returns its URL: for tests that run every ledger test on
/// PostgreSQL too (`INS_HEALTH_TEST_POSTGRES`).
///
/// # Errors
/// [`LedgerError::Postgres`].
#[doc(hidden)]
pub fn fresh_test_database(admin_url: &str, name: &str) -> Result<String, LedgerError> {
    let fail = |e: postgres::Error| LedgerError::Postgres {
        location: redact(admin_url),
        detail: detail(&e),
    };
    let name: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .take(60)
        .collect();
    let admin = admin_url.to_owned();
    let db = name.clone();
    // On a thread of its own: the client cannot run inside a caller's Tokio runtime.
    std::thread::spawn(move || -> Result<(), postgres::Error> {
        let mut c = Config::from_str(&admin)?.connect(NoTls)?;
        c.batch_execute(&format!("DROP DATABASE IF EXISTS {db} WITH (FORCE)"))?;
        c.batch_execute(&format!("CREATE DATABASE {db}"))?;
        Ok(())
    })
    .join()
    .map_err(|_| LedgerError::Postgres {
        location: redact(admin_url),
        detail: "the set-up thread panicked".into(),
    })?
    .map_err(fail)?;
    let base = admin_url.split('?').next().unwrap_or(admin_url);
    let (server, _db) = base.rsplit_once('/').unwrap_or((base, ""));
    Ok(format!("{server}/{name}"))
}

/// The ledgers a ledger test runs on: the SQLite file `sqlite`, and a fresh PostgreSQL
/// database `name` when `INS_HEALTH_TEST_POSTGRES` names a server (an admin URL, e.g.
/// from `tests/postgres/start.sh`). Under `CI` the server is required, so that CI
/// cannot pass with the PostgreSQL half of the tests silently skipped.
///
/// # Errors
/// The server's error, or "required" under `CI` without the variable.
#[doc(hidden)]
pub fn test_ledgers(sqlite: &std::path::Path, name: &str) -> Result<Vec<String>, String> {
    let mut out = vec![sqlite.display().to_string()];
    match std::env::var("INS_HEALTH_TEST_POSTGRES") {
        Ok(admin) if !admin.is_empty() => {
            out.push(fresh_test_database(&admin, name).map_err(|e| e.to_string())?);
        }
        _ if std::env::var_os("CI").is_some() => {
            return Err(format!(
                "{name}: CI runs every ledger test on PostgreSQL too, and INS_HEALTH_TEST_POSTGRES \
                 names no server (start one with tests/postgres/start.sh)"
            ));
        }
        _ => eprintln!("{name}: SQLite only (INS_HEALTH_TEST_POSTGRES unset)"),
    }
    Ok(out)
}
