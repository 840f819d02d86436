//! End to end over DDS on loopback: starts `ins-health node`, publishes TwistStamped INS
//! and aid velocities from a RustDDS participant in the test, and receives InsHealth
//! and DiagnosticArray; then SIGTERM must end the node with status 0 within 1 s.
//!
//! Both participants are restricted to 127.0.0.1 (`ROS_AUTOMATIC_DISCOVERY_RANGE=
//! LOCALHOST`, RustDDS `with_only_networks`). Ignored by default because it opens UDP
//! sockets; run it inside a network namespace:
//!
//! ```text
//! ip netns add insh-test && ip netns exec insh-test ip link set lo up
//! ip netns exec insh-test cargo test --test node_loopback -- --ignored
//! ```

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use ins_health::msgs::{
    DiagnosticArray, Header, InsHealth, RosMsg, Time, Twist, TwistStamped, Vector3,
};
use ins_health::ros::discovery::{DiscoveryConfig, DiscoveryRange};
use ins_health::ros::message_type_name;
use ros2_client::{Context, Name, NodeName, NodeOptions, QosProfile};

struct Reap(Child);

impl Drop for Reap {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(0))
}

fn twist(stamp_ns: i64, vx: f64, vy: f64) -> TwistStamped {
    TwistStamped {
        header: Header {
            stamp: Time::from_nanos(stamp_ns),
            frame_id: "enu".into(),
        },
        twist: Twist {
            linear: Vector3 {
                x: vx,
                y: vy,
                z: 0.0,
            },
            angular: Vector3::default(),
        },
    }
}

#[test]
#[ignore = "opens UDP sockets on loopback; run in a network namespace (see the file doc)"]
fn dds_node_publishes_health_over_loopback() -> Result<(), Box<dyn std::error::Error>> {
    let domain = 100 + u16::try_from(std::process::id() % 100)?;
    let child = Command::new(env!("CARGO_BIN_EXE_ins-health"))
        // The product's default (coupled) model on the two velocity topics needs the
        // site's latitude, as a user with no INS position gives it.
        .args(["node", "--ros-args", "-p", "aid_timeout:=5.0"])
        .args(["-p", "site_latitude_deg:=45.0"])
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env_remove("ROS_LOCALHOST_ONLY")
        .stdin(Stdio::null())
        .spawn()?;
    let mut child = Reap(child);

    let discovery = DiscoveryConfig {
        domain_id: domain,
        range: DiscoveryRange::Localhost,
        ..DiscoveryConfig::default()
    };
    assert_eq!(
        discovery.only_networks(),
        Some(vec![std::net::IpAddr::from([127, 0, 0, 1])])
    );
    let context = Context::from_domain_participant(discovery.participant_builder().build()?)?;
    let mut node = context
        .new_node(
            NodeName::new("/", "node_loopback_test")?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(|e| format!("{e:?}"))?;
    let sensor = QosProfile::subscription_default();
    let reliable = QosProfile::publisher_default();
    let ty = message_type_name(TwistStamped::TYPE_NAME);
    let ins_topic = node.create_topic(&Name::parse("/ins/velocity")?, ty.clone(), &sensor)?;
    let aid_topic = node.create_topic(&Name::parse("/aid/velocity")?, ty, &sensor)?;
    let ins_pub = node.create_publisher::<TwistStamped>(&ins_topic, Some(sensor.clone()))?;
    let aid_pub = node.create_publisher::<TwistStamped>(&aid_topic, Some(sensor.clone()))?;
    let state_topic = node.create_topic(
        &Name::parse("/ins_health/state")?,
        message_type_name(InsHealth::TYPE_NAME),
        &reliable,
    )?;
    let diag_topic = node.create_topic(
        &Name::parse("/diagnostics")?,
        message_type_name(DiagnosticArray::TYPE_NAME),
        &reliable,
    )?;
    let state_sub = node.create_subscription::<InsHealth>(&state_topic, Some(reliable.clone()))?;
    let diag_sub = node.create_subscription::<DiagnosticArray>(&diag_topic, Some(reliable))?;

    let start = Instant::now();
    let mut states = 0usize;
    let mut diags = 0usize;
    let mut k = 0u64;
    while start.elapsed() < Duration::from_secs(30) && (states < 3 || diags < 3) {
        let t = now_ns();
        ins_pub.publish(twist(t, 1.0, 2.0))?;
        if k.is_multiple_of(5) {
            aid_pub.publish(twist(t, 1.0, 2.0))?;
        }
        k += 1;
        while let Some((m, _)) = state_sub.take()? {
            states += 1;
            assert!(m.level <= InsHealth::STALE);
        }
        while let Some((m, _)) = diag_sub.take()? {
            diags += 1;
            assert!(!m.status.is_empty());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(states >= 3, "received {states} InsHealth messages in 30 s");
    assert!(
        diags >= 1,
        "received {diags} DiagnosticArray messages in 30 s"
    );

    let pid = child.0.id().to_string();
    let signalled = Instant::now();
    let status = Command::new("kill").args(["-TERM", &pid]).status()?;
    assert!(status.success());
    let mut final_seen = false;
    let exit = loop {
        while let Some((m, _)) = diag_sub.take()? {
            final_seen |= m.status.iter().any(|s| s.message.contains("shutting down"));
        }
        if let Some(s) = child.0.try_wait()? {
            break s;
        }
        assert!(
            signalled.elapsed() < Duration::from_secs(1),
            "node still running 1 s after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(5));
    };
    assert!(exit.success(), "node exited with {exit}");
    while let Some((m, _)) = diag_sub.take()? {
        final_seen |= m.status.iter().any(|s| s.message.contains("shutting down"));
    }
    assert!(final_seen, "no final diagnostics after SIGTERM");
    Ok(())
}
