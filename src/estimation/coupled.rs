//! The coupled navigation-frame error model of a strapdown INS, for real INS data.
//!
//! The paper's model is one Schuler loop per horizontal channel. A strapdown INS is not
//! that as soon as the aircraft manoeuvres: the azimuth error times the horizontal
//! specific force drives the velocity error (in a 30 degree bank, 1 mrad of heading
//! error is 0.5 mg for as long as the turn lasts), the Earth rate and the Coriolis terms
//! couple the channels, and the aid's latency times the acceleration looks like a
//! velocity error. [`model`] is the standard phi-angle perturbation model of a
//! strapdown INS in the local-level frame that has all of these, with a first-order
//! Gauss-Markov drift per gyro axis (the paper's eq. 7, per axis), the accelerometer
//! errors per axis and the aid latency as a state. [`filter`] is one Kalman filter of it
//! (the paper's M1-M4), [`bank`] the interval identification of the drift model over the
//! box (M5-M6), [`frame`] the navigation frame (WGS-84, Earth and transport rates), and
//! [`kinematics`] builds what the model needs about the flight from
//! what an INS publishes.
//!
//! The error model is selected by the parameter `error_model` (`paper` or `coupled`);
//! the paper's stays as it is.

pub mod bank;
pub mod filter;
pub mod frame;
pub mod kinematics;
mod lanes;
pub mod model;
// The coupled bank before its cells went into lane blocks, the bit-for-bit reference
// of the tests: kept with the tests, out of the production tree.
#[cfg(test)]
#[path = "../../tests/reference/coupled_bank.rs"]
mod reference;
#[cfg(test)]
mod tests;
pub mod updates;

pub use bank::{CoupledBank, CoupledConfig, InitialSigmas, Mixture};
pub use kinematics::{FlightStep, Kinematics, NavSample};
pub use model::{CoupledModel, Terms};
pub use updates::{AidSample, CoupledFilter, Fate, Pushed};
