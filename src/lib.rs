//! `ins-health`: onboard health estimator for inertial navigation systems.
//!
//! Implements S. M. Gladkin's interval identification of the gyro-drift model on top of
//! the Kalman filter of the Schuler-loop error model (see `README.md` and the module
//! docs for the paper's equations).

pub mod bag;
pub mod bank;
pub mod convert;
pub mod estimator;
pub mod evaluate;
pub mod health;
pub mod kalman;
pub mod live;
pub mod model;
pub mod msgs;
pub mod node;
pub mod params;
pub mod pipeline;
pub mod replay;
pub mod report;
pub mod ros;
pub mod sim;
pub mod units;
