//! Command line of `ins-health`: the subcommands and their dispatch.
//!
//! - `args`: each subcommand's arguments.
//! - `bags`: `simulate`, `replay` and `report`.
//! - `evaluate`: `evaluate`.
//! - `live`: `node`, `play`, `record` and `serve`.
//! - `ledger`: `ledger show|export|import`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::app::replay::ReplayError;
use crate::params::Params;

mod args;
mod bags;
mod evaluate;
mod ledger;
mod live;

use args::{
    EvaluateArgs, LedgerArgs, NodeArgs, ParamsArgs, PlayArgs, RecordArgs, ReplayArgs, ReportArgs,
    ServeArgs, SimulateArgs,
};
use bags::{replay_cmd, report_cmd, simulate_cmd};
use evaluate::evaluate_cmd;
use ledger::ledger_cmd;
use live::{node_cmd, play_cmd, record_cmd, serve_cmd};

/// Onboard health estimator for inertial navigation systems.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the paper's experiment on simulated data and print the figures.
    ///
    /// Exit codes: 0 ok, 2 usage or parameter errors.
    ///
    /// Example: ins-health evaluate --scenario paper --hours 8 --runs 10
    Evaluate(EvaluateArgs),
    /// Print every parameter: a complete ROS 2 parameters file with the defaults, or
    /// the Markdown table of the README.
    ///
    /// Exit codes: 0 ok, 2 a parameters file that cannot be read or is wrong.
    ///
    /// Example: ins-health params > my_ins.yaml
    Params(ParamsArgs),
    /// Run the live ROS 2 node `ins_health` (ros2-client / RustDDS).
    #[command(long_about = NODE_ABOUT)]
    Node(NodeArgs),
    /// Simulate a flight and write it as a bag (INS and aid velocities, /sim/truth).
    ///
    /// Exit codes: 0 ok, 2 usage or parameter errors (or the output exists), 3 the
    /// output cannot be written.
    ///
    /// Example: ins-health simulate --scenario paper --hours 1 --seed 1 --output bags/x
    Simulate(SimulateArgs),
    /// Run the estimator over a bag; write a bag with its outputs and print a summary.
    ///
    /// Exit codes: 0 ok, 1 nothing could be processed (or the input is unreadable),
    /// 2 usage or parameter errors (or the output exists), 3 the output cannot be
    /// written.
    ///
    /// Example: ins-health replay bags/paper_mismatch_1h --params-file
    /// config/paper_mismatch.yaml --with-nominal --output out/replayed
    Replay(ReplayArgs),
    /// Publish a bag's topics over DDS with their recorded types, QoS and timing.
    ///
    /// Stops at the end of the bag (unless --loop). Discovery as for `node`.
    ///
    /// Exit codes: 0 ok, 1 the bag cannot be read or DDS failed, 2 usage or discovery
    /// variables.
    ///
    /// Example: ins-health play bags/paper_mismatch_1h --rate 10 --clock
    Play(PlayArgs),
    /// Record topics from DDS into a rosbag2 directory (MCAP); log time = receive time.
    ///
    /// SIGINT/SIGTERM finalise the bag; a killed recorder leaves a bag readable up to
    /// the last flushed chunk (chunks are closed at least every --flush seconds).
    ///
    /// Exit codes: 0 ok (a signal or --duration ended it), 1 DDS failed or the bag
    /// cannot be written, 2 usage or discovery variables (or the output exists).
    ///
    /// Example: ins-health record -o out/live /ins_health/state /diagnostics
    Record(RecordArgs),
    /// Draw the figures (PNG and SVG) and an index.html summary of a results bag
    /// written by `replay` (use `replay --with-nominal` for the plain filter's curves).
    ///
    /// Exit codes: 0 ok, 1 the bag is unreadable or has no /ins_health/state,
    /// 2 usage errors, 3 the output cannot be written.
    ///
    /// Example: ins-health report out/replayed --output-dir out/report
    /// (then open out/report/index.html)
    Report(ReportArgs),
    /// Serve a bag (a results bag of `replay`, or any ROS 2 MCAP bag) to Foxglove over
    /// its WebSocket protocol, with playback control (play, pause, seek, speed).
    ///
    /// Open Foxglove, "Open connection", ws://127.0.0.1:8765, and load the layout
    /// config/foxglove/ins_health.json. Stops at SIGINT/SIGTERM.
    ///
    /// Exit codes: 0 ok, 1 the bag cannot be read or the port cannot be opened, 2 usage.
    ///
    /// Example: ins-health serve out/replayed
    Serve(ServeArgs),
    /// The unit ledger (a SQLite file, or a postgresql://user@host:port/db URL for a
    /// fleet): a unit's flights, its combined identification and the trend between
    /// flights (`show`; as figures and a page: `plot`), every flight as CSV or JSON
    /// (`export`), bags replayed into it (`import`), histories moved between ledgers
    /// (`copy`).
    ///
    /// Exit codes: 0 ok, 1 unreadable ledger or bag, or no such unit, 2 usage, 3 an
    /// output that cannot be written.
    ///
    /// Example: ins-health ledger show ins --ledger ledger.sqlite --json
    Ledger(LedgerArgs),
}

