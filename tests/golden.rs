//! Golden outputs: `replay` of every bag in `bags/` and `simulate` of short flights,
//! hashed (SHA-256 of the `.mcap` bytes) against the digests in `tests/golden/digests.txt`.
//!
//! Replay and simulation are deterministic, so any change of their bytes is a change of
//! behaviour: a refactoring must leave every digest as it is, and a deliberate change of
//! the outputs regenerates the file (and says why in its commit):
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

fn sha256(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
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
        ("matched_1h", "ins_health.yaml", false),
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
        out.insert(name, sha256(&file));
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
            params: Params::default(),
            output: bare(file.clone()),
        })
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        out.insert(name, sha256(&file));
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
            "# SHA-256 of the outputs pinned by tests/golden.rs (name, two spaces, digest).\n\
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
