//! The filters behind the two channels: the paper's banks (one Schuler loop per
//! channel) or the coupled bank (one 13-state model of both), behind one interface so
//! that the estimator, the health monitors and the outputs do not care which.

use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

use super::align::Paired;
use super::banks::Banks;
use super::types::CoupledOutput;
use crate::estimation::bank::BankConfig;
use crate::estimation::coupled::bank::channel_view;
use crate::estimation::coupled::model::{DT, N, Terms};
use crate::estimation::coupled::updates::{self, AidSample, CoupledFilter, Fate};
use crate::estimation::coupled::{CoupledConfig, CoupledModel, InitialSigmas, NavSample};
use crate::estimation::kalman::Innovation;
use crate::estimation::model::GyroModel;
use crate::estimation::params::{ErrorModel, EstimatorParams};
use crate::estimation::surface::{EdgeTest, GridConfig, Identification};

/// A latitude error of the INS position at the start, rad (about 60 m).
const INITIAL_LATITUDE_SIGMA: f64 = 1e-5;

/// What the filters are built from.
#[derive(Debug, Clone)]
pub(super) enum FilterConfig {
    Paper(BankConfig),
    Coupled(Box<CoupledSetup>),
}

/// The coupled filter's configuration and what it needs beside the bank.
#[derive(Debug, Clone)]
pub(super) struct CoupledSetup {
    bank: CoupledConfig,
    /// Site latitude (rad), if given, and height (m).
    site: (Option<f64>, f64),
    /// Update period, s.
    period: f64,
    gate: f64,
}

impl FilterConfig {
    pub(super) fn from_params(p: &EstimatorParams) -> Self {
        match p.error_model {
            ErrorModel::Paper => FilterConfig::Paper(BankConfig::from_params(p)),
            ErrorModel::Coupled => FilterConfig::Coupled(Box::new(CoupledSetup {
                bank: CoupledConfig {
                    model: CoupledModel {
                        accel_sigma: p.accel_sigma,
                        accel_tau: p.accel_tau,
                        velocity_random_walk: p.velocity_random_walk,
                        angle_random_walk: p.angle_random_walk,
                        latency_random_walk: 0.0,
                        terms: Terms::default(),
                    },
                    grid: GridConfig::from_params(p),
                    initial: InitialSigmas {
                        velocity: p.initial_velocity_sigma,
                        tilt: p.initial_tilt_sigma,
                        azimuth: p.initial_azimuth_sigma,
                        latitude: INITIAL_LATITUDE_SIGMA,
                        latency: p.aid_latency_sigma,
                        gyro_bias: p.gyro_bias_sigma,
                    },
                },
                site: (p.site_latitude, p.site_height),
                period: p.coupled_update_period,
                gate: p.innovation_gate,
            })),
        }
    }
}

/// One update of the filters: the observation it took, per channel the selected
/// cell's innovation and whether the channel updated, and the aid samples in it.
#[derive(Debug, Clone)]
pub(super) struct FilterUpdate {
    /// Stamp of the update (its last aid sample), ns.
    pub(super) stamp_ns: i64,
    pub(super) z: [f64; 2],
    pub(super) r: [f64; 2],
    pub(super) steps: [(Innovation, bool); 2],
    /// Stamps of the aid samples the observation is made of.
    pub(super) samples: Vec<i64>,
}

/// What one aid sample did in the filters: an update it ended before it was taken
/// (older samples), its own fate, and the update it completed.
#[derive(Debug, Clone)]
pub(super) struct Stepped {
    pub(super) before: Option<FilterUpdate>,
    pub(super) fate: Fate,
    pub(super) after: Option<FilterUpdate>,
}

/// One channel's estimate in the paper's coordinates `[dV, delta, da, dw]` (SI), and
/// the nominal model.
#[derive(Debug, Clone, Copy)]
pub(super) struct ChannelView {
    pub(super) x: Vector4<f64>,
    pub(super) p: Matrix4<f64>,
    pub(super) nominal: GyroModel,
}