/// The exit codes of every subcommand (each `--help` that can fail says which it uses;
/// the README's table lists them).
pub mod exit {
    /// Done.
    pub const OK: u8 = 0;
    /// A runtime failure: an input that cannot be read, nothing in it to process, a
    /// ledger, DDS or socket that fails.
    pub const FAILURE: u8 = 1;
    /// Usage: bad arguments, parameters (a file or a `-p`), environment variables
    /// (`ROS_DOMAIN_ID`, `ROS_AUTOMATIC_DISCOVERY_RANGE`), an output that exists already.
    pub const USAGE: u8 = 2;
    /// An output that cannot be written (`report`, `replay`, `ledger plot|export`).
    pub const OUTPUT: u8 = 3;
}

/// A command-line value that is wrong: exit code [`exit::USAGE`].
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub(crate) struct UsageError(pub String);

/// The exit code of an error a subcommand returned ([`exit`]): usage and parameter
/// errors are 2, the rest 1.
fn exit_code_of(e: &(dyn std::error::Error + 'static)) -> u8 {
    use crate::io::bag::BagError;
    use crate::ros::live::LiveError;
    use crate::ros::node::NodeError;
    let usage = e.is::<UsageError>()
        || e.is::<crate::params::ParamError>()
        || e.is::<crate::ros::discovery::DiscoveryError>()
        || e.is::<crate::ros::args::RosArgsError>()
        || matches!(
            e.downcast_ref::<NodeError>(),
            Some(NodeError::RosArgs(_) | NodeError::Params(_) | NodeError::Discovery(_))
        )
        || matches!(
            e.downcast_ref::<LiveError>(),
            Some(LiveError::Usage(_) | LiveError::Discovery(_))
                | Some(LiveError::Bag(BagError::Exists { .. }))
        );
    if usage { exit::USAGE } else { exit::FAILURE }
}

/// Runs the command: prints a failure as `error: ...` and returns its exit code.
pub fn run(cli: Cli) -> ExitCode {
    finish(dispatch(cli))
}

/// A subcommand's result as the process ends: its code, or the failure printed and
/// its code.
fn finish(r: Result<ExitCode, Box<dyn std::error::Error>>) -> ExitCode {
    r.unwrap_or_else(|e| {
        eprintln!("error: {e}");
        ExitCode::from(exit_code_of(e.as_ref()))
    })
}

/// `ins_health`, the node's own executable (`ros2 run ins_health ins_health`, the launch
/// files): every argument is a ROS argument, as for `ins-health node`.
pub fn node_main(args: impl IntoIterator<Item = std::ffi::OsString>) -> ExitCode {
    #[derive(Debug, Parser)]
    #[command(
        name = "ins_health",
        version,
        about = "The ins_health ROS 2 node (as `ins-health node`).",
        long_about = NODE_ABOUT,
    )]
    struct NodeCli {
        #[command(flatten)]
        node: NodeArgs,
    }
    let cli = NodeCli::parse_from(std::iter::once("ins_health".into()).chain(args));
    finish(node_cmd(cli.node))
}

/// `node`'s long help, shared by `ins-health node --help` and `ins_health --help`.
const NODE_ABOUT: &str = "\
Run the live ROS 2 node `ins_health` (ros2-client / RustDDS).

ROS arguments follow `--ros-args`: `-p name:=value`, `--params-file F`, `-r from:=to`,
`-r __ns:=/x`, `-r __node:=name`, `--log-level L` (RUST_LOG, when set, wins).
Discovery stays on this host unless ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET. Stops at
SIGINT/SIGTERM.

Exit codes: 0 stopped by a signal, 1 DDS, the ledger or the Foxglove view failed,
2 bad ROS arguments, parameters or discovery variables.

Example: ins-health node --ros-args -p aid_timeout:=3.0 -r __ns:=/robot";

fn dispatch(cli: Cli) -> Result<ExitCode, Box<dyn std::error::Error>> {
    match cli.command {
        Command::Evaluate(a) => evaluate_cmd(a),
        Command::Params(a) => {
            if a.markdown {
                print!("{}", crate::params::parameter_markdown());
            } else {
                let p = match &a.params_file {
                    Some(f) => Params::from_yaml_file(f, "ins_health")?,
                    None => Params::default(),
                };
                print!("{}", p.to_ros_yaml());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Node(a) => node_cmd(a),
        Command::Simulate(a) => Ok(report(simulate_cmd(&a))),
        Command::Replay(a) => Ok(report(replay_cmd(&a))),
        Command::Play(a) => play_cmd(a),
        Command::Record(a) => record_cmd(a),
        Command::Report(a) => Ok(report_cmd(&a)),
        Command::Serve(a) => Ok(serve_cmd(&a)),
        Command::Ledger(a) => Ok(ledger_cmd(a)),
    }
}

fn report(r: Result<(), ReplayError>) -> ExitCode {
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
