//! Fleet replay: several bags (or directories of bags) replayed on all cores, one bag
//! per worker, each as [`super::replay`] would replay it alone; a bag that fails does
//! not stop the others.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;

use super::{BagOutput, ReplayError, ReplayOptions, ReplaySummary, replay_on};
use crate::io::bag::Layout;

/// One bag of a fleet replay: its summary or its error.
#[derive(Debug)]
pub struct FleetItem {
    /// Input bag.
    pub input: PathBuf,
    /// Where its output was to go.
    pub output: PathBuf,
    /// What happened.
    pub result: Result<ReplaySummary, ReplayError>,
    /// Wall time of this bag's replay, s.
    pub seconds: f64,
}

/// A fleet replay's outcome, bag by bag in input order.
#[derive(Debug)]
pub struct FleetSummary {
    /// One per bag.
    pub items: Vec<FleetItem>,
    /// Wall time of the whole fleet, s.
    pub seconds: f64,
    /// Workers used.
    pub jobs: usize,
}

impl FleetSummary {
    /// Bags whose replay failed.
    pub fn failed(&self) -> usize {
        self.items.iter().filter(|i| i.result.is_err()).count()
    }
}

/// Whether `path` is a directory of bags rather than a bag: a directory without
/// `metadata.yaml` holding at least one rosbag2 directory.
pub fn is_fleet_dir(path: &Path) -> bool {
    path.is_dir()
        && !path.join("metadata.yaml").is_file()
        && std::fs::read_dir(path).is_ok_and(|entries| {
            entries
                .filter_map(Result::ok)
                .any(|e| e.path().join("metadata.yaml").is_file())
        })
}

/// The bags named by `inputs`: a directory without `metadata.yaml` stands for the
/// bags in it (rosbag2 directories and `.mcap` files, sorted by name), anything else
/// for itself.
///
/// # Errors
/// [`ReplayError::Usage`] when a directory cannot be listed or holds no bag.
pub fn expand_inputs(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, ReplayError> {
    let mut bags = Vec::new();
    for input in inputs {
        if input.is_dir() && !input.join("metadata.yaml").is_file() {
            let entries = std::fs::read_dir(input)
                .map_err(|e| ReplayError::Usage(format!("cannot list {}: {e}", input.display())))?;
            let mut found: Vec<PathBuf> = entries
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| {
                    p.join("metadata.yaml").is_file()
                        || (p.is_file() && p.extension().is_some_and(|x| x == "mcap"))
                })
                .collect();
            if found.is_empty() {
                return Err(ReplayError::Usage(format!(
                    "{} holds no bag (rosbag2 directory or .mcap file)",
                    input.display()
                )));
            }
            found.sort();
            bags.extend(found);
        } else {
            bags.push(input.clone());
        }
    }
    Ok(bags)
}

/// Output path of each bag under `out_dir`: its name (a `.mcap` file's stem), with
/// `.mcap` for a bare layout, made unique with `_2`, `_3`, ... when names repeat.
fn output_paths(bags: &[PathBuf], out_dir: &Path, layout: Layout) -> Vec<PathBuf> {
    let mut used: Vec<String> = Vec::new();
    bags.iter()
        .map(|b| {
            let stem = if b.is_dir() {
                b.file_name()
            } else {
                b.file_stem()
            }
            .map_or_else(|| "bag".to_string(), |s| s.to_string_lossy().into_owned());
            let mut name = stem.clone();
            let mut k = 1;
            while used.contains(&name) {
                k += 1;
                name = format!("{stem}_{k}");
            }
            used.push(name.clone());
            match layout {
                Layout::Bare => out_dir.join(format!("{name}.mcap")),
                Layout::Rosbag2Dir => out_dir.join(name),
            }
        })
        .collect()
}

