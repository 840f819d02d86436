#!/usr/bin/env bash
# Seeds fuzz/corpus/<target>/ from the shipped bag (a few messages of each topic), a
# short simulated bag of each compression, its replay's outputs and the config files.
# The seeds are generated, not committed (fuzz/corpus is ignored).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
# release: the build CI made in its test step (a debug build of its own cost ~2 min)
cargo run --quiet --release --locked --example fuzz_seeds -- bags/matched_1h fuzz/corpus
du -sh fuzz/corpus
