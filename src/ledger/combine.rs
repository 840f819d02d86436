//! The pure core of the ledger: the unit's combined identification and the trend test
//! between flights, from the flights' surfaces.
//!
//! # Combined identification
//! Flights are independent given the unit's drift parameters, so the joint
//! log-likelihood is the sum of the flights' surfaces; M6 on the sum gives `tau`,
//! `sigma`, `q` and their 95 % intervals, which narrow as `1/sqrt(hours)`. With a
//! half-life `T` (flight hours) a flight followed by `h` hours of later flights counts
//! `0.5^(h / T)`: a tempered likelihood, for a unit that ages.
//!
//! # Trend
//! Each flight `k` against the unit's history (the compatible flights before it):
//! `LR = 2 [max L_k + max L_hist - max (L_k + L_hist)]`, which is chi-square(2)
//! (two parameters, tau and sigma) when the flight has the history's drift model. The
//! threshold is the chi-square(2) quantile at a false-alarm probability per test of
//! `false_alarms_per_hour x` the flight's aid hours (the same budget as the in-flight
//! tests, spent once per flight and channel): `-2 ln(alpha)`, 10.2 for a 6 h flight at
//! the default 0.001/h. The first flight above it is where the model changed. Maxima
//! are interpolated between cells ([`GridDef::peak_value`]), so that the sharper sum
//! does not lose more to the grid than the parts do.

use super::{FlightRecord, GridDef};
use crate::estimation::surface::Identification;

/// A flight left out of a combination.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Skipped {
    /// The flight.
    pub flight_id: String,
    /// Why.
    pub reason: String,
}

/// The unit's combined identification on one channel.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Combined {
    /// M6 on the (weighted) sum of the surfaces.
    pub identification: Identification,
    /// The summed surface (maximum 0), on `grid`: the prior of the next flight.
    pub surface: Vec<f64>,
    /// The grid.
    pub grid: GridDef,
    /// Aid hours summed (unweighted), h.
    pub hours: f64,
    /// Flights summed.
    pub flights: usize,
    /// Flights left out, with the reason (another grid, no such channel).
    pub skipped: Vec<Skipped>,
}

/// The sum of `channel`'s surfaces of the `flights` (in flight order) that are on a grid
/// compatible with `grid`, each weighted by the half-life (`half_life_h` flight hours;
/// 0 = every flight counts fully). `None` when no flight contributes.
pub fn combine(
    flights: &[FlightRecord],
    channel: &str,
    grid: &GridDef,
    half_life_h: f64,
) -> Option<Combined> {
    let mut sum = vec![0.0; grid.cells()];
    let mut skipped = Vec::new();
    let (mut hours, mut count) = (0.0, 0);
    // Hours flown after each flight, for the half-life.
    let mut after = 0.0;
    for f in flights.iter().rev() {
        let Some(ch) = f.channel(channel) else {
            skipped.push(Skipped {
                flight_id: f.flight_id.clone(),
                reason: format!("no {channel} channel"),
            });
            continue;
        };
        if !f.grid.compatible(grid) || ch.surface.len() != grid.cells() {
            skipped.push(Skipped {
                flight_id: f.flight_id.clone(),
                reason: "another identification grid (box or cells); not resampled".into(),
            });
            continue;
        }
        let w = if half_life_h > 0.0 {
            0.5_f64.powf(after / half_life_h)
        } else {
            1.0
        };
        add_normalised(&mut sum, &ch.surface, w);
        hours += f.aid_hours;
        after += f.aid_hours.max(0.0);
        count += 1;
    }
    skipped.reverse();
    if count == 0 {
        return None;
    }
    normalise(&mut sum);
    let identification = grid.identify(&sum)?;
    Some(Combined {
        identification,
        surface: sum,
        grid: *grid,
        hours,
        flights: count,
        skipped,
    })
}

