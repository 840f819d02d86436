//! Command line of `ins-health`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};

use ins_health::evaluate::{self, Scenario};
use ins_health::params::Params;
use ins_health::units::DEG_PER_HOUR;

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
    /// Example: ins-health evaluate --scenario paper --hours 8 --runs 10
    Evaluate(EvaluateArgs),
    /// Print every parameter: a complete ROS 2 parameters file with the defaults, or
    /// the Markdown table of the README.
    ///
    /// Example: ins-health params > my_ins.yaml
    Params(ParamsArgs),
    /// Run the live ROS 2 node `ins_health` (ros2-client / RustDDS).
    ///
    /// ROS arguments follow `--ros-args`: `-p name:=value`, `--params-file F`,
    /// `-r from:=to`, `-r __ns:=/x`, `-r __node:=name`, `--log-level L`.
    /// Discovery stays on this host unless ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET.
    ///
    /// Example: ins-health node --ros-args -p aid_timeout:=3.0 -r __ns:=/robot
    Node(NodeArgs),
}

#[derive(Debug, Args)]
struct ParamsArgs {
    /// Print the Markdown table instead of YAML.
    #[arg(long)]
    markdown: bool,
    /// Start from this parameters file instead of the defaults (YAML output only).
    #[arg(long)]
    params_file: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct NodeArgs {
    /// `--ros-args ...` (ROS 2 command-line arguments).
    #[arg(
        trailing_var_arg = true,
        allow_hyphen_values = true,
        value_name = "ROS_ARGS"
    )]
    args: Vec<String>,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ScenarioName {
    /// The paper's: truth 1 deg/h, 3600 s; nominal 0.01 deg/h, 360 s.
    Paper,
    /// The paper's truth with a nominal model equal to it.
    Matched,
}

#[derive(Debug, Args)]
struct EvaluateArgs {
    /// Scenario.
    #[arg(long, value_enum, default_value = "paper")]
    scenario: ScenarioName,
    /// Hours per run.
    #[arg(long, default_value_t = 8.0)]
    hours: f64,
    /// Seed of the first run (run i uses seed + i).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Monte Carlo runs, spread over all cores.
    #[arg(long, default_value_t = 1)]
    runs: usize,
    /// Estimator parameters file (ROS 2 params YAML); the scenario's nominal model
    /// still applies unless --nominal-* is given.
    #[arg(long)]
    params_file: Option<PathBuf>,
    /// True gyro drift SD, deg/h.
    #[arg(long)]
    true_sigma_deg_h: Option<f64>,
    /// True gyro drift correlation time, s.
    #[arg(long)]
    true_tau: Option<f64>,
    /// Nominal gyro drift SD, deg/h.
    #[arg(long)]
    nominal_sigma_deg_h: Option<f64>,
    /// Nominal gyro drift correlation time, s.
    #[arg(long)]
    nominal_tau: Option<f64>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// Runs the command.
pub fn run(cli: Cli) -> Result<ExitCode, Box<dyn std::error::Error>> {
    match cli.command {
        Command::Evaluate(a) => evaluate_cmd(a),
        Command::Params(a) => {
            if a.markdown {
                print!("{}", ins_health::params::parameter_markdown());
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
    }
}

fn node_cmd(a: NodeArgs) -> Result<ExitCode, Box<dyn std::error::Error>> {
    use ins_health::node::{self, NodeSetup, StandIn};
    use ins_health::ros::args::{RosArgs, split_ros_args};
    let (own, ros) = split_ros_args(a.args);
    if let Some(first) = own.first() {
        return Err(
            format!("unexpected argument '{first}' (ROS arguments go after --ros-args)").into(),
        );
    }
    let ros_args = RosArgs::parse(&ros)?;
    node::init_logging(&ros_args);
    let setup = NodeSetup::from_ros_args(ros_args)?;
    // TODO(issue 4): replace the stand-in with `Pipeline::new`.
    node::run(setup, StandIn::new)?;
    Ok(ExitCode::SUCCESS)
}

fn evaluate_cmd(a: EvaluateArgs) -> Result<ExitCode, Box<dyn std::error::Error>> {
    if !(a.hours > 0.0 && a.hours.is_finite()) {
        return Err(format!("--hours must be a positive number, got {}", a.hours).into());
    }
    if a.runs == 0 {
        return Err("--runs must be at least 1".into());
    }
    let base = match &a.params_file {
        Some(f) => Some(Params::from_yaml_file(f, "ins_health")?.estimator),
        None => None,
    };
    let make = |seed: u64| {
        let mut s = match a.scenario {
            ScenarioName::Paper => Scenario::paper(a.hours, seed),
            ScenarioName::Matched => Scenario::matched(a.hours, seed),
        };
        if let Some(b) = &base {
            s.params = ins_health::params::EstimatorParams {
                tau_w_nominal: s.params.tau_w_nominal,
                sigma_w_nominal: s.params.sigma_w_nominal,
                ..b.clone()
            };
        }
        if let Some(v) = a.true_sigma_deg_h {
            s.sim.gyro.sigma = v * DEG_PER_HOUR;
        }
        if let Some(v) = a.true_tau {
            s.sim.gyro.tau = v;
        }
        if let Some(v) = a.nominal_sigma_deg_h {
            s.params.sigma_w_nominal = v * DEG_PER_HOUR;
        }
        if let Some(v) = a.nominal_tau {
            s.params.tau_w_nominal = v;
        }
        s
    };
    let probe = make(a.seed);
    probe.params.validate()?;
    let runs = evaluate::monte_carlo(make, a.seed, a.runs);
    let summary = evaluate::summarise(&runs);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!("{summary}");
    }
    Ok(ExitCode::SUCCESS)
}
