//! What the node needs before it starts: the parameters from the ROS arguments
//! (`--params-file`, `-p`), the discovery environment, and logging.

use super::{NODE_NAME, NodeError};
use crate::params::Params;
use crate::ros::args::{ParamSource, RosArgs};
use crate::ros::discovery::DiscoveryConfig;

/// Everything the node needs to start.
#[derive(Debug, Clone)]
pub(crate) struct NodeSetup {
    /// Parameters (files, then `-p`, validated).
    pub params: Params,
    /// ROS arguments (names, remaps).
    pub ros_args: RosArgs,
    /// Discovery settings.
    pub discovery: DiscoveryConfig,
}

impl NodeSetup {
    /// Builds the setup from ROS arguments and the process environment: loads every
    /// `--params-file` in order for the node's fully qualified name, then applies each
    /// `-p`, then validates.
    ///
    /// # Errors
    /// [`NodeError::Params`] or [`NodeError::Discovery`].
    pub(crate) fn from_ros_args(ros_args: RosArgs) -> Result<NodeSetup, NodeError> {
        let params = load_params(&ros_args)?;
        params.require_latitude()?;
        let discovery = DiscoveryConfig::from_env()?;
        Ok(NodeSetup {
            params,
            ros_args,
            discovery,
        })
    }
}

/// Parameters from the ROS arguments: defaults, then each `--params-file` and `-p` that
/// applies to the node, in command-line order.
///
/// # Errors
/// [`NodeError::Params`] naming the file or `-p` at fault.
pub(crate) fn load_params(ros_args: &RosArgs) -> Result<Params, NodeError> {
    let fqn = ros_args.node_fqn(NODE_NAME);
    let mut params = Params::default();
    for source in ros_args.param_sources(&fqn) {
        match source {
            ParamSource::File(f) => params.apply_yaml_file(f, &fqn)?,
            ParamSource::Override { name, value, .. } => {
                params.apply_override(name, value, "-p")?;
            }
        }
    }
    params.validate()?;
    Ok(params)
}

/// Sets up `tracing` with RustDDS's `log` records bridged in. The filter is `RUST_LOG`
/// when set, else the `--log-level` settings, else `info`; unless the filter names them,
/// RustDDS is held at `error` (it warns about every same-host reader proxy it cannot
/// route to yet; its spurious `leave_multicast_group` error at shutdown is dropped) and
/// ros2-client at `warn`.
pub(crate) fn init_logging(ros_args: &RosArgs) {
    use tracing_subscriber::EnvFilter;
    let base = std::env::var("RUST_LOG")
        .ok()
        .filter(|s| !s.trim().is_empty())
        .or_else(|| ros_args.log_filter())
        .unwrap_or_else(|| "info".into());
    let mut directives = Vec::new();
    // RustDDS 0.15 leaves the multicast group when a UDP listener drops even if it never
    // joined one (loopback only: no multicast), and logs the failure at error level at
    // every clean shutdown; that `error!` is the only one in its module, whose warnings
    // are held back anyway, so the module is silenced unless the filter names RustDDS.
    for (target, level, unless) in [
        ("rustdds", "error", "rustdds"),
        ("rustdds::network::udp_listener", "off", "rustdds"),
        ("ros2_client", "warn", "ros2_client"),
        (
            "ros2_client::distributions",
            "error",
            "ros2_client::distributions",
        ),
    ] {
        if !base.contains(unless) {
            directives.push(format!("{target}={level}"));
        }
    }
    directives.push(base);
    let filter = EnvFilter::try_new(directives.join(","))
        .unwrap_or_else(|_| EnvFilter::new("info,rustdds=warn,ros2_client=warn"));
    // A second call (tests) keeps the first subscriber.
    // Colours only on a terminal: journald, log files and pipes get plain text.
    use tracing_subscriber::{layer::SubscriberExt, util::SubscriberInitExt};
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()));
    // The same filter for stderr and /rosout (which keeps INFO and above of it).
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(fmt)
        .with(crate::ros::rosout::RosoutLayer)
        .try_init();
}
