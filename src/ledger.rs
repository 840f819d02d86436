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
//! records in, identifications and statistics out); [`sqlite`] is the storage adapter
//! (an embedded SQLite file; `docs/ledger.md` has its schema and migrations).

pub mod combine;
pub mod sqlite;

pub use combine::{Combined, Trend, TrendTest, combine, trend, trend_threshold};
pub use sqlite::{Ledger, LedgerError};

use crate::estimation::bank::log_grid;
use crate::estimation::estimator::{Estimator, Event, Update};
use crate::estimation::model::GyroModel;
use crate::estimation::params::EstimatorParams;
use crate::estimation::surface::{Grid, Identification};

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
    pub fn identify(&self, surface: &[f64]) -> Option<Identification> {
        if surface.len() != self.cells() || self.tau_cells < 3 || self.sigma_cells < 3 {
            return None;
        }
        let (taus, sigmas) = (self.taus(), self.sigmas());
        let grid = Grid {
            taus: &taus,
            sigmas: &sigmas,
            nominal: GyroModel {
                tau: self.nominal_tau,
                sigma: self.nominal_sigma,
            },
            interval_chi2: self.interval_chi2,
        };
        let ns = self.sigma_cells;
        Some(grid.identify(|i, j| surface[i * ns + j]))
    }

    /// The largest value of a surface on this grid, refined between cells (the
    /// profile maxima interpolated as the edge test does: the ridge of equal `q` runs
    /// across the cells, and the maximum over cells alone would lose up to a cell's
    /// worth of likelihood on a sharp surface).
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
/// prior), loaded into the estimator as its prior. Returns the combinations (`None`
/// for a channel without compatible flights).
pub fn load_prior(
    flights: &[FlightRecord],
    est: &mut Estimator,
    exclude: Option<&str>,
    half_life_h: f64,
) -> [Option<Combined>; 2] {
    let grid = GridDef::from_params(est.params());
    let others: Vec<FlightRecord> = flights
        .iter()
        .filter(|f| Some(f.flight_id.as_str()) != exclude)
        .cloned()
        .collect();
    std::array::from_fn(|k| {
        let c = combine(&others, CHANNELS[k], &grid, half_life_h)?;
        est.set_prior(k, &c.surface).ok()?;
        Some(c)
    })
}

#[cfg(test)]
mod tests;
