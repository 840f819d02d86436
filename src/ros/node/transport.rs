//! The node's side of the DDS session: parameters declared for `ros2 param`,
//! subscriptions read as CDR, the publishers of the outputs and of `/rosout`, and the
//! Foxglove live view.

use futures::stream::{LocalBoxStream, StreamExt};
use ros2_client::{Name, NodeOptions, ParameterValue, Publisher, QosProfile, Subscription};

use super::{NodeError, Output};
use crate::io::msgs::{DiagnosticArray, InsHealth};
use crate::params::{Params, RosValue};
use crate::ros::session::{RawCdr, RawSeed, Session};

/// Declares every parameter with its value and descriptor, read-only: `ros2 param
/// list/get/describe/dump` show them all, `ros2 param set` is refused with the reason.
pub(super) fn declare_parameters(mut options: NodeOptions, params: &Params) -> NodeOptions {
    use ros2_client::parameters::{NumericRange, ParameterDescriptor};
    for p in crate::params::ros_parameters(params) {
        // An unset double is declared as a double with no value (rclcpp's statically
        // typed, uninitialised parameter).
        let unset = p.value == RosValue::UnsetDouble;
        let value = match p.value {
            RosValue::Double(x) => ParameterValue::Double(x),
            RosValue::UnsetDouble => ParameterValue::NotSet,
            RosValue::Integer(n) => ParameterValue::Integer(n),
            RosValue::Bool(b) => ParameterValue::Boolean(b),
            RosValue::Str(s) => ParameterValue::String(s),
        };
        let range = match (p.float_range, p.integer_range) {
            (Some((from_value, to_value)), _) => NumericRange::FloatingPointRange {
                from_value,
                to_value,
                step: 0.0,
            },
            (None, Some((from_value, to_value))) => NumericRange::IntegerRange {
                from_value,
                to_value,
                step: 1,
            },
            (None, None) => NumericRange::NotSpecified,
        };
        let descriptor = ParameterDescriptor {
            name: p.key.to_owned(),
            param_type: if unset {
                ParameterValue::Double(0.0).to_parameter_type()
            } else {
                value.to_parameter_type()
            },
            description: p.description,
            additional_constraints: p.constraints,
            read_only: true,
            dynamic_typing: false,
            range,
        };
        options = options.declare_parameter_with_descriptor(descriptor, value);
    }
    options
}

/// A subscription of any message type, read as CDR with its encapsulation header.
pub(super) trait CdrSource {
    fn cdr_stream(&self) -> LocalBoxStream<'_, Vec<u8>>;
}

/// The node subscribes by type name and reads the serialized body as it came
/// ([`RawCdr::into_cdr`]): the pipeline decodes it (`io::convert`), so the node knows
/// no input message type and a new one is a change of the parameters and the
/// converters only.
impl CdrSource for Subscription<RawCdr> {
    fn cdr_stream(&self) -> LocalBoxStream<'_, Vec<u8>> {
        self.async_stream_seed(RawSeed)
            .map(|r| match r {
                Ok((m, _info)) => m.into_cdr(),
                Err(e) => {
                    tracing::debug!("received a sample that could not be read: {e:?}");
                    Vec::new()
                }
            })
            .boxed_local()
    }
}

/// A subscription to `name` of the ROS type `type_name` (`"geometry_msgs/msg/TwistStamped"`),
/// read as raw CDR.
pub(super) fn subscribe(
    session: &mut Session,
    name: &Name,
    type_name: &str,
    qos: &QosProfile,
) -> Result<Box<dyn CdrSource>, NodeError> {
    Ok(Box::new(session.raw_reader(name, type_name, qos)?))
}

pub(super) struct Outputs {
    pub(super) state: Publisher<InsHealth>,
    pub(super) diagnostics: Publisher<DiagnosticArray>,
}

impl Outputs {
    pub(super) async fn publish(&self, outputs: Vec<Output>) {
        for o in outputs {
            let r = match o {
                Output::State(m) => self
                    .state
                    .async_publish(*m)
                    .await
                    .map_err(|e| e.to_string()),
                Output::Diagnostics(m) => self
                    .diagnostics
                    .async_publish(m)
                    .await
                    .map_err(|e| e.to_string()),
                // Logged by the pipeline (`LivePipeline`); nothing to publish.
                Output::Event(_) | Output::DecodeError { .. } => Ok(()),
            };
            if let Err(e) = r {
                tracing::warn!("publish failed: {e}");
            }
        }
    }
}

/// The node's `/rosout` writer and logger name, publishing the queued records.
pub(super) struct Rosout {
    pub(super) writer: std::sync::Arc<Option<Publisher<ros2_client::log::Log>>>,
    pub(super) name: String,
}

impl Rosout {
    /// Publishes what `tracing` queued since the last call (every [`TICK`](super::TICK)).
    pub(super) fn publish(&self) {
        let Some(w) = self.writer.as_ref() else {
            return;
        };
        for r in crate::ros::rosout::take() {
            let log = ros2_client::log::Log {
                stamp: ros2_client::builtin_interfaces::Time::from_nanos(r.stamp_ns),
                level: r.level,
                name: r.logger(&self.name),
                msg: r.msg,
                file: r.file,
                function: String::new(),
                line: r.line,
            };
            // Not logged through tracing: it would queue another record.
            if let Err(e) = w.publish(log) {
                eprintln!("rosout: publish failed: {e}");
            }
        }
    }
}

/// The Foxglove live view of `params` (`None` when `foxglove_port` is 0).
pub(super) fn start_view(
    params: &Params,
    inputs: &[(String, &'static str)],
    state: &str,
    diagnostics: &str,
) -> Result<Option<crate::ros::foxglove::LiveView>, NodeError> {
    let io = &params.io;
    if io.foxglove_port == 0 {
        return Ok(None);
    }
    let port = u16::try_from(io.foxglove_port).map_err(|_| {
        NodeError::Foxglove(format!(
            "foxglove_port {} is not a TCP port",
            io.foxglove_port
        ))
    })?;
    let view = crate::ros::foxglove::LiveView::start(
        &io.foxglove_address,
        port,
        inputs,
        state,
        diagnostics,
    )
    .map_err(|e| NodeError::Foxglove(e.to_string()))?;
    tracing::info!(
        "Foxglove live view on ws://{}:{}",
        io.foxglove_address,
        view.port()
    );
    Ok(Some(view))
}
