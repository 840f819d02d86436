//! `ins_health`: the node as ROS 2 tools start it, `ros2 run ins_health ins_health
//! --ros-args ...` and the launch files (`launch/`): `ins-health node` with every
//! argument a ROS argument.

use std::process::ExitCode;

#[cfg(feature = "cli")]
fn main() -> ExitCode {
    ins_health::app::cli::node_main(std::env::args_os().skip(1))
}

/// Built without the node (`--no-default-features`: the library alone).
#[cfg(not(feature = "cli"))]
fn main() -> ExitCode {
    eprintln!("ins_health was built without the `cli` feature (build with `jazzy` or `humble`)");
    ExitCode::from(2)
}
