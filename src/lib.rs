//! `ins-health`: onboard health estimator for inertial navigation systems.
//!
//! Implements S. M. Gladkin's interval identification of the gyro-drift model on top of
//! the Kalman filter of the Schuler-loop error model (see `README.md` and the module
//! docs for the paper's equations).
//!
//! # Layers
//! Each layer depends only on the layers above it in this list (`ARCHITECTURE.md` has
//! the picture and the data flow):
//!
//! - [`estimation`]: the sans-I/O core. The paper's model and modules M1-M6, health
//!   flags, the two-channel [`Estimator`] with its input alignment. No clock, no I/O,
//!   no ROS: `push(sample) -> events`.
//! - [`sim`]: truth simulators that feed the core (the paper's experiment).
//! - [`ledger`]: the unit ledger across flights: the pure combination and trend test
//!   ([`ledger::combine`](mod@ledger::combine)), and its SQLite storage.
//! - [`params`]: the ROS 2 parameters-file layer: the parameter table, YAML reading,
//!   validation with the file and key named, the topic and type parameters.
//! - [`io`]: ROS messages (CDR), MCAP bags in rosbag2's conventions, the conversions
//!   between messages and the core's types, and the message [`Pipeline`].
//! - [`ros`]: the live node and `play`/`record` over DDS (ros2-client on RustDDS).
//! - [`app`]: the command-line tool: `evaluate`, `simulate`, `replay`, `report`.
//!
//! The last two only with the `cli` feature (on by default, brought by `jazzy` and
//! `humble`); `--no-default-features` builds the layers above them alone.
//!
//! The most used modules are re-exported at the root under their short names
//! (`ins_health::bag`, `ins_health::estimator`, ...), and the main types too.

// Without `cli`, the lower layers' `pub(crate)` items that only the CLI and the node use
// look dead; the default build keeps both lints on them.
#![cfg_attr(not(feature = "cli"), allow(dead_code, unused_imports))]

#[cfg(all(feature = "cli", not(any(feature = "jazzy", feature = "humble"))))]
compile_error!("feature `cli` needs a wire format: build with `--features jazzy` or `humble`");

#[cfg(feature = "cli")]
pub mod app;
pub mod estimation;
pub mod io;
pub mod ledger;
pub mod params;
#[cfg(feature = "cli")]
pub mod ros;
pub mod sim;

#[cfg(feature = "cli")]
pub use app::{evaluate, replay, report, simulate};
pub use estimation::{bank, estimator, health, kalman, model, units};
pub use io::{bag, convert, msgs, pipeline, topics};
#[cfg(feature = "cli")]
pub use ros::{live, node};

pub use estimation::estimator::{Estimator, Event, Input, Update, VelocitySample};
pub use estimation::params::{EstimatorParams, Frame};
pub use io::bag::{BagReader, BagWriter};
pub use io::pipeline::Pipeline;
pub use params::Params;
