//! The sans-I/O core: the paper's error model and modules M1-M6, the health flags and
//! the two-channel estimator.
//!
//! Nothing here reads a clock, a file or the network, and nothing here depends on
//! another layer of the crate: every time comes from the samples' stamps, every
//! parameter from [`params::EstimatorParams`]. The same inputs in the same order give
//! the same outputs bit for bit, which is what makes replay equal to the live node.
//!
//! | paper | module |
//! |---|---|
//! | eqs. 4-10 (model), 12-14 (discrete form) | [`model`] |
//! | M1-M4 (predict, covariance, gain, update) | [`kalman`] |
//! | M5-M6 (interval identification of `tau_w`, `sigma_w`): the bank both models share, the paper's cells | [`grid_bank`], [`surface`]; [`bank`] |
//! | health flags and levels | [`health`] |
//! | two channels, input alignment, rejections | [`estimator`] |
//! | the coupled navigation-frame error model of a strapdown INS, its filter and bank | [`coupled`] |

pub mod bank;
pub mod coupled;
pub mod estimator;
pub mod grid_bank;
pub mod health;
pub mod kalman;
pub mod model;
pub mod params;
pub mod surface;
pub mod units;
