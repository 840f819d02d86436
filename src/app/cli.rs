//! Command line of `ins-health`.

use std::path::PathBuf;
use std::process::ExitCode;

use std::io::IsTerminal as _;

use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::app::evaluate::{self, Scenario};
use crate::app::replay::{self, BagOutput, ReplayError, ReplayOptions};
use crate::app::simulate::{self, SimulateOptions};
use crate::estimation::units::DEG_PER_HOUR;
use crate::io::bag::{Compression, Layout};
use crate::params::Params;
use crate::sim::SimConfig;
use crate::sim::strapdown;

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
    /// Simulate a flight and write it as a bag (INS and aid velocities, /sim/truth).
    ///
    /// Example: ins-health simulate --scenario paper --hours 1 --seed 1 --output bags/x
    Simulate(SimulateArgs),
    /// Run the estimator over a bag; write a bag with its outputs and print a summary.
    ///
    /// Exit codes: 0 ok, 1 nothing could be processed (or the input is unreadable),
    /// 2 usage or parameter errors.
    ///
    /// Example: ins-health replay bags/paper_mismatch_1h --params-file
    /// config/paper_mismatch.yaml --with-nominal --output out/replayed
    Replay(ReplayArgs),
    /// Publish a bag's topics over DDS with their recorded types, QoS and timing.
    ///
    /// Stops at the end of the bag (unless --loop). Discovery as for `node`.
    ///
    /// Example: ins-health play bags/paper_mismatch_1h --rate 10 --clock
    Play(PlayArgs),
    /// Record topics from DDS into a rosbag2 directory (MCAP); log time = receive time.
    ///
    /// SIGINT/SIGTERM finalise the bag; a killed recorder leaves a bag readable up to
    /// the last flushed chunk (chunks are closed at least every --flush seconds).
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
    /// Example: ins-health serve out/replayed
    Serve(ServeArgs),
    /// The unit ledger: a unit's flights, its combined identification and the trend
    /// between flights (`show`), every flight as CSV or JSON (`export`), bags
    /// replayed into it (`import`).
    ///
    /// Exit codes: 0 ok, 1 unreadable ledger or bag, or no such unit, 2 usage.
    ///
    /// Example: ins-health ledger show ins --ledger ledger.sqlite --json
    Ledger(LedgerArgs),
}

#[derive(Debug, Args)]
struct LedgerArgs {
    #[command(subcommand)]
    command: LedgerCommand,
}

