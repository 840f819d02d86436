//! `ins_health`: the node as ROS 2 tools start it, `ros2 run ins_health ins_health
//! --ros-args ...` and the launch files (`launch/`): `ins-health node` with every
//! argument a ROS argument.

use std::process::ExitCode;

fn main() -> ExitCode {
    ins_health::app::cli::node_main(std::env::args_os().skip(1))
}
