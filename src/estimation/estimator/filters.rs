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
use crate::estimation::coupled::{
    CoupledBank, CoupledConfig, CoupledModel, InitialSigmas, Kinematics, NavSample,
};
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
    Coupled(Box<CoupledConfig>, (f64, f64)),
}

impl FilterConfig {
    pub(super) fn from_params(p: &EstimatorParams) -> Self {
        match p.error_model {
            ErrorModel::Paper => FilterConfig::Paper(BankConfig::from_params(p)),
            ErrorModel::Coupled => FilterConfig::Coupled(
                Box::new(CoupledConfig {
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
                    },
                }),
                (p.site_latitude, p.site_height),
            ),
        }
    }
}

/// One channel's estimate in the paper's coordinates `[dV, delta, da, dw]` (SI), and
/// the nominal model.
#[derive(Debug, Clone, Copy)]
pub(super) struct ChannelView {
    pub(super) x: Vector4<f64>,
    pub(super) p: Matrix4<f64>,
    pub(super) nominal: GyroModel,
}

/// The coupled bank with what turns paired INS samples into its flight steps.
#[derive(Debug, Clone)]
pub(super) struct Coupled {
    bank: CoupledBank,
    kinematics: Kinematics,
    /// Attitude of the last step (maps the coupled state to the channels).
    attitude: Matrix3<f64>,
    attitude_from_imu: bool,
    position_from_ins: bool,
    latency_compensated: f64,
}

#[derive(Debug, Clone)]
pub(super) enum Filters {
    Paper(Banks),
    Coupled(Box<Coupled>),
}

impl Filters {
    pub(super) fn new(cfg: &FilterConfig, latency_compensated: f64) -> Self {
        match cfg {
            FilterConfig::Paper(b) => Filters::Paper(Banks::new(b)),
            FilterConfig::Coupled(c, site) => Filters::Coupled(Box::new(Coupled {
                bank: CoupledBank::new((**c).clone()),
                kinematics: Kinematics::new(c.model.terms, *site),
                attitude: Matrix3::identity(),
                attitude_from_imu: false,
                position_from_ins: false,
                latency_compensated,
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

    /// One aid sample: per channel the selected cell's innovation and whether the
    /// channel updated.
    pub(super) fn step(
        &mut self,
        pair: &Paired,
        dt_ns: i64,
        z: [f64; 2],
        r: [f64; 2],
        gate: f64,
    ) -> [(Innovation, bool); 2] {
        match self {
            Filters::Paper(b) => b.step(dt_ns, z, r, gate),
            Filters::Coupled(c) => {
                let mut fs = c.kinematics.step(&NavSample {
                    t_ns: pair.t_ns,
                    velocity: Vector3::from(pair.ins),
                    attitude: pair.attitude,
                    specific_force: pair.specific_force,
                    position: pair.position,
                });
                fs.attitude_error_ref = c.bank.attitude_error();
                (fs.velocity_error_ref, fs.latitude_error_ref) = c.bank.velocity_latitude_error();
                c.attitude = fs.linearisation_point().attitude;
                c.attitude_from_imu = fs.from_imu;
                c.position_from_ins = pair.position.is_some();
                let missing = Innovation {
                    nu: f64::NAN,
                    s: f64::NAN,
                };
                c.bank
                    .step(&fs, z, r, gate)
                    .unwrap_or([(missing, false); 2])
            }
        }
    }

    pub(super) fn renormalise(&mut self) {
        match self {
            Filters::Paper(b) => b.renormalise(),
            Filters::Coupled(c) => c.bank.renormalise(),
        }
    }

    /// The GLR statistics of channel `k`, windowed (forgetting likelihoods) and since
    /// start (the coupled model's are joint).
    pub(super) fn glr(&self, k: usize) -> (f64, f64) {
        match self {
            Filters::Paper(b) => {
                let (bank, c) = b.get(k);
                (bank.glr_windowed(c), bank.glr(c))
            }
            Filters::Coupled(c) => (c.bank.glr_windowed(), c.bank.glr()),
        }
    }

    /// The edge test of channel `k` on the windowed likelihoods.
    pub(super) fn edge_test(&self, k: usize, id: &Identification) -> EdgeTest {
        match self {
            Filters::Paper(b) => {
                let (bank, c) = b.get(k);
                bank.edge_test(c, id)
            }
            Filters::Coupled(c) => c.bank.edge_test(id),
        }
    }

    /// M6 for channel `k` (the coupled model's drift model is shared by the axes).
    pub(super) fn identify(&self, k: usize) -> Identification {
        match self {
            Filters::Paper(b) => {
                let (bank, c) = b.get(k);
                bank.identify(c)
            }
            Filters::Coupled(c) => c.bank.identify(),
        }
    }

    /// M6 for channel `k` on its cumulative log-likelihoods plus `prior` (grid cells,
    /// row-major over (tau, sigma)).
    pub(super) fn identify_with_prior(&self, k: usize, prior: &[f64]) -> Identification {
        match self {
            Filters::Paper(b) => {
                let (bank, c) = b.get(k);
                bank.identify_with_prior(c, prior)
            }
            Filters::Coupled(c) => c.bank.identify_with_prior(prior),
        }
    }

    /// Channel `k`'s cumulative log-likelihood surface over the grid cells.
    pub(super) fn surface(&self, k: usize) -> Vec<f64> {
        match self {
            Filters::Paper(b) => {
                let (bank, c) = b.get(k);
                bank.surface(c)
            }
            Filters::Coupled(c) => c.bank.surface(),
        }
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
                let m = c.bank.mixture();
                let nominal = c.bank.config().grid.nominal;
                let views = std::array::from_fn(|k| {
                    let (x, p) = channel_view(&m, k, &c.attitude);
                    ChannelView { x, p, nominal }
                });
                let sigma: [f64; N] = std::array::from_fn(|i| m.p[(i, i)].max(0.0).sqrt());
                let out = CoupledOutput {
                    state: std::array::from_fn(|i| m.x[i]),
                    sigma,
                    latency_compensated: c.latency_compensated,
                    latency: c.latency_compensated + m.x[DT],
                    latency_sigma: sigma[DT],
                    attitude_from_imu: c.attitude_from_imu,
                    position_from_ins: c.position_from_ins,
                };
                (views, Some(out))
            }
        }
    }
}