#[derive(Debug, Subcommand)]
enum LedgerCommand {
    /// A unit's flights (per-flight and combined tau, sigma, q with their 95 %
    /// intervals, the trend flag); --json: one object (SI units).
    Show {
        /// The unit (its hardware_id).
        hardware_id: String,
        /// Ledger file.
        #[arg(long)]
        ledger: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Parameters file (ledger_half_life, false_alarms_per_hour).
        #[arg(long)]
        params_file: Option<PathBuf>,
    },
    /// Every flight of every unit: CSV (one line per flight and channel) or JSON
    /// (with the surfaces, combinations and trends).
    Export {
        /// Ledger file.
        #[arg(long)]
        ledger: PathBuf,
        /// Format.
        #[arg(long, value_enum, default_value = "csv")]
        format: ExportFormat,
        /// Parameters file (ledger_half_life, false_alarms_per_hour).
        #[arg(long)]
        params_file: Option<PathBuf>,
    },
    /// Replays bags (each one flight of the unit named by hardware_id) into the
    /// ledger, in the order given.
    Import {
        /// Bags (rosbag2 directories, `.mcap` files, or directories of them).
        #[arg(required = true, num_args = 1..)]
        bags: Vec<PathBuf>,
        /// Ledger file (created if missing).
        #[arg(long)]
        ledger: PathBuf,
        /// Parameters file (hardware_id, the estimator's).
        #[arg(long)]
        params_file: Option<PathBuf>,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ExportFormat {
    Csv,
    Json,
}

#[derive(Debug, Args)]
struct ServeArgs {
    /// The bag: a rosbag2 directory or a `.mcap` file.
    bag: PathBuf,
    /// TCP port (0: any free port, printed).
    #[arg(long, default_value_t = 8765)]
    port: u16,
    /// Address to listen on (127.0.0.1: this machine only).
    #[arg(long, default_value = "127.0.0.1")]
    address: String,
    /// Initial playback speed, factor of real time.
    #[arg(long, default_value_t = 1.0)]
    speed: f32,
    /// Start playing at once (else paused at the start until the viewer plays).
    #[arg(long)]
    play: bool,
}

#[derive(Debug, Args)]
struct PlayArgs {
    /// Input bag: a rosbag2 directory or a `.mcap` file.
    bag: PathBuf,
    /// Speed factor on the recorded timing (0: as fast as --max-rate allows).
    #[arg(long, default_value_t = 1.0)]
    rate: f64,
    /// Same as --rate 0.
    #[arg(long)]
    fast: bool,
    /// At most this many messages per second (bounds --fast).
    #[arg(long, default_value_t = 2000.0)]
    max_rate: f64,
    /// Publish /clock (rosgraph_msgs/msg/Clock) from the log times.
    #[arg(long)]
    clock: bool,
    /// /clock rate, Hz of bag time.
    #[arg(long, default_value_t = 100.0)]
    clock_hz: f64,
    /// Start again at the end, until killed.
    #[arg(long = "loop")]
    repeat: bool,
    /// Play only the first SECONDS of the bag (log time).
    #[arg(long, value_name = "SECONDS")]
    until: Option<f64>,
    /// Seconds between start and the first message (for discovery).
    #[arg(long, default_value_t = 2.0)]
    delay: f64,
}

#[derive(Debug, Args)]
struct RecordArgs {
    /// Output rosbag2 directory (must not exist).
    #[arg(short = 'o', long)]
    output: PathBuf,
    /// Topics to record.
    #[arg(required = true)]
    topics: Vec<String>,
    /// TOPIC=pkg/msg/Type (repeatable). Without it, a topic that is not one of ours takes
    /// the type its publishers announce in the DDS graph (waiting up to 5 s for one).
    #[arg(long = "type", value_name = "TOPIC=TYPE")]
    types: Vec<String>,
    /// Target uncompressed chunk size, bytes.
    #[arg(long, default_value_t = 1 << 20)]
    chunk_size: u64,
    /// Close and flush a chunk at least this often, s.
    #[arg(long, default_value_t = 1.0)]
    flush: f64,
    /// Stop by itself after this many seconds.
    #[arg(long)]
    duration: Option<f64>,
}

#[derive(Debug, Args)]
struct ReportArgs {
    /// Results bag written by `ins-health replay` (rosbag2 directory or `.mcap`).
    results: PathBuf,
    /// Where to write index.html and the figures (created if missing).
    /// Default: RESULTS_report beside the results bag.
    #[arg(long)]
    output_dir: Option<PathBuf>,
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
enum CompressionName {
    Zstd,
    Lz4,
    None,
}

impl From<CompressionName> for Compression {
    fn from(c: CompressionName) -> Self {
        match c {
            CompressionName::Zstd => Compression::Zstd,
            CompressionName::Lz4 => Compression::Lz4,
            CompressionName::None => Compression::None,
        }
    }
}

#[derive(Debug, Args)]
struct OutputArgs {
    /// Output: a rosbag2 directory (must not exist), or with --bare a `.mcap` file.
    #[arg(long)]
    output: PathBuf,
    /// Parameters file (ROS 2 params YAML, node `ins_health`).
    #[arg(long)]
    params_file: Option<PathBuf>,
    /// Chunk compression.
    #[arg(long, value_enum, default_value = "zstd")]
    compression: CompressionName,
    /// Write a single `.mcap` file instead of a rosbag2 directory.
    #[arg(long)]
    bare: bool,
}

impl OutputArgs {
    fn bag_output(&self) -> BagOutput {
        BagOutput {
            path: self.output.clone(),
            compression: self.compression.into(),
            layout: if self.bare {
                Layout::Bare
            } else {
                Layout::Rosbag2Dir
            },
        }
    }

    fn params(&self) -> Result<Params, ReplayError> {
        match &self.params_file {
            Some(f) => Ok(Params::from_yaml_file(f, "ins_health")?),
            None => Ok(Params::default()),
        }
    }
}

#[derive(Debug, Args)]
struct SimulateArgs {
    /// Scenario (both have the paper's truth; the nominal model is in the params file).
    #[arg(long, value_enum, default_value = "paper")]
    scenario: ScenarioName,
    /// Hours of flight.
    #[arg(long, default_value_t = 1.0)]
    hours: f64,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// INS rate, Hz (the paper's is 50).
    #[arg(long, default_value_t = 50.0)]
    ins_rate: f64,
    /// Aid rate, Hz (the paper's is 10).
    #[arg(long, default_value_t = 10.0)]
    aid_rate: f64,
    /// True gyro drift SD, deg/h.
    #[arg(long)]
    true_sigma_deg_h: Option<f64>,
    /// True gyro drift correlation time, s.
    #[arg(long)]
    true_tau: Option<f64>,
    #[command(flatten)]
    strapdown: StrapdownArgs,
    #[command(flatten)]
    out: OutputArgs,
}

#[derive(Debug, Args)]
struct ReplayArgs {
    /// Input bag: a rosbag2 directory or a `.mcap` file. Several bags, or a directory
    /// of bags, replay as a fleet: one bag per worker, the outputs in the --output
    /// directory under each bag's name, one summary line per bag and a total.
    #[arg(required = true, num_args = 1..)]
    input: Vec<PathBuf>,
    /// Workers for a fleet of bags (default: the machine's cores); given with one bag,
    /// it makes that a fleet of one (output in the --output directory).
    #[arg(long)]
    jobs: Option<usize>,
    #[command(flatten)]
    out: OutputArgs,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    /// Also run the plain nominal filter (the paper's M1-M4 with the nominal gyro model)
    /// on the same observations and write its estimates to /ins_health/nominal, for
    /// `ins-health report`.
    #[arg(long)]
    with_nominal: bool,
    /// Unit ledger file (overrides ledger_path): the unit hardware_id's earlier
    /// flights are the prior, the flight is written to it (one bag only).
    #[arg(long)]
    ledger: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ScenarioName {
    /// The paper's: truth 1 deg/h, 3600 s; nominal 0.01 deg/h, 360 s.
    Paper,
    /// The paper's truth with a nominal model equal to it.
    Matched,
    /// A strapdown INS (full navigation equations, WGS-84, turns, climbs, GNSS), a
    /// 1 deg/h, 3600 s unit at 55 deg N by default; the coupled error model.
    Strapdown,
}

/// The strapdown scenario's flight (`--scenario strapdown`).
#[derive(Debug, Args)]
struct StrapdownArgs {
    /// Latitude at the start, deg.
    #[arg(long, default_value_t = 55.0)]
    latitude_deg: f64,
    /// Heading at the start, deg (clockwise from north; random by seed if absent).
    #[arg(long)]
    heading_deg: Option<f64>,
    /// One straight level leg at constant speed instead of the manoeuvring profile.
    #[arg(long)]
    straight: bool,
    /// True latency of the GNSS velocity, s.
    #[arg(long, default_value_t = 0.0)]
    aid_latency_true: f64,
    /// Probability that a GNSS sample is an outlier (5-20 m/s).
    #[arg(long, default_value_t = 0.0)]
    aid_outliers: f64,
}

impl StrapdownArgs {
    fn apply(&self, sim: &mut strapdown::SimConfig) {
        sim.profile.lat_rad = self.latitude_deg.to_radians();
        sim.profile.initial_heading = self.heading_deg.map(f64::to_radians);
        sim.profile.straight_and_level = self.straight;
        sim.gnss.latency_s = self.aid_latency_true;
        sim.gnss.outlier_probability = self.aid_outliers;
    }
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
    #[command(flatten)]
    strapdown: StrapdownArgs,
    /// Strapdown: give the estimator the INS's IMU (attitude, specific force) too.
    #[arg(long)]
    imu: bool,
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

fn params_or_default(f: Option<&PathBuf>) -> Result<Params, ReplayError> {
    match f {
        Some(f) => Ok(Params::from_yaml_file(f, "ins_health")?),
        None => Ok(Params::default()),
    }
}

fn ledger_cmd(a: LedgerArgs) -> ExitCode {
    use crate::app::ledger::{self as lg, LedgerCmdError};
    let run = || -> Result<(), LedgerCmdError> {
        match a.command {
            LedgerCommand::Show {
                hardware_id,
                ledger,
                json,
                params_file,
            } => {
                let p = params_or_default(params_file.as_ref())?;
                let h = lg::UnitHistory::load(
                    &ledger,
                    &hardware_id,
                    p.io.ledger_half_life,
                    p.estimator.false_alarms_per_hour,
                )?;
                if json {
                    println!(
                        "{}",
                        serde_json::to_string_pretty(&h.to_json()).unwrap_or_default()
                    );
                } else {
                    print!("{}", h.to_table());
                }
            }
            LedgerCommand::Export {
                ledger,
                format,
                params_file,
            } => {
                let p = params_or_default(params_file.as_ref())?;
                match format {
                    ExportFormat::Csv => print!("{}", lg::export_csv(&ledger)?),
                    ExportFormat::Json => println!(
                        "{}",
                        serde_json::to_string_pretty(&lg::export_json(
                            &ledger,
                            p.io.ledger_half_life,
                            p.estimator.false_alarms_per_hour
                        )?)
                        .unwrap_or_default()
                    ),
                }
            }
            LedgerCommand::Import {
                bags,
                ledger,
                params_file,
            } => {
                let p = params_or_default(params_file.as_ref())?;
                for line in lg::import(&bags, &p, &ledger)? {
                    println!("{line}");
                }
            }
        }
        Ok(())
    };
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

fn serve_cmd(a: &ServeArgs) -> ExitCode {
    live_logging();
    let opts = crate::app::serve::ServeOptions {
        address: a.address.clone(),
        port: a.port,
        speed: a.speed,
        play: a.play,
    };
    let r = crate::app::serve::serve(&a.bag, &opts, |s| {
        let secs = s.range.1.saturating_sub(s.range.0) as f64 * 1e-9;
        println!(
            "serving {} ({} messages, {secs:.1} s, {} topics) on ws://{}:{}",
            a.bag.display(),
            s.messages,
            s.topics.len(),
            a.address,
            s.port
        );
        for (t, ty) in &s.topics {
            println!("  {t} [{ty}]");
        }
        // The line above is what scripts wait for.
        use std::io::Write as _;
        let _ = std::io::stdout().flush();
    });
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e @ crate::app::serve::ServeError::Usage(_)) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn report_cmd(a: &ReportArgs) -> ExitCode {
    let dir = a.output_dir.clone().unwrap_or_else(|| {
        let mut s = a.results.as_os_str().to_owned();
        s.push("_report");
        PathBuf::from(s)
    });
    match crate::app::report::report(&a.results, &dir) {
        Ok(s) => {
            println!(
                "wrote {} and {} figures from {} states ({} nominal, {} truth) in {:.2} s",
                s.index.display(),
                s.figures.len(),
                s.states,
                s.nominal,
                s.truth,
                s.elapsed_s
            );
            if s.skipped > 0 {
                eprintln!("warning: {} undecodable message(s) skipped", s.skipped);
            }
            if s.nominal == 0 {
                eprintln!(
                    "note: no /ins_health/nominal in the bag; replay with --with-nominal to \
                     draw the plain nominal filter"
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

fn live_logging() {
    let ros = crate::ros::args::RosArgs::default();
    crate::ros::node::init_logging(&ros);
}

fn play_cmd(a: PlayArgs) -> Result<ExitCode, Box<dyn std::error::Error>> {
    use crate::ros::live::{PlayOptions, play};
    live_logging();
    let opts = PlayOptions {
        rate: if a.fast { 0.0 } else { a.rate },
        max_rate: a.max_rate,
        clock: a.clock,
        clock_hz: a.clock_hz,
        repeat: a.repeat,
        until_s: a.until,
        delay_s: a.delay,
    };
    let s = play(&a.bag, &opts)?;
    for n in &s.notes {
        eprintln!("note: {n}");
    }
    for (t, n) in &s.published {
        println!("{t}: {n}");
    }
    if a.clock {
        println!("/clock: {}", s.clock);
    }
    println!("played in {:.2} s", s.wall_s);
    Ok(ExitCode::SUCCESS)
}

fn record_cmd(a: RecordArgs) -> Result<ExitCode, Box<dyn std::error::Error>> {
    use crate::ros::live::{RecordOptions, record};
    live_logging();
    let mut types = Vec::new();
    for t in &a.types {
        let Some((topic, ty)) = t.split_once('=') else {
            return Err(format!("--type {t}: expected TOPIC=pkg/msg/Type").into());
        };
        types.push((topic.to_string(), ty.to_string()));
    }
    let s = record(&RecordOptions {
        output: a.output,
        topics: a.topics,
        types,
        chunk_size: a.chunk_size,
        flush_s: a.flush,
        duration_s: a.duration,
    })?;
    println!("wrote {}", s.mcap_path.display());
    for (t, n) in &s.messages {
        println!("{t}: {n}");
    }
    Ok(ExitCode::SUCCESS)
}

fn node_cmd(a: NodeArgs) -> Result<ExitCode, Box<dyn std::error::Error>> {
    use crate::ros::args::{RosArgs, split_ros_args};
    use crate::ros::node::{self, LivePipeline, NodeSetup};
    let (own, ros) = split_ros_args(a.args);
    if let Some(first) = own.first() {
        return Err(
            format!("unexpected argument '{first}' (ROS arguments go after --ros-args)").into(),
        );
    }
    let ros_args = RosArgs::parse(&ros, crate::ros::node::NODE_NAME)?;
    node::init_logging(&ros_args);
    let setup = NodeSetup::from_ros_args(ros_args)?;
    let live = LivePipeline::named(&setup.params, setup.ros_args.node_name(node::NODE_NAME))?;
    node::run(setup, move |_| live)?;
    Ok(ExitCode::SUCCESS)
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

fn simulate_cmd(a: &SimulateArgs) -> Result<(), ReplayError> {
    if !(a.hours > 0.0 && a.hours.is_finite()) {
        return Err(ReplayError::Usage(format!(
            "--hours must be a positive number, got {}",
            a.hours
        )));
    }
    let params = a.out.params()?;
    if a.scenario == ScenarioName::Strapdown {
        let mut sim = strapdown::SimConfig::reference();
        sim.duration_s = a.hours * 3600.0;
        sim.seed = a.seed;
        sim.ins_rate_hz = a.ins_rate;
        sim.gnss_rate_hz = a.aid_rate;
        if let Some(v) = a.true_sigma_deg_h {
            sim.imu.gyro_gm_sigma_rad_s = [v * DEG_PER_HOUR; 3];
        }
        if let Some(v) = a.true_tau {
            sim.imu.gyro_gm_tau_s = [v; 3];
        }
        a.strapdown.apply(&mut sim);
        let s = simulate::simulate_strapdown(&simulate::StrapdownOptions {
            sim,
            params,
            output: a.out.bag_output(),
        })?;
        println!(
            "wrote {}: {} INS (velocity, IMU, position), {} aid, {} truth messages",
            s.mcap_path.display(),
            s.ins_messages,
            s.aid_messages,
            s.truth_messages
        );
        return Ok(());
    }
    // The paper's scenarios simulate the same truth; they differ in the nominal model,
    // which is the replay's params file.
    let mut sim = SimConfig::paper(a.hours * 3600.0, a.seed);
    sim.ins_rate = a.ins_rate;
    sim.aid_rate = a.aid_rate;
    if let Some(v) = a.true_sigma_deg_h {
        sim.gyro.sigma = v * DEG_PER_HOUR;
    }
    if let Some(v) = a.true_tau {
        sim.gyro.tau = v;
    }
    let s = simulate::simulate(&SimulateOptions {
        sim,
        params,
        output: a.out.bag_output(),
    })?;
    println!(
        "wrote {}: {} INS, {} aid, {} truth messages",
        s.mcap_path.display(),
        s.ins_messages,
        s.aid_messages,
        s.truth_messages
    );
    Ok(())
}

fn replay_cmd(a: &ReplayArgs) -> Result<(), ReplayError> {
    let fleet =
        a.input.len() > 1 || a.jobs.is_some() || a.input.iter().any(|p| replay::is_fleet_dir(p));
    let params = a.out.params()?;
    let ledger = a.ledger.clone().or_else(|| {
        (!params.io.ledger_path.is_empty()).then(|| PathBuf::from(&params.io.ledger_path))
    });
    if let Some(ledger) = ledger {
        if fleet {
            return Err(ReplayError::Usage(
                "--ledger (ledger_path) takes one bag: use `ins-health ledger import BAGS...`"
                    .into(),
            ));
        }
        return replay_ledger_cmd(a, params, &ledger);
    }
    if fleet {
        return fleet_cmd(a);
    }
    let summary = replay::replay(
        &a.input[0],
        &ReplayOptions {
            params,
            output: a.out.bag_output(),
            progress: std::io::stderr().is_terminal(),
            with_nominal: a.with_nominal,
        },
    )?;
    if a.json {
        // The text summary lists these; with --json they also go to stderr.
        for n in summary.bag_notes.iter().chain(&summary.decode_errors) {
            eprintln!("warning: {n}");
        }
        let text = summary
            .to_json()
            .map_err(|e| ReplayError::Usage(format!("cannot print the summary as JSON: {e}")))?;
        println!("{text}");
    } else {
        print!("{summary}");
    }
    Ok(())
}

fn replay_ledger_cmd(
    a: &ReplayArgs,
    params: Params,
    ledger: &std::path::Path,
) -> Result<(), ReplayError> {
    let opts = ReplayOptions {
        params,
        output: a.out.bag_output(),
        progress: std::io::stderr().is_terminal(),
        with_nominal: a.with_nominal,
    };
    let r = crate::app::ledger::replay_into_ledger(&a.input[0], &opts, ledger).map_err(
        |e| match e {
            crate::app::ledger::LedgerCmdError::Replay(e) => e,
            e => ReplayError::NothingToProcess {
                file: ledger.to_path_buf(),
                reason: e.to_string(),
            },
        },
    )?;
    let unit = |c: &Option<crate::ledger::Combined>| {
        c.as_ref().map(|c| {
            serde_json::json!({
                "tau_w": c.identification.tau, "tau_w_lo": c.identification.tau_lo,
                "tau_w_hi": c.identification.tau_hi, "sigma_w": c.identification.sigma,
                "sigma_w_lo": c.identification.sigma_lo, "sigma_w_hi": c.identification.sigma_hi,
                "q_w": c.identification.q, "q_w_lo": c.identification.q_lo,
                "q_w_hi": c.identification.q_hi, "hours": c.hours, "flights": c.flights,
            })
        })
    };
    let ledger_json = serde_json::json!({
        "path": ledger,
        "flight_id": r.written.as_ref().map(|f| f.flight_id.clone()),
        "prior_flights": r.prior.iter().map(|p| p.as_ref().map_or(0, |p| p.flights)).max(),
        "combined": {"east": unit(&r.combined[0]), "north": unit(&r.combined[1])},
    });
    if a.json {
        for n in r.summary.bag_notes.iter().chain(&r.summary.decode_errors) {
            eprintln!("warning: {n}");
        }
        let text = r
            .summary
            .to_json()
            .map_err(|e| ReplayError::Usage(format!("cannot print the summary as JSON: {e}")))?;
        let mut v: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| ReplayError::Usage(format!("cannot print the summary as JSON: {e}")))?;
        v["ledger"] = ledger_json;
        println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
    } else {
        print!("{}", r.summary);
        println!("ledger {}:", ledger.display());
        match &r.written {
            Some(f) => println!(
                "  flight {} of {} written ({:.2} h)",
                f.flight_id, f.hardware_id, f.aid_hours
            ),
            None => println!("  nothing written (no aid update)"),
        }
        for (k, name) in crate::ledger::CHANNELS.iter().enumerate() {
            if let Some(c) = &r.combined[k] {
                let id = &c.identification;
                println!(
                    "  unit {name}: {} flight(s), {:.2} h: tau_w {:.0} s [{:.0}, {:.0}], sigma_w {:.3} deg/h [{:.3}, {:.3}]",
                    c.flights,
                    c.hours,
                    id.tau,
                    id.tau_lo,
                    id.tau_hi,
                    id.sigma / DEG_PER_HOUR,
                    id.sigma_lo / DEG_PER_HOUR,
                    id.sigma_hi / DEG_PER_HOUR
                );
            }
        }
    }
    Ok(())
}

/// Several bags: replayed on `--jobs` workers; exit code 1 when any bag failed.
fn fleet_cmd(a: &ReplayArgs) -> Result<(), ReplayError> {
    let bags = replay::expand_inputs(&a.input)?;
    let jobs = match a.jobs {
        Some(0) => return Err(ReplayError::Usage("--jobs must be at least 1".into())),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, usize::from),
    };
    let opts = ReplayOptions {
        params: a.out.params()?,
        output: a.out.bag_output(),
        progress: false,
        with_nominal: a.with_nominal,
    };
    let summary = replay::replay_fleet(&bags, &opts, jobs)?;
    if a.json {
        let text = serde_json::to_string_pretty(&replay::fleet_json(&summary))
            .map_err(|e| ReplayError::Usage(format!("cannot print the summary as JSON: {e}")))?;
        println!("{text}");
    } else {
        print!("{summary}");
    }
    match summary.failed() {
        0 => Ok(()),
        n => Err(ReplayError::NothingToProcess {
            file: a.out.output.clone(),
            reason: format!(
                "{n} of {} bag(s) failed (see the summary)",
                summary.items.len()
            ),
        }),
    }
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
    if a.scenario == ScenarioName::Strapdown {
        return evaluate_strapdown(&a, base);
    }
    let make = |seed: u64| {
        let mut s = match a.scenario {
            ScenarioName::Paper | ScenarioName::Strapdown => Scenario::paper(a.hours, seed),
            ScenarioName::Matched => Scenario::matched(a.hours, seed),
        };
        if let Some(b) = &base {
            s.params = crate::params::EstimatorParams {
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

fn evaluate_strapdown(
    a: &EvaluateArgs,
    base: Option<crate::params::EstimatorParams>,
) -> Result<ExitCode, Box<dyn std::error::Error>> {
    use crate::app::evaluate::strapdown::{self as sd, StrapdownScenario};
    use crate::estimation::model::GyroModel;
    let make = |seed: u64| {
        let mut s = StrapdownScenario::reference(a.hours, seed);
        if let Some(b) = &base {
            s.params = b.clone();
        }
        let mut g = s.truth();
        if let Some(v) = a.true_sigma_deg_h {
            g.sigma = v * DEG_PER_HOUR;
        }
        if let Some(v) = a.true_tau {
            g.tau = v;
        }
        s.set_truth(GyroModel { ..g });
        if let Some(v) = a.nominal_sigma_deg_h {
            s.params.sigma_w_nominal = v * DEG_PER_HOUR;
        }
        if let Some(v) = a.nominal_tau {
            s.params.tau_w_nominal = v;
        }
        a.strapdown.apply(&mut s.sim);
        s.inputs.imu = a.imu;
        s
    };
    let probe = make(a.seed);
    probe.params.validate()?;
    probe.sim.validate()?;
    let runs = sd::monte_carlo(make, a.seed, a.runs);
    let summary = sd::summarise(&runs);
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "summary": summary, "runs": runs }))?
        );
    } else {
        println!("{summary}");
    }
    Ok(ExitCode::SUCCESS)
}
