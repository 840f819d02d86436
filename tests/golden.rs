//! Golden outputs: `replay` of every bag in `bags/` and `simulate` of short flights,
//! hashed against the digests in `tests/golden/digests.txt`.
//!
//! Replay and simulation are deterministic, so any change of what they write is a change
//! of behaviour: a refactoring must leave every digest as it is, and a deliberate change
//! of the outputs regenerates the file (and says why in its commit). The digest
//! ([`content_digest`]) is of what a reader gets: every channel (topic, type, encodings,
//! metadata, the schema's definitions without their comments) and every message (channel,
//! log and publish time, sequence, bytes), in file order; not of the file's bytes, so
//! that a comment in a `.msg` file, which rosbag2 copies into every bag's schema, is not
//! a change of behaviour:
//!
//! ```sh
//! INS_HEALTH_BLESS=1 cargo test --test golden
//! ```

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::{root, scratch};
use ins_health::bag::{Compression, Layout};
use ins_health::params::Params;
use ins_health::replay::{self, BagOutput, ReplayOptions};
use ins_health::sim::SimConfig;
use ins_health::simulate::{self, SimulateOptions};
use sha2::{Digest, Sha256};

const DIGESTS: &str = "tests/golden/digests.txt";

fn bare(path: PathBuf) -> BagOutput {
    BagOutput {
        path,
        compression: Compression::Zstd,
        layout: Layout::Bare,
    }
}

/// SHA-256 of what a reader of the MCAP file at `path` gets (see the module doc).
fn content_digest(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut h = Sha256::new();
    let mut field = |b: &[u8]| {
        h.update((b.len() as u64).to_le_bytes());
        h.update(b);
    };
    let mut seen = std::collections::BTreeSet::new();
    for m in mcap::MessageStream::new(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    {
        let m = m.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let c = &m.channel;
        if seen.insert(c.id) {
            field(&c.id.to_le_bytes());
            field(c.topic.as_bytes());
            field(c.message_encoding.as_bytes());
            for (k, v) in &c.metadata {
                field(k.as_bytes());
                field(v.as_bytes());
            }
            if let Some(s) = &c.schema {
                field(s.name.as_bytes());
                field(s.encoding.as_bytes());
                // The definitions, not their comments.
                let text = String::from_utf8_lossy(&s.data);
                for line in text.lines() {
                    let code = line.split('#').next().unwrap_or("").trim();
                    if !code.is_empty() {
                        field(code.as_bytes());
                    }
                }
            }
        }
        field(&c.id.to_le_bytes());
        field(&m.sequence.to_le_bytes());
        field(&m.log_time.to_le_bytes());
        field(&m.publish_time.to_le_bytes());
        field(&m.data);
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

fn config(name: &str) -> Params {
    Params::from_yaml_file(&root().join("config").join(name), "ins_health")
        .unwrap_or_else(|e| panic!("{e}"))
}

/// Every output this test pins: name -> digest.
fn outputs() -> BTreeMap<String, String> {
    let dir = scratch("golden");
    let mut out = BTreeMap::new();
    // Each committed bag with the parameters its README line names; the paper bag also
    // with the plain nominal filter (`--with-nominal`).
    let bags = [
        ("paper_mismatch_1h", "paper_mismatch.yaml", false),
        ("paper_mismatch_1h", "paper_mismatch.yaml", true),
        ("matched_1h", "paper_matched.yaml", false),
        ("live_paper_10min", "paper_mismatch.yaml", false),
    ];
    for (bag, cfg, with_nominal) in bags {
        let name = format!(
            "replay {bag} {cfg}{}",
            if with_nominal { " --with-nominal" } else { "" }
        );
        let file = dir.join(format!("{}.mcap", name.replace([' ', '.'], "_")));
        replay::replay(
            &root().join("bags").join(bag),
            &ReplayOptions {
                params: config(cfg),
                output: bare(file.clone()),
                progress: false,
                with_nominal,
            },
        )
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        out.insert(name, content_digest(&file));
    }
    // Simulated flights of both scenarios, at the paper's rates.
    for (scenario, seed) in [("paper", 11_u64), ("matched", 12)] {
        let mut sim = SimConfig::paper(600.0, seed);
        if scenario == "matched" {
            sim.gyro.sigma *= 0.5;
        }
        let name = format!("simulate {scenario} 10min seed {seed}");
        let file = dir.join(format!("sim_{scenario}.mcap"));
        simulate::simulate(&SimulateOptions {
            sim,
            params: Params::paper(),
            output: bare(file.clone()),
        })
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        out.insert(name, content_digest(&file));
    }
    out
}

fn parse(text: &str) -> BTreeMap<String, String> {
    text.lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .filter_map(|l| l.rsplit_once("  "))
        .map(|(name, digest)| (name.trim().to_owned(), digest.trim().to_owned()))
        .collect()
}

#[test]
fn replay_and_simulate_outputs_are_unchanged() {
    let got = outputs();
    let path = root().join(DIGESTS);
    if std::env::var_os("INS_HEALTH_BLESS").is_some() {
        let mut text = String::from(
            "# SHA-256 of what a reader gets of the outputs pinned by tests/golden.rs (name, two\n\
             # spaces, digest).\n\
             # Regenerate with: INS_HEALTH_BLESS=1 cargo test --test golden\n",
        );
        for (name, digest) in &got {
            text.push_str(&format!("{name}  {digest}\n"));
        }
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, text).unwrap();
        return;
    }
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (bless with INS_HEALTH_BLESS=1)", path.display()));
    let want = parse(&text);
    let changed: Vec<String> = got
        .iter()
        .filter(|(name, digest)| want.get(*name) != Some(digest))
        .map(|(name, digest)| format!("{name}: {digest} (was {:?})", want.get(name)))
        .collect();
    assert!(
        changed.is_empty() && want.len() == got.len(),
        "outputs changed (bless with INS_HEALTH_BLESS=1 if deliberate):\n{}\npinned: {:?}",
        changed.join("\n"),
        want.keys().collect::<Vec<_>>()
    );
}