/// `sum += w (s - max s)`; non-finite cells add nothing.
fn add_normalised(sum: &mut [f64], s: &[f64], w: f64) {
    let max = s
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return;
    }
    for (a, &v) in sum.iter_mut().zip(s) {
        if v.is_finite() {
            *a += w * (v - max);
        }
    }
}

fn normalise(s: &mut [f64]) {
    let max = s.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max.is_finite() {
        s.iter_mut().for_each(|v| *v -= max);
    }
}

/// The threshold of the trend test for a flight of `hours` aid hours at
/// `false_alarms_per_hour`: the chi-square(2) quantile `-2 ln(alpha)` at
/// `alpha = false_alarms_per_hour x hours` (at most 0.5, at least 1e-300).
pub fn trend_threshold(false_alarms_per_hour: f64, hours: f64) -> f64 {
    let alpha = (false_alarms_per_hour * hours).clamp(1e-300, 0.5);
    -2.0 * alpha.ln()
}

/// `2 [max L_own + max L_hist - max L_both]` (`both` = `own + hist`), at least 0.
fn trend_statistic(grid: &GridDef, own: &[f64], hist: &[f64], both: &[f64]) -> f64 {
    2.0 * (grid.peak_value(own) + grid.peak_value(hist) - grid.peak_value(both)).max(0.0)
}

/// The trend test of one flight against the flights before it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TrendTest {
    /// The flight.
    pub flight_id: String,
    /// `2 [max L_k + max L_hist - max (L_k + L_hist)]`.
    pub statistic: f64,
    /// Its threshold.
    pub threshold: f64,
}

/// The trend of one channel over the flights.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Trend {
    /// The first flight whose drift model differs from the flights before it.
    pub changed_at: Option<String>,
    /// Every flight tested (the first has no history), in order.
    pub tests: Vec<TrendTest>,
}

/// The trend test of `channel` over `flights` (in flight order; flights on a grid
/// other than the first flight's are left out) at the false-alarm budget.
pub fn trend(flights: &[FlightRecord], channel: &str, false_alarms_per_hour: f64) -> Trend {
    let mut out = Trend::default();
    let Some(grid) = flights.first().map(|f| f.grid) else {
        return out;
    };
    let mut history: Option<Vec<f64>> = None;
    let mut both = vec![0.0; grid.cells()];
    for f in flights {
        let Some(ch) = f.channel(channel) else {
            continue;
        };
        if !f.grid.compatible(&grid) || ch.surface.len() != grid.cells() {
            continue;
        }
        let mut own = vec![0.0; grid.cells()];
        add_normalised(&mut own, &ch.surface, 1.0);
        if let Some(h) = &history {
            for ((b, &x), &y) in both.iter_mut().zip(&own).zip(h) {
                *b = x + y;
            }
            let statistic = trend_statistic(&grid, &own, h, &both);
            let threshold = trend_threshold(false_alarms_per_hour, f.aid_hours);
            if statistic > threshold && out.changed_at.is_none() {
                out.changed_at = Some(f.flight_id.clone());
            }
            out.tests.push(TrendTest {
                flight_id: f.flight_id.clone(),
                statistic,
                threshold,
            });
        }
        match &mut history {
            Some(h) => h.iter_mut().zip(&own).for_each(|(a, b)| *a += b),
            None => history = Some(own),
        }
    }
    out
}

/// A unit's other flights on one channel, kept so that the flight in progress can be
/// combined with them at any moment (the node's and replay's live unit values): the
/// half-life-weighted combination it starts from, and the plain sum the trend test
/// compares the flight against. Built once when the ledger is read; each
/// [`History::with_flight`] is then two additions over the cells and M6. A unit with
/// no other flight has an empty history: the unit is then this flight alone.
#[derive(Debug, Clone, PartialEq)]
pub struct History {
    /// The other flights combined with the half-life (weighed as if no flight followed
    /// them: [`History::with_flight`] ages them by the flight in progress); `None`
    /// when none is on the grid.
    combined: Option<Combined>,
    grid: GridDef,
    /// The other flights' surfaces, each normalised to maximum 0, summed unweighted
    /// (zeros without any).
    plain: Vec<f64>,
    half_life_h: f64,
}

