//! Truth simulators that feed the estimator: deterministic by seed, SI throughout.
//!
//! - [`paper`]: the paper's experiment, two independent channels of its own error model
//!   (eqs. 4-10) with the true gyro drift, along a flight profile.

pub mod paper;

pub use paper::{SimConfig, SimEvent, Simulator, Truth};
