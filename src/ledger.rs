//! The unit ledger: a unit's evidence about its gyro-drift model accumulated over its
//! flights, per `hardware_id` and channel.
//!
//! Within one flight the data identify `q = 2 sigma^2 / tau` within an hour but `tau`
//! and `sigma` apart only over tens of hours. Flights of one unit are independent given
//! its drift parameters, so the joint log-likelihood over the identification grid is
//! the sum of the flights' cumulative log-likelihood surfaces (one number per cell of
//! the bank). The ledger keeps each flight's surface, not only its peak, and from them:
//!
//! - [`combine()`]: the unit's combined identification, `tau`, `sigma`, `q` with their
//!   95 % intervals from the sum of its compatible surfaces (same grid box and cells; a
//!   flight on another grid is skipped with a note, not resampled: a surface is only
//!   known at its cells, and resampling a sharp ridge between cells would invent
//!   evidence), optionally with a half-life in flight hours (older flights count
//!   `0.5^(h / half_life)`, `h` the flight hours flown since);
//! - [`trend()`]: whether the drift model changed between flights, a likelihood-ratio
//!   test of each flight against the flights before it.
//!
//! Two parts: this file and [`combine`](mod@self::combine) are the pure core (no I/O: plain
//! records in, identifications and statistics out); [`store`] is the storage adapter,
//! an embedded SQLite file ([`sqlite`]) or a PostgreSQL server for a fleet
//! ([`postgres`]); `docs/ledger.md` has the schema and its migrations.

pub mod combine;
pub mod postgres;
pub mod schema;
pub mod sqlite;
pub mod store;

pub use combine::{Combined, History, Trend, TrendTest, UnitNow, combine, trend, trend_threshold};
pub use schema::{LedgerError, SCHEMA_VERSION};
pub use store::{Ledger, is_postgres_url};

use crate::estimation::bank::log_grid;
use crate::estimation::estimator::{Estimator, Event, Update};
use crate::estimation::params::EstimatorParams;
use crate::estimation::surface::Identification;

/// The two channels, as the ledger names them.
pub const CHANNELS: [&str; 2] = ["east", "north"];

/// Relative tolerance under which two grid boxes are the same.
const GRID_TOLERANCE: f64 = 1e-9;

/// The identification grid a surface is defined on (SI): the box, the cells, the
/// nominal model.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GridDef {
    /// Lower edge of tau, s.
    pub tau_min: f64,
    /// Upper edge of tau, s.
    pub tau_max: f64,
    /// Log-spaced tau cells.
    pub tau_cells: usize,
    /// Lower edge of sigma, rad/s.
    pub sigma_min: f64,
    /// Upper edge of sigma, rad/s.
    pub sigma_max: f64,
    /// Log-spaced sigma cells.
    pub sigma_cells: usize,
    /// Nominal tau, s.
    pub nominal_tau: f64,
    /// Nominal sigma, rad/s.
    pub nominal_sigma: f64,
    /// Interval threshold on `2 (max L - L)` (5.99: 95 %).
    pub interval_chi2: f64,
}

impl GridDef {
    /// The grid of the estimator's parameters.
    pub fn from_params(p: &EstimatorParams) -> Self {
        Self {
            tau_min: p.tau_w_min,
            tau_max: p.tau_w_max,
            tau_cells: p.tau_w_cells,
            sigma_min: p.sigma_w_min,
            sigma_max: p.sigma_w_max,
            sigma_cells: p.sigma_w_cells,
            nominal_tau: p.tau_w_nominal,
            nominal_sigma: p.sigma_w_nominal,
            interval_chi2: p.interval_chi2,
        }
    }

    /// Cells of a surface on this grid.
    pub fn cells(&self) -> usize {
        self.tau_cells * self.sigma_cells
    }

    /// The correlation times of the cells, s.
    pub fn taus(&self) -> Vec<f64> {
        log_grid(self.tau_min, self.tau_max, self.tau_cells)
    }

    /// The drift SDs of the cells, rad/s.
    pub fn sigmas(&self) -> Vec<f64> {
        log_grid(self.sigma_min, self.sigma_max, self.sigma_cells)
    }

    /// Whether surfaces on `other` can be added to surfaces on this grid: the same box
    /// and cells (the nominal model and interval threshold do not change the cells).
    pub fn compatible(&self, other: &GridDef) -> bool {
        let close = |a: f64, b: f64| (a - b).abs() <= GRID_TOLERANCE * a.abs().max(b.abs());
        self.tau_cells == other.tau_cells
            && self.sigma_cells == other.sigma_cells
            && close(self.tau_min, other.tau_min)
            && close(self.tau_max, other.tau_max)
            && close(self.sigma_min, other.sigma_min)
            && close(self.sigma_max, other.sigma_max)
    }