/// The coupled filter and what the outputs say of its inputs.
#[derive(Debug, Clone)]
pub(super) struct Coupled {
    filter: CoupledFilter,
    position_from_ins: bool,
    latency_compensated: f64,
    /// Aid samples taken into the open period, not yet in an update (counted when it
    /// closes, or as dropped when the filters restart).
    held: usize,
}

#[derive(Debug, Clone)]
pub(super) enum Filters {
    Paper(Banks),
    Coupled(Box<Coupled>),
}

/// `body` on channel `k`'s grid bank ([`crate::estimation::grid_bank::GridBank`]) and
/// its column there, whichever the model: the paper's bank of that channel (or the
/// shared one), the coupled bank's only column. The banks differ in their cells' type,
/// so this is a match, written once.
macro_rules! on_bank {
    ($filters:expr, $k:expr, |$bank:ident, $c:ident| $body:expr) => {
        match $filters {
            Filters::Paper(banks) => {
                let ($bank, $c) = banks.get($k);
                $body
            }
            Filters::Coupled(coupled) => {
                let ($bank, $c) = (coupled.filter.bank(), 0);
                $body
            }
        }
    };
}

impl Filters {
    pub(super) fn new(cfg: &FilterConfig, latency_compensated: f64) -> Self {
        match cfg {
            FilterConfig::Paper(b) => Filters::Paper(Banks::new(b)),
            FilterConfig::Coupled(c) => Filters::Coupled(Box::new(Coupled {
                filter: CoupledFilter::new(c.bank.clone(), c.site, c.period, c.gate),
                position_from_ins: false,
                latency_compensated,
                held: 0,
            })),
        }
    }

    /// The paper's banks when they are the filters (tests).
    #[cfg(test)]
    pub(super) fn paper(&self) -> Option<&Banks> {
        match self {
            Filters::Paper(b) => Some(b),
            Filters::Coupled(_) => None,
        }
    }

    /// One aid sample `z` (m/s) of variance `r` ((m/s)^2), `dt_ns` after the previous
    /// one (the paper's banks step at every sample; the coupled filter once a period).
    pub(super) fn step(
        &mut self,
        pair: &Paired,
        dt_ns: i64,
        z: [f64; 2],
        r: [f64; 2],
        gate: f64,
    ) -> Stepped {
        let stamp_ns = pair.aid.stamp_ns;
        match self {
            Filters::Paper(b) => Stepped {
                before: None,
                fate: Fate::Held,
                after: Some(FilterUpdate {
                    stamp_ns,
                    z,
                    r,
                    steps: b.step(dt_ns, z, r, gate),
                    samples: vec![stamp_ns],
                }),
            },
            Filters::Coupled(c) => {
                c.position_from_ins = pair.position.is_some();
                let pushed = c.filter.push(&AidSample {
                    stamp_ns,
                    nav: NavSample {
                        t_ns: pair.t_ns,
                        velocity: Vector3::from(pair.ins),
                        attitude: pair.attitude,
                        specific_force: pair.specific_force,
                        position: pair.position,
                    },
                    z,
                    r,
                });
                if pushed.fate == Fate::Held {
                    c.held += 1;
                }
                for u in [&pushed.before, &pushed.after].into_iter().flatten() {
                    c.held = c.held.saturating_sub(u.samples.len());
                }
                let update = |u: updates::Update| FilterUpdate {
                    stamp_ns: u.stamp_ns,
                    z: u.z,
                    r: u.r,
                    steps: u.steps,
                    samples: u.samples,
                };
                Stepped {
                    before: pushed.before.map(update),
                    fate: pushed.fate,
                    after: pushed.after.map(update),
                }
            }
        }
    }

    /// Aid samples taken but in no update yet (the coupled filter's open period).
    pub(super) fn held(&self) -> usize {
        match self {
            Filters::Paper(_) => 0,
            Filters::Coupled(c) => c.held,
        }
    }

    /// Whether the coupled filter waits for a latitude (no INS position yet, no site
    /// latitude).
    pub(super) fn waits_for_position(&self) -> bool {
        matches!(self, Filters::Coupled(c) if !c.filter.has_latitude())
    }

