//! Conversions between the estimator's types and ROS messages: input messages to
//! [`VelocitySample`](crate::estimation::estimator::VelocitySample)s, an
//! [`Update`](crate::estimation::estimator::Update) to `InsHealth` and to
//! `diagnostic_msgs`.
//!
//! Pure functions, shared by `replay` and the live node (through
//! [`crate::io::pipeline::Pipeline`]), and the other way for `simulate` and tests:
//! samples to input messages ([`encode_velocity`]), the simulator's truth to `SimTruth`.
//!
//! - `decode`: input messages to samples ([`decode_imu`], [`decode_position`], the
//!   velocity types).
//! - `health`: an update to `InsHealth`.
//! - `diagnostics`: an update to `diagnostic_msgs/DiagnosticArray`.
//! - `encode`: samples and the simulators' truth to messages.

mod decode;
mod diagnostics;
mod encode;
mod health;

pub use decode::{DecodeError, decode_imu, decode_position};
pub(crate) use decode::{decode_velocity, frame_contradicts, header_frame_id};
pub(crate) use diagnostics::{ChannelStatus, DIAGNOSTIC_PREFIX, OptionalInput, diagnostics_msg};
pub use encode::encode_velocity;
pub(crate) use encode::{fix_msg, header, imu_msg, strapdown_truth_msg, truth_msg};
pub(crate) use health::{health_msg, unit_fields};

/// The 95 % interval half-width in standard deviations.
const Z95: f64 = 1.959_963_984_540_054;

#[cfg(test)]
mod tests;
