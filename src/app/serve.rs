//! `ins-health serve BAG`: a results bag (or any ROS 2 MCAP bag) in Foxglove with no ROS,
//! through the same Foxglove WebSocket server as the node's live view, with playback
//! control: play, pause, seek and speed from the Foxglove app's timeline.
//!
//! Every topic of the bag is a channel with the bag's own `ros2msg` schema and `cdr`
//! messages (the recorded bytes); the log time of a message is its recorded log time.
//! The server advertises the bag's time range and the `Time` capability, and publishes
//! its playback time ([`TIME_PERIOD`]) as it goes.
//!
//! The bag is read into memory ([`BagReader::open_recover`]: a damaged bag serves what
//! is readable); a 1 h results bag of ours is some 30 MB.

use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use foxglove::websocket::{
    Capability, PlaybackCommand, PlaybackControlRequest, PlaybackState, PlaybackStatus,
    ServerListener,
};
use foxglove::{Context, PartialMetadata, RawChannel, WebSocketServer};

use crate::io::bag::{BagError, BagMessage, BagReader};
use crate::ros::foxglove::{CLIENT_BACKLOG, ViewError, ros2_channel};

/// How often the playback advances and the server time is published (wall time).
pub const TIME_PERIOD: Duration = Duration::from_millis(20);