    pub(super) fn renormalise(&mut self) {
        match self {
            Filters::Paper(b) => b.renormalise(),
            Filters::Coupled(c) => c.filter.bank_mut().renormalise(),
        }
    }

    /// The GLR statistics of channel `k`, windowed (forgetting likelihoods) and since
    /// start (the coupled model's are joint).
    pub(super) fn glr(&self, k: usize) -> (f64, f64) {
        on_bank!(self, k, |bank, c| (bank.glr_windowed(c), bank.glr(c)))
    }

    /// The edge test of channel `k` on the windowed likelihoods.
    pub(super) fn edge_test(&self, k: usize, id: &Identification) -> EdgeTest {
        on_bank!(self, k, |bank, c| bank.edge_test(c, id))
    }

    /// M6 for channel `k` (the coupled model's drift model is shared by the axes).
    pub(super) fn identify(&self, k: usize) -> Identification {
        on_bank!(self, k, |bank, c| bank.identify(c))
    }

    /// M6 for channel `k` on its cumulative log-likelihoods plus `prior` (grid cells,
    /// row-major over (tau, sigma)).
    pub(super) fn identify_with_prior(&self, k: usize, prior: &[f64]) -> Identification {
        on_bank!(self, k, |bank, c| bank.identify_with_prior(c, prior))
    }

    /// Channel `k`'s mixture starts from the unit's `prior` (grid cells, row-major
    /// over (tau, sigma)), forgotten with the forgetting time
    /// ([`crate::estimation::grid_bank`]). The coupled model's one bank takes the
    /// latest channel's.
    pub(super) fn set_mixture_prior(&mut self, k: usize, prior: &[f64]) {
        match self {
            Filters::Paper(banks) => {
                let (bank, c) = banks.get_mut(k);
                bank.set_mixture_prior(c, prior);
            }
            Filters::Coupled(coupled) => coupled.filter.bank_mut().set_mixture_prior(0, prior),
        }
    }

    /// The weight of channel `k`'s mixture prior (1 when just set, 0 once forgotten).
    pub(super) fn mixture_prior_weight(&self, k: usize) -> f64 {
        on_bank!(self, k, |bank, c| bank.mixture_prior_weight(c))
    }

    /// Channel `k`'s cumulative log-likelihood surface over the grid cells.
    pub(super) fn surface(&self, k: usize) -> Vec<f64> {
        on_bank!(self, k, |bank, c| bank.surface(c))
    }

    /// Both channels' estimates, and the coupled model's extra outputs.
    pub(super) fn views(&self) -> ([ChannelView; 2], Option<CoupledOutput>) {
        match self {
            Filters::Paper(b) => (
                std::array::from_fn(|k| {
                    let (bank, c) = b.get(k);
                    let (x, p) = bank.mixture(c);
                    ChannelView {
                        x,
                        p,
                        nominal: bank.config().grid.nominal,
                    }
                }),
                None,
            ),
            Filters::Coupled(c) => {
                let m = c.filter.output();
                let nominal = c.filter.bank().config().grid.nominal;
                let flight = c.filter.last_flight();
                let attitude = flight.map_or_else(Matrix3::identity, |f| f.flight.attitude);
                let views = std::array::from_fn(|k| {
                    let (x, p) = channel_view(&m, k, &attitude);
                    ChannelView { x, p, nominal }
                });
                let sigma: [f64; N] = std::array::from_fn(|i| m.p[(i, i)].max(0.0).sqrt());
                let out = CoupledOutput {
                    state: std::array::from_fn(|i| m.x[i]),
                    sigma,
                    latency_compensated: c.latency_compensated,
                    latency: c.latency_compensated + m.x[DT],
                    latency_sigma: sigma[DT],
                    attitude_from_imu: flight.is_some_and(|f| f.from_imu),
                    position_from_ins: c.position_from_ins,
                };
                (views, Some(out))
            }
        }
    }
}
