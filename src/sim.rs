//! Truth simulators that feed the estimator: deterministic by seed, SI throughout.
//!
//! - [`paper`]: the paper's experiment, two independent channels of its own error model
//!   (eqs. 4-10) with the true gyro drift, along a flight profile.
//! - [`strapdown`]: a full strapdown INS on a WGS-84 Earth, flown along an aircraft
//!   profile with an IMU error model and a GNSS velocity aid. It integrates the nonlinear
//!   navigation equations and shares no code with the estimator's error models, which
//!   are linearisations of them: that is what makes it a test of them.

pub mod paper;
pub mod strapdown;

pub use paper::{SimConfig, SimEvent, Simulator, Truth};
