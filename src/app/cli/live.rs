//! The subcommands on the network: `node` (the live ROS 2 node), `play` and `record`
//! over DDS, `serve` (a bag to Foxglove).

use std::process::ExitCode;

use super::UsageError;
use super::args::{NodeArgs, PlayArgs, RecordArgs, ServeArgs};

pub(super) fn serve_cmd(a: &ServeArgs) -> ExitCode {
    if let Err(e) = live_logging(a.log_level.as_deref()) {
        eprintln!("error: {e}");
        return ExitCode::from(super::exit::USAGE);
    }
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

/// `tracing` as the node sets it up: RUST_LOG, else `--log-level`, else info.
fn live_logging(level: Option<&str>) -> Result<(), UsageError> {
    let ros = match level {
        Some(l) => crate::ros::args::RosArgs::parse(&["--log-level", l], "ins_health")
            .map_err(|e| UsageError(format!("--log-level: {e}")))?,
        None => crate::ros::args::RosArgs::default(),
    };
    crate::ros::node::init_logging(&ros);
    Ok(())
}

pub(super) fn play_cmd(a: PlayArgs) -> Result<ExitCode, Box<dyn std::error::Error>> {
    use crate::ros::live::{PlayOptions, play};
    live_logging(a.log_level.as_deref())?;
    let opts = PlayOptions {
        rate: if a.fast { 0.0 } else { a.rate },
        max_rate: a.max_rate,
        clock: a.clock,
        clock_hz: a.clock_hz,
        repeat: a.repeat,
        until_s: a.until,
        delay_s: a.delay,
        wait_subscribers: a.wait_for_subscribers,
        wait_timeout_s: a.wait_timeout,
        topics: a.topics,
        reliable: a.reliable,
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

pub(super) fn record_cmd(a: RecordArgs) -> Result<ExitCode, Box<dyn std::error::Error>> {
    use crate::ros::live::{RecordOptions, record};
    live_logging(a.log_level.as_deref())?;
    let mut types = Vec::new();
    for t in &a.types {
        let Some((topic, ty)) = t.split_once('=') else {
            return Err(UsageError(format!("--type {t}: expected TOPIC=pkg/msg/Type")).into());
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
        reliable: a.reliable,
    })?;
    println!("wrote {}", s.mcap_path.display());
    for (t, n) in &s.messages {
        println!("{t}: {n}");
    }
    Ok(ExitCode::SUCCESS)
}

pub(super) fn node_cmd(a: NodeArgs) -> Result<ExitCode, Box<dyn std::error::Error>> {
    use crate::ros::args::{RosArgs, split_ros_args};
    use crate::ros::node::{self, LivePipeline, NodeSetup};
    let (own, ros) = split_ros_args(a.args);
    if let Some(first) = own.first() {
        return Err(UsageError(format!(
            "unexpected argument '{first}' (ROS arguments go after --ros-args)"
        ))
        .into());
    }
    let ros_args = RosArgs::parse(&ros, crate::ros::node::NODE_NAME)?;
    node::init_logging(&ros_args);
    let setup = NodeSetup::from_ros_args(ros_args)?;
    let live = LivePipeline::named(&setup.params, setup.ros_args.node_name(node::NODE_NAME))?;
    node::run(setup, move |_| live)?;
    Ok(ExitCode::SUCCESS)
}