    /// M6 on a surface over this grid (row-major over (tau, sigma)); `None` when the
    /// surface does not have the grid's length or a grid axis has fewer than 3 cells.
    ///
    /// A sum of many flights is sharp across the ridge of equal `q` (tens of
    /// log-likelihood units per cell) and flat along it, so the best *cell* is the one
    /// nearest the ridge line, not the peak: the peak and the interval are taken from
    /// the profiles instead. Each tau row's maximum over sigma and where it lies are
    /// interpolated (parabola through the row's best cell and its neighbours), the tau
    /// profile's peak likewise; sigma is the ridge's sigma at that tau (interpolated
    /// between rows).
    ///
    /// The intervals on tau and sigma are where their profiles cross
    /// `max L - interval_chi2 / 2` (the joint region's shadow on each axis), found
    /// between cells (`profile_crossings`): continuous, so that they narrow as
    /// `1/sqrt(hours)` past a cell's width, where the cells' padded box stops. The
    /// interval on `q` stays the cells' (the ridge runs across both axes).
    pub fn identify(&self, surface: &[f64]) -> Option<Identification> {
        if surface.len() != self.cells() || self.tau_cells < 3 || self.sigma_cells < 3 {
            return None;
        }
        let (taus, sigmas) = (self.taus(), self.sigmas());
        let (lt, ls): (Vec<f64>, Vec<f64>) = (
            taus.iter().map(|t| t.ln()).collect(),
            sigmas.iter().map(|s| s.ln()).collect(),
        );
        let (nt, ns) = (self.tau_cells, self.sigma_cells);
        let l = |i: usize, j: usize| surface[i * ns + j];
        // Per tau row: the interpolated maximum over sigma and its ln sigma.
        let rows: Vec<(f64, f64)> = (0..nt).map(|i| peak_1d(&ls, |j| l(i, j))).collect();
        let (peak, ln_tau) = peak_1d(&lt, |i| rows[i].0);
        if !peak.is_finite() {
            return None;
        }
        let ln_sigma = interp(&lt, &rows.iter().map(|r| r.1).collect::<Vec<_>>(), ln_tau);
        let tau = ln_tau.exp();
        let sigma = ln_sigma.exp();
        // q's interval, the edge flags: the cells'.
        let grid = crate::estimation::surface::Grid {
            taus: &taus,
            sigmas: &sigmas,
            nominal: crate::estimation::model::GyroModel {
                tau: self.nominal_tau,
                sigma: self.nominal_sigma,
            },
            interval_chi2: self.interval_chi2,
        };
        let cells = grid.identify(l);
        // The sigma profile: each sigma column's maximum over tau, interpolated.
        let columns: Vec<f64> = (0..ns).map(|j| peak_1d(&lt, |i| l(i, j)).0).collect();
        let tau_profile: Vec<f64> = rows.iter().map(|r| r.0).collect();
        let drop = 0.5 * self.interval_chi2;
        let (tau_lo, tau_hi) = profile_crossings(&lt, &tau_profile, (peak, ln_tau), drop);
        let sigma_peak = peak_1d(&ls, |j| columns[j]);
        let (sigma_lo, sigma_hi) = profile_crossings(&ls, &columns, sigma_peak, drop);
        let q = 2.0 * sigma * sigma / tau;
        Some(Identification {
            tau,
            tau_lo: tau_lo.exp().min(tau),
            tau_hi: tau_hi.exp().max(tau),
            sigma,
            sigma_lo: sigma_lo.exp().min(sigma),
            sigma_hi: sigma_hi.exp().max(sigma),
            q,
            q_lo: cells.q_lo.min(q),
            q_hi: cells.q_hi.max(q),
            d_tau: tau - self.nominal_tau,
            d_sigma: sigma - self.nominal_sigma,
            at_edge: cells.at_edge,
            region_at_edge: cells.region_at_edge,
        })
    }

    /// The largest value of a surface on this grid, refined between cells (the
    /// profile maxima interpolated: the ridge of equal `q` runs across the cells, and
    /// the maximum over cells alone would lose up to a cell's worth of likelihood on a
    /// sharp surface).
    pub fn peak_value(&self, surface: &[f64]) -> f64 {
        if surface.len() != self.cells() || surface.is_empty() {
            return f64::NAN;
        }
        let ns = self.sigma_cells;
        crate::estimation::surface::interpolated_peak(
            |i, j| surface[i * ns + j],
            self.tau_cells,
            ns,
        )
    }
}

