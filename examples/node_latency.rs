//! End-to-end latency and resource use of `ins-health node` on loopback: publishes
//! TwistStamped INS at 100 Hz and aid at 10 Hz (INS and aid stamps aligned), receives
//! `/ins_health/state`, and takes latency = receipt of the state stamped like an aid
//! sample - publication of that aid sample. Samples the node's CPU time and RSS from
//! `/proc`. Run inside a network namespace (only `lo`), as root:
//!
//! ```text
//! ip netns add insh-perf && ip netns exec insh-perf ip link set lo up
//! ip netns exec insh-perf target/release/examples/node_latency target/release/ins-health 60
//! ip netns del insh-perf
//! ```

use std::collections::HashMap;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ins_health::msgs::{Header, InsHealth, RosMsg, Time, Twist, TwistStamped, Vector3};
use ins_health::ros::discovery::DiscoveryConfig;
use ins_health::ros::message_type_name;
use ros2_client::{Context, Name, NodeName, NodeOptions, QosProfile};

fn proc_stat(pid: u32) -> Option<(u64, u64)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let rss_kb = status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    Some((ticks, rss_kb))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let bin = args
        .next()
        .ok_or("usage: node_latency INS_HEALTH_BIN [SECONDS]")?;
    let secs: f64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(60.0);
    let domain = 61u16;
    let node = Command::new(&bin)
        .args(["node"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .env("RUST_LOG", "info")
        .env("NO_COLOR", "1")
        .spawn()?;
    let pid = node.id();
    let discovery = DiscoveryConfig {
        domain_id: domain,
        ..DiscoveryConfig::default()
    };
    let context = Context::from_domain_participant(discovery.participant_builder().build()?)?;
    let mut n = context
        .new_node(
            NodeName::new("/", "node_latency")?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(|e| format!("{e:?}"))?;
    let sensor = QosProfile::subscription_default();
    let reliable = QosProfile::publisher_default();
    let ty = message_type_name(TwistStamped::TYPE_NAME);
    let ins_t = n.create_topic(&Name::parse("/ins/velocity")?, ty.clone(), &sensor)?;
    let aid_t = n.create_topic(&Name::parse("/aid/velocity")?, ty, &sensor)?;
    let ins_p = n.create_publisher::<TwistStamped>(&ins_t, Some(sensor.clone()))?;
    let aid_p = n.create_publisher::<TwistStamped>(&aid_t, Some(sensor))?;
    let st = n.create_topic(
        &Name::parse("/ins_health/state")?,
        message_type_name(InsHealth::TYPE_NAME),
        &reliable,
    )?;
    let state = n.create_subscription::<InsHealth>(&st, Some(reliable))?;
    std::thread::sleep(Duration::from_secs(3));

    let tw = |t: i64| TwistStamped {
        header: Header {
            stamp: Time::from_nanos(t),
            frame_id: "enu".into(),
        },
        twist: Twist {
            linear: Vector3 {
                x: 0.1,
                y: 0.2,
                z: 0.0,
            },
            angular: Vector3::default(),
        },
    };
    let t0 = 1_760_000_000_000_000_000_i64;
    let start = Instant::now();
    let mut sent: HashMap<i64, (Instant, i64)> = HashMap::new();
    let mut lat_us: Vec<f64> = Vec::new();
    // The same, to the time RustDDS here received the state (no reader wake-up, no
    // polling delay of this loop), and to the time the node wrote it (source stamp).
    let mut dds_us: Vec<f64> = Vec::new();
    let mut written_us: Vec<f64> = Vec::new();
    let wall_ns = || {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
    };
    let mut rss_max = 0u64;
    let mut rss_samples = Vec::new();
    let (cpu0, _) = proc_stat(pid).ok_or("no /proc for the node")?;
    let cpu_start = Instant::now();
    let mut k: i64 = 0;
    let total = (secs * 100.0) as i64;
    while k < total {
        let due = start + Duration::from_millis(10 * k as u64);
        while Instant::now() < due {
            while let Some((m, info)) = state.take()? {
                if let Some((s, w)) = sent.remove(&m.header.stamp.as_nanos()) {
                    lat_us.push(s.elapsed().as_secs_f64() * 1e6);
                    if let Some(r) = info.received_timestamp() {
                        dds_us.push((r.to_nanos() - w) as f64 / 1e3);
                    }
                    if let Some(r) = info.source_timestamp() {
                        written_us.push((r.to_nanos() - w) as f64 / 1e3);
                    }
                }
            }
            std::thread::sleep(Duration::from_micros(100));
        }
        let t = t0 + k * 10_000_000;
        ins_p.publish(tw(t))?;
        if k % 10 == 0 {
            aid_p.publish(tw(t))?;
            sent.insert(t, (Instant::now(), wall_ns()));
        }
        if k % 100 == 0
            && let Some((_, rss)) = proc_stat(pid)
        {
            rss_max = rss_max.max(rss);
            rss_samples.push(rss);
        }
        k += 1;
    }
    std::thread::sleep(Duration::from_millis(200));
    while let Some((m, _)) = state.take()? {
        if let Some((s, _)) = sent.remove(&m.header.stamp.as_nanos()) {
            lat_us.push(s.elapsed().as_secs_f64() * 1e6);
        }
    }
    let (cpu1, _) = proc_stat(pid).ok_or("no /proc for the node")?;
    let wall = cpu_start.elapsed().as_secs_f64();
    let _ = Command::new("kill")
        .args(["-TERM", &pid.to_string()])
        .status();
    let out = node.wait_with_output()?;
    let log = String::from_utf8_lossy(&out.stderr);
    let q = |v: &mut Vec<f64>, p: f64| {
        v.sort_by(f64::total_cmp);
        v.get(((v.len() as f64 - 1.0) * p).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    let hz = 100.0; // USER_HZ
    println!(
        "run {secs} s: {} aid samples matched, {} unmatched",
        lat_us.len(),
        sent.len()
    );
    for (what, v) in [
        ("aid published -> state taken here", &mut lat_us),
        ("aid published -> state received by DDS here", &mut dds_us),
        (
            "aid published -> state written by the node",
            &mut written_us,
        ),
    ] {
        println!(
            "latency {what}: p50 {:.0} us, p99 {:.0} us, max {:.0} us",
            q(v, 0.5),
            q(v, 0.99),
            q(v, 1.0)
        );
    }
    for line in log.lines().filter(|l| l.contains("in the node")) {
        println!(
            "node: {}",
            line.split("ins_health::node: ").last().unwrap_or(line)
        );
    }
    println!(
        "node CPU {:.2} % of a core; RSS first {} kB, last {} kB, max {} kB",
        (cpu1 - cpu0) as f64 / hz / wall * 100.0,
        rss_samples.first().copied().unwrap_or(0),
        rss_samples.last().copied().unwrap_or(0),
        rss_max
    );
    Ok(())
}
