//! The harness of the DDS tests that run every participant inside a network namespace
//! of their own (nothing but `lo`: no traffic can leave the machine).

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A network namespace with only `lo` up, deleted on drop.
pub struct Netns(String);

impl Netns {
    /// Creates the namespace `name` (a stale one of that name is deleted first).
    ///
    /// # Errors
    /// When `ip netns add` or `ip link set lo up` fails (not root, no iproute2).
    pub fn new(name: &str) -> Result<Netns, String> {
        let ok = |c: &mut Command| c.status().map(|s| s.success()).unwrap_or(false);
        let _ = Command::new("ip")
            .args(["netns", "del", name])
            .stderr(Stdio::null())
            .status();
        if !ok(Command::new("ip").args(["netns", "add", name])) {
            return Err(format!("ip netns add {name} failed"));
        }
        let ns = Netns(name.to_string());
        if !ok(Command::new("ip").args(["netns", "exec", name, "ip", "link", "set", "lo", "up"])) {
            return Err("ip link set lo up failed".into());
        }
        Ok(ns)
    }

    /// `ip netns exec NAME program`, with DDS discovery restricted to this host.
    pub fn exec(&self, program: &str) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.0, program])
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .env_remove("ROS_LOCALHOST_ONLY");
        c
    }
}

impl Netns {
    /// [`Netns::exec`] of a ROS participant: on ROS domain `domain`, in the crate root,
    /// with no stdin.
    pub fn ros(&self, program: &str, domain: u16) -> Command {
        let mut c = self.exec(program);
        c.env("ROS_DOMAIN_ID", domain.to_string())
            .current_dir(super::root())
            .stdin(Stdio::null());
        c
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = Command::new("ip").args(["netns", "del", &self.0]).status();
    }
}

/// A child process killed and reaped on drop (a failing test leaves no process behind).
pub struct Reap(pub Child);

impl Reap {
    /// Waits for a successful exit, at most `within`.
    ///
    /// # Errors
    /// The exit status when it is not success, or a time-out.
    pub fn wait(&mut self, within: Duration) -> Result<(), String> {
        let t = Instant::now();
        loop {
            match self.0.try_wait() {
                Ok(Some(s)) if s.success() => return Ok(()),
                Ok(Some(s)) => return Err(format!("exited with {s}")),
                Ok(None) if t.elapsed() > within => return Err("timed out".into()),
                Ok(None) => std::thread::sleep(Duration::from_millis(20)),
                Err(e) => return Err(e.to_string()),
            }
        }
    }

    /// SIGTERM, then [`Reap::wait`]: the child must stop cleanly within `within`.
    ///
    /// # Errors
    /// As [`Reap::wait`].
    pub fn term(&mut self, within: Duration) -> Result<(), String> {
        let pid = self.0.id().to_string();
        let _ = Command::new("kill").args(["-TERM", &pid]).status();
        self.wait(within)
    }
}

impl Drop for Reap {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Whether the test runs as root (needed for `ip netns add`).
pub fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .map(|l| l.split_whitespace().nth(2) == Some("0"))
        })
        .unwrap_or(false)
}

/// The replay's states for the messages of `bag` with log time within `seconds` of
/// the first, as `ins-health replay` computes them (log time given with each message).
pub fn replay_states(
    bag: &std::path::Path,
    params: &ins_health::params::Params,
    seconds: f64,
) -> Vec<ins_health::msgs::InsHealth> {
    let reader = ins_health::bag::BagReader::open(bag).expect("input bag");
    let mut p = ins_health::pipeline::Pipeline::new(params).expect("params");
    let first = reader.messages().first().map_or(0, |m| m.log_time);
    let limit = first.saturating_add((seconds * 1e9) as u64);
    let mut out = Vec::new();
    for m in reader.messages() {
        if m.log_time > limit {
            break;
        }
        for o in p.on_message(&m.topic, m.log_time as i64, &m.data) {
            if let ins_health::pipeline::Output::State(h) = o {
                out.push(*h);
            }
        }
    }
    out
}
