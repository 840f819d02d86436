//! The subcommands' arguments (clap definitions), and the few conversions from them
//! to the options of the layers below.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};

use crate::app::replay::{BagOutput, ReplayError};
use crate::io::bag::{Compression, Layout};
use crate::params::Params;
use crate::sim::strapdown;

#[derive(Debug, Args)]
pub(super) struct LedgerArgs {
    #[command(subcommand)]
    pub(super) command: LedgerCommand,
}

#[derive(Debug, Subcommand)]
pub(super) enum LedgerCommand {
    /// A unit's flights (per-flight and combined tau, sigma, q with their 95 %
    /// intervals, the trend flag); --json: one object (SI units).
    Show {
        /// The unit (its hardware_id).
        hardware_id: String,
        /// Ledger: a SQLite file or a postgresql://user@host:port/db URL.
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
        /// Ledger: a SQLite file or a postgresql://user@host:port/db URL.
        #[arg(long)]
        ledger: PathBuf,
        /// Format.
        #[arg(long, value_enum, default_value = "csv")]
        format: ExportFormat,
        /// Parameters file (ledger_half_life, false_alarms_per_hour).
        #[arg(long)]
        params_file: Option<PathBuf>,
    },
    /// Figures of a unit's history (PNG and SVG per channel: per-flight and combined
    /// tau_w, sigma_w, q_w with 95 % intervals on log axes, the trend statistic
    /// against its threshold) and an index.html, into --output.
    ///
    /// Example: ins-health ledger plot ins --ledger ledger.sqlite --output out/unit_plot
    Plot {
        /// The unit (its hardware_id).
        hardware_id: String,
        /// Ledger: a SQLite file or a postgresql://user@host:port/db URL.
        #[arg(long)]
        ledger: PathBuf,
        /// Output directory (created if missing).
        #[arg(long)]
        output: PathBuf,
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
        /// Ledger: a SQLite file (created if missing) or a postgresql:// URL.
        #[arg(long)]
        ledger: PathBuf,
        /// Parameters file (hardware_id, the estimator's).
        #[arg(long)]
        params_file: Option<PathBuf>,
    },
    /// Copies units' histories from one ledger to another (a SQLite file and a
    /// PostgreSQL server, either way), each flight in one transaction, a flight already
    /// there replaced; then reads them back from --to and compares.
    ///
    /// Example: ins-health ledger copy --from ledger.sqlite --to postgresql://ins@db:5432/fleet
    Copy {
        /// The units (hardware_id) to copy; every unit when none is given.
        hardware_ids: Vec<String>,
        /// Source ledger: a SQLite file or a postgresql:// URL.
        #[arg(long)]
        from: PathBuf,
        /// Destination ledger (created if missing: a file, or the tables in the
        /// server's database).
        #[arg(long)]
        to: PathBuf,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub(super) enum ExportFormat {
    Csv,
    Json,
}

#[derive(Debug, Args)]
pub(super) struct ServeArgs {
    /// The bag: a rosbag2 directory or a `.mcap` file.
    pub(super) bag: PathBuf,
    /// TCP port (0: any free port, printed).
    #[arg(long, default_value_t = 8765)]
    pub(super) port: u16,
    /// Address to listen on (127.0.0.1: this machine only).
    #[arg(long, default_value = "127.0.0.1")]
    pub(super) address: String,
    /// Initial playback speed, factor of real time.
    #[arg(long, default_value_t = 1.0)]
    pub(super) speed: f32,
    /// Start playing at once (else paused at the start until the viewer plays).
    #[arg(long)]
    pub(super) play: bool,
    /// Log level (debug, info, warn, error, fatal; as `--ros-args --log-level`);
    /// RUST_LOG, when set, wins.
    #[arg(long, value_name = "LEVEL")]
    pub(super) log_level: Option<String>,
}

#[derive(Debug, Args)]
pub(super) struct PlayArgs {
    /// Input bag: a rosbag2 directory or a `.mcap` file.
    pub(super) bag: PathBuf,
    /// Speed factor on the recorded timing (0: as fast as --max-rate allows).
    #[arg(long, default_value_t = 1.0)]
    pub(super) rate: f64,
    /// Same as --rate 0.
    #[arg(long)]
    pub(super) fast: bool,
    /// At most this many messages per second (bounds --fast).
    #[arg(long, default_value_t = 2000.0)]
    pub(super) max_rate: f64,
    /// Publish /clock (rosgraph_msgs/msg/Clock) from the log times.
    #[arg(long)]
    pub(super) clock: bool,
    /// /clock rate, Hz of bag time.
    #[arg(long, default_value_t = 100.0)]
    pub(super) clock_hz: f64,
    /// Start again at the end, until killed.
    #[arg(long = "loop")]
    pub(super) repeat: bool,
    /// Play only the first SECONDS of the bag (log time).
    #[arg(long, value_name = "SECONDS")]
    pub(super) until: Option<f64>,
    /// Seconds between start (or, with --wait-for-subscribers, the subscriptions'
    /// matching) and the first message.
    #[arg(long, default_value_t = 2.0)]
    pub(super) delay: f64,
    /// Wait until every played topic has at least N matched subscriptions before the
    /// first message (samples written before a subscription matched never reach it).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub(super) wait_for_subscribers: usize,
    /// Give up waiting for subscribers after SECONDS (exit code 1).
    #[arg(long, value_name = "SECONDS", default_value_t = 30.0)]
    pub(super) wait_timeout: f64,
    /// Play only these topics (default: every topic of the bag).
    #[arg(long, value_name = "TOPIC", num_args = 1..)]
    pub(super) topics: Vec<String>,
    /// Publish every topic reliable (keep last 1000) whatever QoS was recorded: for
    /// reliable subscribers (`-p input_reliability:=reliable`), which match only
    /// reliable publishers and get lost datagrams repaired.
    #[arg(long)]
    pub(super) reliable: bool,
    /// Log level (debug, info, warn, error, fatal; as `--ros-args --log-level`);
    /// RUST_LOG, when set, wins.
    #[arg(long, value_name = "LEVEL")]
    pub(super) log_level: Option<String>,
}

#[derive(Debug, Args)]
pub(super) struct RecordArgs {
    /// Output rosbag2 directory (must not exist).
    #[arg(short = 'o', long)]
    pub(super) output: PathBuf,
    /// Topics to record.
    #[arg(required = true)]
    pub(super) topics: Vec<String>,
    /// TOPIC=pkg/msg/Type (repeatable). Without it, a topic that is not one of ours takes
    /// the type its publishers announce in the DDS graph (waiting up to 5 s for one).
    #[arg(long = "type", value_name = "TOPIC=TYPE")]
    pub(super) types: Vec<String>,
    /// Target uncompressed chunk size, bytes.
    #[arg(long, default_value_t = 1 << 20)]
    pub(super) chunk_size: u64,
    /// Close and flush a chunk at least this often, s.
    #[arg(long, default_value_t = 1.0)]
    pub(super) flush: f64,
    /// Stop by itself after this many seconds.
    #[arg(long)]
    pub(super) duration: Option<f64>,
    /// Subscribe every topic reliable, sensor topics too (they are best effort by
    /// default, as `ros2 bag record` takes them): matches only reliable publishers
    /// (`play --reliable`), and a datagram lost on a loaded machine is sent again.
    #[arg(long)]
    pub(super) reliable: bool,
    /// Log level (debug, info, warn, error, fatal; as `--ros-args --log-level`);
    /// RUST_LOG, when set, wins.
    #[arg(long, value_name = "LEVEL")]
    pub(super) log_level: Option<String>,
}

#[derive(Debug, Args)]
pub(super) struct ReportArgs {
    /// Results bag written by `ins-health replay` (rosbag2 directory or `.mcap`).
    pub(super) results: PathBuf,
    /// Where to write index.html and the figures (created if missing).
    /// Default: RESULTS_report beside the results bag.
    #[arg(long)]
    pub(super) output_dir: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub(super) struct ParamsArgs {
    /// Print the Markdown table instead of YAML.
    #[arg(long)]
    pub(super) markdown: bool,
    /// Start from this parameters file instead of the defaults (YAML output only).
    #[arg(long)]
    pub(super) params_file: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub(super) struct NodeArgs {
    /// `--ros-args ...` (ROS 2 command-line arguments).
    #[arg(
        trailing_var_arg = true,
        allow_hyphen_values = true,
        value_name = "ROS_ARGS"
    )]
    pub(super) args: Vec<String>,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub(super) enum CompressionName {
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
pub(super) struct OutputArgs {
    /// Output: a rosbag2 directory (must not exist), or with --bare a `.mcap` file.
    #[arg(long)]
    pub(super) output: PathBuf,
    /// Parameters file (ROS 2 params YAML, node `ins_health`).
    #[arg(long)]
    pub(super) params_file: Option<PathBuf>,
    /// Chunk compression.
    #[arg(long, value_enum, default_value = "zstd")]
    pub(super) compression: CompressionName,
    /// Write a single `.mcap` file instead of a rosbag2 directory.
    #[arg(long)]
    pub(super) bare: bool,
}

impl OutputArgs {
    pub(super) fn bag_output(&self) -> BagOutput {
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

    pub(super) fn params(&self) -> Result<Params, ReplayError> {
        match &self.params_file {
            Some(f) => Ok(Params::from_yaml_file(f, "ins_health")?),
            None => Ok(Params::default()),
        }
    }
}

#[derive(Debug, Args)]
pub(super) struct SimulateArgs {
    /// Scenario (both have the paper's truth; the nominal model is in the params file).
    #[arg(long, value_enum, default_value = "paper")]
    pub(super) scenario: ScenarioName,
    /// Hours of flight.
    #[arg(long, default_value_t = 1.0)]
    pub(super) hours: f64,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub(super) seed: u64,
    /// INS rate, Hz (the paper's is 50).
    #[arg(long, default_value_t = 50.0)]
    pub(super) ins_rate: f64,
    /// Aid rate, Hz (the paper's is 10).
    #[arg(long, default_value_t = 10.0)]
    pub(super) aid_rate: f64,
    /// True gyro drift SD, deg/h.
    #[arg(long)]
    pub(super) true_sigma_deg_h: Option<f64>,
    /// True gyro drift correlation time, s.
    #[arg(long)]
    pub(super) true_tau: Option<f64>,
    /// First stamp, s since the Unix epoch (default: 1760000000, 2025-10-09). Give each
    /// flight of a unit its own start, so that a ledger orders them as flown.
    #[arg(long)]
    pub(super) start_unix_s: Option<f64>,
    #[command(flatten)]
    pub(super) strapdown: StrapdownArgs,
    #[command(flatten)]
    pub(super) out: OutputArgs,
}

#[derive(Debug, Args)]
pub(super) struct ReplayArgs {
    /// Input bag: a rosbag2 directory or a `.mcap` file. Several bags, or a directory
    /// of bags, replay as a fleet: one bag per worker, the outputs in the --output
    /// directory under each bag's name, one summary line per bag and a total.
    #[arg(required = true, num_args = 1..)]
    pub(super) input: Vec<PathBuf>,
    /// Workers for a fleet of bags (default: the machine's cores); given with one bag,
    /// it makes that a fleet of one (output in the --output directory).
    #[arg(long)]
    pub(super) jobs: Option<usize>,
    #[command(flatten)]
    pub(super) out: OutputArgs,
    /// Print the summary as JSON.
    #[arg(long)]
    pub(super) json: bool,
    /// Also run the plain nominal filter (the paper's M1-M4 with the nominal gyro model)
    /// on the same observations and write its estimates to /ins_health/nominal, for
    /// `ins-health report`.
    #[arg(long)]
    pub(super) with_nominal: bool,
    /// Unit ledger file (overrides ledger_path): the unit hardware_id's earlier
    /// flights are the prior, the flight is written to it (one bag only).
    #[arg(long)]
    pub(super) ledger: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(super) enum ScenarioName {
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
pub(super) struct StrapdownArgs {
    /// Latitude at the start, deg.
    #[arg(long, default_value_t = 55.0)]
    pub(super) latitude_deg: f64,
    /// Heading at the start, deg (clockwise from north; random by seed if absent).
    #[arg(long)]
    pub(super) heading_deg: Option<f64>,
    /// One straight level leg at constant speed instead of the manoeuvring profile.
    #[arg(long)]
    pub(super) straight: bool,
    /// True latency of the GNSS velocity, s.
    #[arg(long, default_value_t = 0.0)]
    pub(super) aid_latency_true: f64,
    /// Probability that a GNSS sample is an outlier (5-20 m/s).
    #[arg(long, default_value_t = 0.0)]
    pub(super) aid_outliers: f64,
}

impl StrapdownArgs {
    pub(super) fn apply(&self, sim: &mut strapdown::SimConfig) {
        sim.profile.lat_rad = self.latitude_deg.to_radians();
        sim.profile.initial_heading = self.heading_deg.map(f64::to_radians);
        sim.profile.straight_and_level = self.straight;
        sim.gnss.latency_s = self.aid_latency_true;
        sim.gnss.outlier_probability = self.aid_outliers;
    }
}

#[derive(Debug, Args)]
pub(super) struct EvaluateArgs {
    /// Scenario.
    #[arg(long, value_enum, default_value = "paper")]
    pub(super) scenario: ScenarioName,
    /// Hours per run.
    #[arg(long, default_value_t = 8.0)]
    pub(super) hours: f64,
    /// Seed of the first run (run i uses seed + i).
    #[arg(long, default_value_t = 1)]
    pub(super) seed: u64,
    /// Monte Carlo runs, spread over all cores.
    #[arg(long, default_value_t = 1)]
    pub(super) runs: usize,
    /// Estimator parameters file (ROS 2 params YAML); the scenario's nominal model
    /// still applies unless --nominal-* is given.
    #[arg(long)]
    pub(super) params_file: Option<PathBuf>,
    /// True gyro drift SD, deg/h.
    #[arg(long)]
    pub(super) true_sigma_deg_h: Option<f64>,
    /// True gyro drift correlation time, s.
    #[arg(long)]
    pub(super) true_tau: Option<f64>,
    /// Nominal gyro drift SD, deg/h.
    #[arg(long)]
    pub(super) nominal_sigma_deg_h: Option<f64>,
    /// Nominal gyro drift correlation time, s.
    #[arg(long)]
    pub(super) nominal_tau: Option<f64>,
    #[command(flatten)]
    pub(super) strapdown: StrapdownArgs,
    /// Strapdown: give the estimator the INS's IMU (attitude, specific force) too.
    #[arg(long)]
    pub(super) imu: bool,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub(super) json: bool,
}
