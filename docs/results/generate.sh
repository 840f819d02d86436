#!/usr/bin/env bash
# Runs the evaluations of docs/results.md (listed by `examples/results --commands`, from
# app::results::SOURCES) into docs/results/*.json and writes the page from them.
# A few minutes on two cores (release build). Usage: bash docs/results/generate.sh
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
cargo build --release --locked --bin ins-health --example results
gen=target/release/examples/results
$gen --commands | while read -r file args; do
    echo "ins-health $args > docs/results/$file" >&2
    # shellcheck disable=SC2086 # the arguments are words
    target/release/ins-health $args > "docs/results/$file"
done
$gen docs/results > docs/results.md
echo "wrote docs/results.md" >&2
