#!/usr/bin/env bash
# Cross-check our bags with independent Python decoders, and replay a bag written by
# Python. Everything CI needs: creates .venv/ in the crate root (gitignored) if
# missing, installs the pinned requirements, builds the binary, writes the bags into
# out/python-check/ and runs the checks. Exits non-zero on the first failure.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
py=.venv/bin/python
$py -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt
out="$root/out/python-check"
rm -rf "$out"
mkdir -p "$out"

# 1. Sample bags of every message type (bare and directory).
cargo run --quiet --release --example write_sample_bags -- "$out/sample"
$py tests/python/check_bags.py "$out/sample"

# 2. Replay outputs (bare and directory) of a simulated 10-minute flight.
cargo build --quiet --release --bin ins-health
bin="$root/target/release/ins-health"
"$bin" simulate --scenario paper --hours 0.17 --seed 3 --output "$out/sim.mcap" --bare
"$bin" replay "$out/sim.mcap" --params-file config/paper_mismatch.yaml \
    --output "$out/replay_bare.mcap" --bare --json > "$out/replay_bare.json"
"$bin" replay "$out/sim.mcap" --params-file config/paper_mismatch.yaml \
    --output "$out/replay_dir" --compression lz4 --json > "$out/replay_dir.json"
$py tests/python/check_replay.py \
    "$out/replay_bare.mcap" "$out/replay_bare.json" \
    "$out/replay_dir" "$out/replay_dir.json"

# 3. A bag written by mcap-ros2-support's writer replays with the product's default
# (coupled) model, as a user with only the two velocity topics runs it: the site's
# latitude is the one parameter such a user must give (tests/replay.rs replays the same
# bag with the paper's model).
$py tests/python/write_twist_bag.py "$out/python_twist.mcap"
printf 'ins_health:\n  ros__parameters:\n    site_latitude_deg: 45.0\n' > "$out/site.yaml"
"$bin" replay "$out/python_twist.mcap" --params-file "$out/site.yaml" \
    --output "$out/python_replayed.mcap" --bare --json > "$out/python_replayed.json"
$py - "$out/python_replayed.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
assert s['error_model'] == 'coupled', s['error_model']
# One state per coupled_update_period (1 s) over the 60 s flight.
assert s['states'] == 60, s['states']
assert s['counters']['ins']['accepted'] == 3001, s['counters']
# The last aid sample is in the open update period when the bag ends: waiting, not lost.
assert s['counters']['aid']['accepted'] + s['waiting_at_end']['aid'] == 601, s
assert not s['level_changes'], s['level_changes']
print(f"ok replay of a bag written by mcap-ros2-support: {s['states']} states, no level change")
PY
$py tests/python/check_replay.py "$out/python_replayed.mcap" "$out/python_replayed.json"
# The committed fixture is this script's output (the Rust test replays it).
if ! cmp -s "$out/python_twist.mcap" tests/fixtures/python_twist.mcap; then
    echo "note: tests/fixtures/python_twist.mcap differs from a fresh write_twist_bag.py run" >&2
fi
echo "python cross-checks passed"