/// The interpolated maximum of `f` over the points `x` (parabola through the best
/// point and its neighbours, the peak kept within half a step) and where it lies.
fn peak_1d(x: &[f64], f: impl Fn(usize) -> f64) -> (f64, f64) {
    let n = x.len();
    let (mut k, mut best) = (0, f64::NEG_INFINITY);
    for i in 0..n {
        let v = f(i);
        if v > best {
            (k, best) = (i, v);
        }
    }
    if k == 0 || k + 1 >= n || !best.is_finite() {
        return (best, x[k]);
    }
    let (a, c) = (f(k - 1), f(k + 1));
    let curv = a - 2.0 * best + c;
    if curv.is_nan() || curv >= 0.0 {
        return (best, x[k]);
    }
    let u = (0.5 * (a - c) / curv).clamp(-0.5, 0.5);
    let h = if u < 0.0 {
        x[k] - x[k - 1]
    } else {
        x[k + 1] - x[k]
    };
    (best + 0.5 * (c - a) * u + 0.5 * curv * u * u, x[k] + u * h)
}

/// The interval around the peak of the profile `p` over the increasing `x` where
/// `p >= top - drop` (`(top, at)`: the profile's interpolated maximum and where it
/// lies): each end between the last point above (or the peak) and the first below,
/// going out from the peak, where `sqrt(top - p)` reaches `sqrt(drop)` on the straight
/// line between them (exact for a parabolic profile, whose `sqrt(top - p)` is linear in
/// `x` on each side of its peak); the grid's end when the profile stays above to it.
fn profile_crossings(x: &[f64], p: &[f64], (top, at): (f64, f64), drop: f64) -> (f64, f64) {
    let level = top - drop;
    let target = drop.max(0.0).sqrt();
    let depth = |v: f64| (top - v).max(0.0).sqrt();
    let end = |points: &mut dyn Iterator<Item = usize>, grid_end: f64| {
        let (mut x0, mut d0) = (at, 0.0);
        for i in points {
            // A NaN cell is no evidence either way: outside.
            if p[i] >= level {
                (x0, d0) = (x[i], depth(p[i]));
                continue;
            }
            let d1 = if p[i].is_finite() {
                depth(p[i])
            } else {
                f64::INFINITY
            };
            if !d1.is_finite() || d1 <= d0 {
                return x[i];
            }
            return x0 + ((target - d0) / (d1 - d0)).clamp(0.0, 1.0) * (x[i] - x0);
        }
        grid_end
    };
    let n = x.len();
    let lo = end(&mut (0..n).rev().filter(|&i| x[i] < at), x[0]);
    let hi = end(&mut (0..n).filter(|&i| x[i] > at), x[n - 1]);
    (lo, hi)
}

/// `y(x0)` by linear interpolation over the increasing `x` (held at the ends).
fn interp(x: &[f64], y: &[f64], x0: f64) -> f64 {
    let n = x.len();
    if x0 <= x[0] {
        return y[0];
    }
    if x0 >= x[n - 1] {
        return y[n - 1];
    }
    let k = x.partition_point(|&v| v <= x0).clamp(1, n - 1);
    let w = (x0 - x[k - 1]) / (x[k] - x[k - 1]);
    y[k - 1] + w * (y[k] - y[k - 1])
}

/// One channel of one flight.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ChannelRecord {
    /// `east` or `north`.
    pub channel: String,
    /// The flight's cumulative log-likelihood per cell, row-major over (tau, sigma).
    pub surface: Vec<f64>,
    /// The flight's own identification (from its surface alone).
    pub identification: Identification,
    /// The flight's flags at its end (JSON object, as the estimator reports them).
    pub flags: serde_json::Value,
    /// Threshold crossings of each test in the flight (JSON object).
    pub alarms: serde_json::Value,
}

/// One flight of one unit: what the ledger stores, one row per channel.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FlightRecord {
    /// The unit.
    pub hardware_id: String,
    /// The flight: the bag's digest, or `stamp:<first stamp ns>`.
    pub flight_id: String,
    /// First message stamp, ns.
    pub start_ns: i64,
    /// Last message stamp, ns.
    pub end_ns: i64,
    /// Hours of aid data the surfaces hold, h.
    pub aid_hours: f64,
    /// The grid of the surfaces.
    pub grid: GridDef,
    /// Per channel.
    pub channels: Vec<ChannelRecord>,
    /// Input counters of the flight (JSON object).
    pub counters: serde_json::Value,
    /// `ins-health` version that wrote it.
    pub software_version: String,
    /// SHA-256 (hex) of the estimator parameters, as JSON.
    pub params_digest: String,
}

impl FlightRecord {
    /// The channel named `name`.
    pub fn channel(&self, name: &str) -> Option<&ChannelRecord> {
        self.channels.iter().find(|c| c.channel == name)
    }
}

