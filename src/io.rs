//! Messages, bags and the message pipeline: everything between bytes and the core.
//!
//! - [`msgs`]: ROS 2 message types (ours and the standard ones we use) with CDR
//!   encoding and their `.msg` definitions and type hashes.
//! - [`bag`]: MCAP bags in rosbag2's conventions, read with damage reported and
//!   written deterministically.
//! - [`convert`]: input messages to core samples, core outputs to messages.
//! - [`pipeline`]: topic + time + CDR in, messages to publish out (sans-I/O; `replay` and
//!   the live node both drive it).
//! - [`topics`]: the names of the topics we publish.

pub mod bag;
pub mod convert;
pub mod msgs;
pub mod pipeline;
pub mod topics;