/// The unit now: its other flights and the flight in progress, on one channel.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct UnitNow {
    /// M6 on the combination of the other flights and this one (what `ledger show`
    /// gives once this flight is written).
    pub identification: Identification,
    /// The other flights in it.
    pub flights: usize,
    /// Aid hours in it, this flight's included, h.
    pub hours: f64,
    /// The trend test of this flight against the other flights:
    /// `2 [max L_flight + max L_others - max (L_flight + L_others)]` (0 without any).
    pub trend_statistic: f64,
    /// Its threshold at this flight's aid hours so far ([`trend_threshold`]).
    pub trend_threshold: f64,
}

impl UnitNow {
    /// The flight's drift model differs from the unit's other flights.
    pub fn drift_model_changed(&self) -> bool {
        self.trend_statistic > self.trend_threshold
    }
}

impl History {
    /// `channel` of `flights` (the unit's flights other than the one in progress) on
    /// `grid`, with a half-life of `half_life_h` flight hours (0: every flight counts
    /// fully).
    pub fn of(flights: &[FlightRecord], channel: &str, grid: &GridDef, half_life_h: f64) -> Self {
        let combined = combine(flights, channel, grid, half_life_h);
        let plain = match &combined {
            Some(c) if half_life_h <= 0.0 => Some(c.surface.clone()),
            Some(_) => combine(flights, channel, grid, 0.0).map(|c| c.surface),
            None => None,
        }
        .unwrap_or_else(|| vec![0.0; grid.cells()]);
        History {
            combined,
            grid: *grid,
            plain,
            half_life_h,
        }
    }

    /// The other flights' combination (`None`: no flight on the grid).
    pub fn combined(&self) -> Option<&Combined> {
        self.combined.as_ref()
    }

    /// The unit with the flight in progress: its surface `own` on the history's grid
    /// after `own_hours` aid hours, the trend test at `false_alarms_per_hour`. The
    /// other flights age by `own_hours` of the half-life, as [`combine`] weighs them
    /// once this flight is in the ledger, so the values equal `ledger show`'s then (up
    /// to rounding). `None` when `own` is not on the grid or has no finite cell.
    pub fn with_flight(
        &self,
        own: &[f64],
        own_hours: f64,
        false_alarms_per_hour: f64,
    ) -> Option<UnitNow> {
        let grid = &self.grid;
        if own.len() != grid.cells() || !own.iter().any(|v| v.is_finite()) {
            return None;
        }
        let own_hours = own_hours.max(0.0);
        let mut mine = vec![0.0; grid.cells()];
        add_normalised(&mut mine, own, 1.0);
        let mut sum = match &self.combined {
            Some(c) => {
                let age = if self.half_life_h > 0.0 {
                    0.5_f64.powf(own_hours / self.half_life_h)
                } else {
                    1.0
                };
                c.surface
                    .iter()
                    .zip(&mine)
                    .map(|(h, m)| age * h + m)
                    .collect()
            }
            None => mine.clone(),
        };
        normalise(&mut sum);
        let identification = grid.identify(&sum)?;
        let trend_statistic = if self.combined.is_some() {
            let both: Vec<f64> = mine.iter().zip(&self.plain).map(|(a, b)| a + b).collect();
            trend_statistic(grid, &mine, &self.plain, &both)
        } else {
            0.0
        };
        Some(UnitNow {
            identification,
            flights: self.combined.as_ref().map_or(0, |c| c.flights),
            hours: self.combined.as_ref().map_or(0.0, |c| c.hours) + own_hours,
            trend_statistic,
            trend_threshold: trend_threshold(false_alarms_per_hour, own_hours),
        })
    }
}
