//! The plain nominal filter of `replay --with-nominal`: the paper's M1-M4 with the
//! nominal gyro model per channel, fed the estimator's observations, for comparison
//! (the paper's Figs. 3-4 next to the estimator's Figs. 5-6).

use crate::estimation::estimator::{AXES, Update};
use crate::estimation::kalman::FixedFilter;
use crate::io::convert::header;
use crate::io::msgs::{NominalChannel, NominalEstimate};
use crate::params::EstimatorParams;

/// The plain nominal filter of both channels: [`FixedFilter`] with the nominal gyro
/// model, fed the estimator's `z` and `r`.
pub(super) struct NominalFilters {
    filters: [FixedFilter; 2],
}

impl NominalFilters {
    pub(super) fn new(p: &EstimatorParams) -> Self {
        let f = || FixedFilter::reference(p, p.nominal_gyro());
        Self {
            filters: [f(), f()],
        }
    }

    /// One aid update: each channel's filter takes the observation the estimator used.
    /// A sample the filter refuses (non-finite, stamp backwards) leaves it at its prior;
    /// the innovation is then NaN.
    pub(super) fn step(&mut self, u: &Update) -> NominalEstimate {
        let channels = self
            .filters
            .iter_mut()
            .zip(&u.channels)
            .zip(AXES)
            .map(|((f, c), axis)| {
                let inn = f.step(u.stamp_ns, c.observation, c.observation_variance);
                let (x, p) = f.estimate();
                let (innovation, innovation_sigma) =
                    inn.map_or((f64::NAN, f64::NAN), |i| (i.nu, i.s.sqrt()));
                let mut covariance = [0.0; 16];
                for (i, v) in covariance.iter_mut().enumerate() {
                    *v = p[(i / 4, i % 4)];
                }
                NominalChannel {
                    axis: axis.to_string(),
                    state: [x[0], x[1], x[2], x[3]],
                    covariance,
                    innovation,
                    innovation_sigma,
                    tau_w: f.gyro().tau,
                    sigma_w: f.gyro().sigma,
                }
            })
            .collect();
        NominalEstimate {
            header: header(u.stamp_ns, "enu"),
            channels,
        }
    }
}