/// Replays every bag of `bags` with `opts` (its output path is the directory the
/// results go to, created if missing), `jobs` bags at a time (at least 1).
///
/// # Errors
/// [`ReplayError::Write`] when the output directory cannot be created, or
/// [`ReplayError::Usage`] for no bag or a pool that cannot start; a bag's own failure
/// is in its [`FleetItem`].
pub fn replay_fleet(
    bags: &[PathBuf],
    opts: &ReplayOptions,
    jobs: usize,
) -> Result<FleetSummary, ReplayError> {
    if bags.is_empty() {
        return Err(ReplayError::Usage("no bag to replay".into()));
    }
    let out_dir = &opts.output.path;
    std::fs::create_dir_all(out_dir).map_err(|source| {
        ReplayError::Write(crate::io::bag::BagError::Io {
            path: out_dir.clone(),
            what: "creating the output directory",
            source,
        })
    })?;
    let outputs = output_paths(bags, out_dir, opts.output.layout);
    let jobs = jobs.max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| ReplayError::Usage(format!("cannot start {jobs} workers: {e}")))?;
    let started = Instant::now();
    let items = pool.install(|| {
        bags.par_iter()
            .zip(&outputs)
            .map(|(input, output)| {
                let one = ReplayOptions {
                    output: BagOutput {
                        path: output.clone(),
                        ..opts.output.clone()
                    },
                    progress: false,
                    ..opts.clone()
                };
                let t = Instant::now();
                // Several workers are the parallelism: each replays on its own
                // thread alone (no reader and writer threads).
                let result = replay_on(input, &one, jobs == 1, None);
                FleetItem {
                    input: input.clone(),
                    output: output.clone(),
                    result,
                    seconds: t.elapsed().as_secs_f64(),
                }
            })
            .collect()
    });
    Ok(FleetSummary {
        items,
        seconds: started.elapsed().as_secs_f64(),
        jobs,
    })
}

impl std::fmt::Display for FleetSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (mut messages, mut summed) = (0u64, 0.0);
        for i in &self.items {
            summed += i.seconds;
            match &i.result {
                Ok(s) => {
                    messages += s.messages_read;
                    let levels: Vec<String> = s
                        .channels
                        .iter()
                        .map(|c| format!("{} {}", c.channel, c.level.name()))
                        .collect();
                    writeln!(
                        f,
                        "ok     {} -> {}: {} messages, {:.1} s of flight, {} states, {} level changes, {}; {:.2} s",
                        i.input.display(),
                        s.output.display(),
                        s.messages_read,
                        s.duration_s,
                        s.states,
                        s.level_changes.len(),
                        levels.join(", "),
                        i.seconds
                    )?;
                }
                Err(e) => writeln!(f, "FAILED {}: {e}; {:.2} s", i.input.display(), i.seconds)?,
            }
        }
        writeln!(
            f,
            "total: {} bags, {} ok, {} failed; {messages} messages in {:.2} s wall on {} workers ({:.2} s summed over bags)",
            self.items.len(),
            self.items.len() - self.failed(),
            self.failed(),
            self.seconds,
            self.jobs,
            summed
        )
    }
}

/// The fleet summary as JSON: one object per bag (its replay summary or its error)
/// and the totals.
pub fn fleet_json(s: &FleetSummary) -> serde_json::Value {
    let bags: Vec<serde_json::Value> = s
        .items
        .iter()
        .map(|i| match &i.result {
            Ok(r) => serde_json::json!({
                "input": i.input, "ok": true, "seconds": i.seconds, "summary": r,
            }),
            Err(e) => serde_json::json!({
                "input": i.input, "ok": false, "seconds": i.seconds, "error": e.to_string(),
                "exit_code": e.exit_code(),
            }),
        })
        .collect();
    serde_json::json!({
        "bags": bags,
        "total": {
            "bags": s.items.len(),
            "failed": s.failed(),
            "seconds": s.seconds,
            "jobs": s.jobs,
            "messages": s.items.iter().filter_map(|i| i.result.as_ref().ok()).map(|r| r.messages_read).sum::<u64>(),
        },
    })
}