/// SHA-256 (hex) of the estimator parameters, as JSON: flights identified with other
/// settings are told apart.
pub fn params_digest(p: &EstimatorParams) -> String {
    use sha2::{Digest, Sha256};
    let json = serde_json::to_string(p).unwrap_or_default();
    Sha256::digest(json.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The flight id of a flight known only by its first stamp.
pub fn stamp_flight_id(first_stamp_ns: i64) -> String {
    format!("stamp:{first_stamp_ns}")
}

/// What a flight record needs from the estimator's events besides its last update:
/// the stamps, and the aid hours the surfaces hold (since the last reset: a reset
/// restarts the surfaces).
#[derive(Debug, Clone, Copy, Default)]
pub struct FlightTracker {
    first_ns: Option<i64>,
    last_ns: Option<i64>,
    /// First update since the last reset, ns.
    surface_start_ns: Option<i64>,
    last_update_ns: Option<i64>,
}

impl FlightTracker {
    /// A tracker of a flight not begun.
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes one event of the estimator.
    pub fn observe(&mut self, event: &Event) {
        let stamp = match event {
            Event::Update(u) => {
                self.surface_start_ns.get_or_insert(u.stamp_ns);
                self.last_update_ns = Some(u.stamp_ns);
                u.stamp_ns
            }
            Event::Reset { stamp_ns, .. } => {
                self.surface_start_ns = None;
                *stamp_ns
            }
            Event::Rejected { stamp_ns, .. } | Event::LevelChanged { stamp_ns, .. } => *stamp_ns,
        };
        self.first_ns.get_or_insert(stamp);
        self.last_ns = Some(self.last_ns.map_or(stamp, |l| l.max(stamp)));
    }

    /// The first stamp seen, ns.
    pub fn first_ns(&self) -> Option<i64> {
        self.first_ns
    }

    /// Hours of aid data in the estimator's surfaces, h.
    pub fn aid_hours(&self) -> f64 {
        match (self.surface_start_ns, self.last_update_ns) {
            (Some(a), Some(b)) => b.saturating_sub(a) as f64 / 3.6e12,
            _ => 0.0,
        }
    }

    /// The flight's record from the estimator and its last update; `None` before any
    /// event. `flight_id` `None`: the first stamp ([`stamp_flight_id`]).
    pub fn record(
        &self,
        est: &Estimator,
        last: &Update,
        hardware_id: &str,
        flight_id: Option<&str>,
    ) -> Option<FlightRecord> {
        let first = self.first_ns?;
        let grid = GridDef::from_params(est.params());
        let channels = CHANNELS
            .iter()
            .enumerate()
            .map(|(k, name)| {
                let surface = est.surface(k);
                let o = &last.channels[k];
                ChannelRecord {
                    channel: (*name).to_owned(),
                    identification: grid.identify(&surface).unwrap_or(o.identification),
                    surface,
                    flags: serde_json::to_value(o.flags).unwrap_or_default(),
                    alarms: serde_json::to_value(o.alarms).unwrap_or_default(),
                }
            })
            .collect();
        Some(FlightRecord {
            hardware_id: hardware_id.to_owned(),
            flight_id: flight_id.map_or_else(|| stamp_flight_id(first), str::to_owned),
            start_ns: first,
            end_ns: self.last_ns.unwrap_or(first),
            aid_hours: self.aid_hours(),
            grid,
            channels,
            counters: serde_json::to_value(last.counters).unwrap_or_default(),
            software_version: env!("CARGO_PKG_VERSION").to_owned(),
            params_digest: params_digest(est.params()),
        })
    }
}

/// The unit's combined surfaces from the ledger, per channel, on the estimator's
/// grid, the flight `exclude` left out (a flight replayed again must not be its own
/// prior), loaded into the estimator as its prior. Returns the unit's history per
/// channel (its [`History::combined`] `None` for a channel without compatible
/// flights: no prior then), for [`History::with_flight`].
pub fn load_prior(
    flights: &[FlightRecord],
    est: &mut Estimator,
    exclude: Option<&str>,
    half_life_h: f64,
) -> [History; 2] {
    let grid = GridDef::from_params(est.params());
    let others: Vec<FlightRecord> = flights
        .iter()
        .filter(|f| Some(f.flight_id.as_str()) != exclude)
        .cloned()
        .collect();
    std::array::from_fn(|k| {
        let h = History::of(&others, CHANNELS[k], &grid, half_life_h);
        if let Some(c) = h.combined() {
            // On the estimator's own grid by construction: the length always fits.
            let _ = est.set_prior(k, &c.surface);
        }
        h
    })
}

#[cfg(test)]
mod tests;