/// Errors of `serve`.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The bag cannot be read.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// A channel or the server.
    #[error(transparent)]
    View(#[from] ViewError),
    /// The bag holds no message.
    #[error("{0}: no message to serve")]
    Empty(String),
    /// Bad options.
    #[error("{0}")]
    Usage(String),
    /// The runtime or the signal handlers.
    #[error("runtime: {0}")]
    Runtime(#[from] std::io::Error),
}

/// How to serve.
#[derive(Debug, Clone, PartialEq)]
pub struct ServeOptions {
    /// Address to listen on.
    pub address: String,
    /// TCP port (0: any free port).
    pub port: u16,
    /// Initial playback speed, factor of real time (> 0).
    pub speed: f32,
    /// Start playing at once (else paused at the start until a client plays).
    pub play: bool,
}

impl Default for ServeOptions {
    fn default() -> Self {
        ServeOptions {
            address: "127.0.0.1".into(),
            port: 8765,
            speed: 1.0,
            play: false,
        }
    }
}

/// The playback position and mode, shared by the control callback and the player.
#[derive(Debug)]
struct Player {
    /// Next message to send.
    cursor: usize,
    status: PlaybackStatus,
    speed: f32,
    /// Bag time at `anchor_wall`, ns.
    anchor_bag: u64,
    anchor_wall: Instant,
    /// Current playback time, ns.
    current: u64,
    start: u64,
    end: u64,
}

impl Player {
    fn seek(&mut self, messages: &[BagMessage], t: u64) {
        let t = t.clamp(self.start, self.end);
        self.cursor = messages.partition_point(|m| m.log_time < t);
        self.current = t;
    }

    fn state(&self, did_seek: bool) -> PlaybackState {
        PlaybackState {
            status: self.status,
            current_time: self.current,
            playback_speed: self.speed,
            did_seek,
            request_id: None,
        }
    }

    /// Applies a control request (the SDK broadcasts the returned state).
    fn control(&mut self, messages: &[BagMessage], req: &PlaybackControlRequest) -> PlaybackState {
        let mut did_seek = false;
        if let Some(t) = req.seek_time {
            self.seek(messages, t);
            did_seek = true;
        }
        if req.playback_speed.is_finite() && req.playback_speed > 0.0 {
            self.speed = req.playback_speed;
        }
        match req.playback_command {
            PlaybackCommand::Play => {
                if self.cursor >= messages.len() && !did_seek {
                    // Play at the end starts again.
                    self.seek(messages, self.start);
                    did_seek = true;
                }
                self.status = PlaybackStatus::Playing;
            }
            PlaybackCommand::Pause => self.status = PlaybackStatus::Paused,
        }
        self.anchor_bag = self.current;
        self.anchor_wall = Instant::now();
        self.state(did_seek)
    }
}

/// The player, also after a panic elsewhere (its state is always consistent).
fn lock(p: &Mutex<Player>) -> MutexGuard<'_, Player> {
    p.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

struct Listener {
    player: Arc<Mutex<Player>>,
    messages: Arc<Vec<BagMessage>>,
}

impl ServerListener for Listener {
    fn on_playback_control_request(&self, req: PlaybackControlRequest) -> Option<PlaybackState> {
        Some(lock(&self.player).control(&self.messages, &req))
    }
}

/// What `serve` serves, for the caller to print.
#[derive(Debug, Clone, PartialEq)]
pub struct Serving {
    /// Port the server listens on.
    pub port: u16,
    /// Topics served (name, type).
    pub topics: Vec<(String, String)>,
    /// Messages.
    pub messages: usize,
    /// First and last log time, ns.
    pub range: (u64, u64),
}

/// Serves `bag` until SIGINT/SIGTERM; `ready` is called once the server listens.
///
/// # Errors
/// [`ServeError`] if the bag cannot be read or is empty, or the server cannot start.
pub fn serve(
    bag: &Path,
    opts: &ServeOptions,
    ready: impl FnOnce(&Serving),
) -> Result<(), ServeError> {
    if !(opts.speed.is_finite() && opts.speed > 0.0) {
        return Err(ServeError::Usage(format!(
            "--speed must be > 0, got {}",
            opts.speed
        )));
    }
    let reader = BagReader::open_recover(bag)?;
    for d in reader.damage() {
        tracing::warn!("{d}");
    }
    let ctx = Context::new();
    let mut channels: HashMap<String, Arc<RawChannel>> = HashMap::new();
    let mut topics = Vec::new();
    for t in reader.topics() {
        let c = ros2_channel(&ctx, &t.name, &t.type_name, Some(&t.schema_text))?;
        channels.insert(t.name.clone(), c);
        topics.push((t.name.clone(), t.type_name.clone()));
    }
    let messages = Arc::new(reader.into_messages());
    let (Some(first), Some(last)) = (messages.first(), messages.last()) else {
        return Err(ServeError::Empty(bag.display().to_string()));
    };
    let (start, end) = (first.log_time, last.log_time);
    let player = Arc::new(Mutex::new(Player {
        cursor: 0,
        status: if opts.play {
            PlaybackStatus::Playing
        } else {
            PlaybackStatus::Paused
        },
        speed: opts.speed,
        anchor_bag: start,
        anchor_wall: Instant::now(),
        current: start,
        start,
        end,
    }));
    let server = WebSocketServer::new()
        .name("ins-health serve")
        .bind(opts.address.clone(), opts.port)
        .capabilities([Capability::Time])
        .playback_time_range(start, end)
        .message_backlog_size(CLIENT_BACKLOG)
        .listener(Arc::new(Listener {
            player: Arc::clone(&player),
            messages: Arc::clone(&messages),
        }))
        .context(&ctx);

    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    rt.block_on(async move {
        use tokio::signal::unix::{SignalKind, signal};
        let mut sigint = signal(SignalKind::interrupt())?;
        let mut sigterm = signal(SignalKind::terminate())?;
        let handle = server.start().await.map_err(|e| ViewError::Start {
            address: opts.address.clone(),
            port: opts.port,
            reason: e.to_string(),
        })?;
        ready(&Serving {
            port: handle.port(),
            topics,
            messages: messages.len(),
            range: (start, end),
        });
        let mut tick = tokio::time::interval(TIME_PERIOD);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tokio::select! {
                _ = tick.tick() => {
                    let mut p = lock(&player);
                    if p.status != PlaybackStatus::Playing {
                        continue;
                    }
                    let elapsed = p.anchor_wall.elapsed().as_secs_f64() * f64::from(p.speed);
                    // Saturating float-to-int conversion: a huge elapsed time is the end.
                    let target = p.anchor_bag.saturating_add((elapsed * 1e9) as u64);
                    while let Some(m) = messages.get(p.cursor).filter(|m| m.log_time <= target) {
                        if let Some(c) = channels.get(&*m.topic) {
                            c.log_with_meta(&m.data, PartialMetadata { log_time: Some(m.log_time) });
                        }
                        p.cursor += 1;
                    }
                    p.current = target.min(p.end);
                    handle.broadcast_time(p.current);
                    if p.cursor >= messages.len() {
                        p.status = PlaybackStatus::Ended;
                        handle.broadcast_playback_state(p.state(false));
                    }
                }
                _ = sigint.recv() => break,
                _ = sigterm.recv() => break,
            }
        }
        handle.stop().wait().await;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msgs(times: &[u64]) -> Vec<BagMessage> {
        times
            .iter()
            .map(|&t| BagMessage {
                topic: "/a".into(),
                type_name: "std_msgs/msg/Header".into(),
                log_time: t,
                publish_time: t,
                sequence: 0,
                data: Vec::new(),
            })
            .collect()
    }

    fn player(start: u64, end: u64) -> Player {
        Player {
            cursor: 0,
            status: PlaybackStatus::Paused,
            speed: 1.0,
            anchor_bag: start,
            anchor_wall: Instant::now(),
            current: start,
            start,
            end,
        }
    }

    fn req(cmd: PlaybackCommand, speed: f32, seek: Option<u64>) -> PlaybackControlRequest {
        PlaybackControlRequest {
            playback_command: cmd,
            playback_speed: speed,
            seek_time: seek,
            request_id: "r".into(),
        }
    }

    #[test]
    fn bad_speed_and_unreadable_bags_are_errors() {
        let bag = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/bags/live_paper_10min"
        ));
        let opts = ServeOptions {
            speed: 0.0,
            port: 0,
            ..ServeOptions::default()
        };
        let r = serve(bag, &opts, |_| {});
        assert!(matches!(r, Err(ServeError::Usage(_))), "{r:?}");
        let opts = ServeOptions {
            port: 0,
            ..ServeOptions::default()
        };
        let r = serve(Path::new("/nonexistent/bag.mcap"), &opts, |_| {});
        assert!(matches!(r, Err(ServeError::Bag(_))), "{r:?}");
    }

    #[test]
    fn seek_play_pause_and_speed() {
        let m = msgs(&[10, 20, 30, 40]);
        let mut p = player(10, 40);
        let s = p.control(&m, &req(PlaybackCommand::Play, 2.0, Some(25)));
        assert_eq!(s.status, PlaybackStatus::Playing);
        assert!(s.did_seek);
        assert_eq!((s.current_time, p.cursor, s.playback_speed), (25, 2, 2.0));
        // Seeking before the start clamps to it; a bad speed keeps the old one.
        let s = p.control(&m, &req(PlaybackCommand::Pause, f32::NAN, Some(0)));
        assert_eq!(s.status, PlaybackStatus::Paused);
        assert_eq!((s.current_time, p.cursor, s.playback_speed), (10, 0, 2.0));
        // Play at the end starts again from the start.
        p.seek(&m, 99);
        assert_eq!((p.current, p.cursor), (40, 3));
        p.cursor = 4;
        let s = p.control(&m, &req(PlaybackCommand::Play, 1.0, None));
        assert!(s.did_seek);
        assert_eq!((s.current_time, p.cursor), (10, 0));
    }
}
