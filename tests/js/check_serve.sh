#!/usr/bin/env bash
# `ins-health serve` seen by Foxglove's own client library: serve a bag recorded from
# the live node, seek to the middle of its data range with a playback control request,
# and check that the first /ins_health/state message that arrives is at that time
# (within 1 s of bag time) and decodes with the advertised ros2msg schema.
#   bash tests/js/check_serve.sh target/release/ins-health
set -euo pipefail
bin=$(realpath "${1:?usage: check_serve.sh INS_HEALTH_BINARY}")
cd "$(dirname "${BASH_SOURCE[0]}")"
out=$(mktemp)
"$bin" serve ../../bags/live_paper_10min --port 0 >"$out" 2>/dev/null &
pid=$!
trap 'kill "$pid" 2>/dev/null || true; rm -f "$out"' EXIT
port=""
for _ in $(seq 100); do
  port=$(grep -o 'on ws://127.0.0.1:[0-9]*' "$out" | grep -o '[0-9]*$' || true)
  [ -n "$port" ] && break
  sleep 0.1
done
[ -n "$port" ] || { echo "serve did not start"; cat "$out"; exit 1; }
node foxglove_client.mjs --url "ws://127.0.0.1:$port" --topic /ins_health/state \
  --seek middle --count 5 --timeout 30 >/dev/null
echo "serve: seek to the middle answered at the seek time"
