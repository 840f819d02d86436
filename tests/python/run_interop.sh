#!/usr/bin/env bash
# Cyclone DDS <-> ins-health node interop (tests/python/cyclone_interop.py), inside a
# network namespace this script creates (only `lo` up), so no DDS traffic can leave
# loopback whatever the participants' settings. Needs root (ip netns); skips otherwise.
# Uses the virtualenv of tests/python/run.sh (.venv), adding cyclonedds to it.
# Once per wire format: the default (Jazzy) build, then the Humble build
# (`--features humble`, built here into out/humble/; its bags are checked as Humble's
# rosbag2 reads them).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
if [ "$(id -u)" != 0 ]; then
    echo "SKIPPED cyclone interop: not root (needs ip netns)"
    exit 0
fi
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt
cargo build --quiet --release --locked --bin ins-health
out="$root/out/cyclone-interop"
rm -rf "$out"
mkdir -p "$out"
ns="insh-cyclone-$$"
ip netns add "$ns"
trap 'ip netns del "$ns" 2>/dev/null || true' EXIT
ip netns exec "$ns" ip link set lo up
timeout 300 ip netns exec "$ns" .venv/bin/python tests/python/cyclone_interop.py \
    target/release/ins-health bags/paper_mismatch_1h config/paper_mismatch.yaml "$out" \
    "${INTEROP_SECONDS:-120}" "${INTEROP_SPEEDUP:-10}" --distro jazzy
# Sim time from a real /clock publisher: the node's /diagnostics stamped from Cyclone's
# rosgraph_msgs/msg/Clock; /clock stopping is one WARN and the node runs on (~17 s).
timeout 120 ip netns exec "$ns" .venv/bin/python tests/python/cyclone_clock.py \
    target/release/ins-health config/paper_mismatch.yaml

# The Humble wire format. Both builds stay in target/ (their features differ), so the
# default binary is put back at target/release/ins-health for the steps after this one.
humble="$root/out/humble"
rm -rf "$humble"
mkdir -p "$humble"
cargo build --quiet --release --locked --no-default-features --features humble --bin ins-health
cp target/release/ins-health "$humble/ins-health"
cargo build --quiet --release --locked --bin ins-health
"$humble/ins-health" simulate --scenario paper --hours 0.05 --seed 5 --output "$humble/sim"
.venv/bin/python tests/python/check_humble_bag.py "$humble/sim"
timeout 300 ip netns exec "$ns" .venv/bin/python tests/python/cyclone_interop.py \
    "$humble/ins-health" bags/paper_mismatch_1h config/paper_mismatch.yaml "$humble/interop" \
    "${INTEROP_SECONDS_HUMBLE:-60}" "${INTEROP_SPEEDUP:-10}" --distro humble
