#!/usr/bin/env bash
# What the Prometheus endpoint costs the node: its own latency (sample received -> state
# published, from the node's log at exit) while SECONDS of bags/paper_mismatch_1h play
# into it at 10x their pace, first with nobody scraping, then with a viewer that sends a
# request and never reads its socket plus 100 scrapes a second. Alternates the two ROUNDS
# times (the machine's own noise shows as the spread within each). Needs root: everything
# runs in a network namespace of its own (loopback only).
#
#   bash benches/metrics_load.sh [SECONDS=600] [ROUNDS=2]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
secs=${1:-600}
rounds=${2:-2}
cargo build --release --locked --bin ins-health
bin=target/release/ins-health
ns="insh-mload-$$"
ip netns add "$ns"
trap 'ip netns del "$ns" 2>/dev/null || true' EXIT
ip netns exec "$ns" ip link set lo up
export ROS_DOMAIN_ID=77 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

# A viewer that never reads (one request, then holds the socket) and a scraper at
# 100 requests a second on one keep-alive connection, for at most argv[1] seconds.
load_py=$(cat <<'EOF'
import http.client, socket, sys, time
stuck = socket.create_connection(("127.0.0.1", 9464))
stuck.sendall(b"GET /metrics HTTP/1.1\r\nHost: x\r\n\r\n" * 50)
c = http.client.HTTPConnection("127.0.0.1", 9464, timeout=5)
end, n, again, t = time.time() + float(sys.argv[1]), 0, 0, time.time()
while time.time() < end:
    try:
        c.request("GET", "/metrics", headers={"Accept": "application/openmetrics-text"})
        c.getresponse().read()
        n += 1
    except (http.client.HTTPException, OSError):
        # The endpoint closes a connection after a minute: connect again, as
        # Prometheus does.
        c.close()
        c = http.client.HTTPConnection("127.0.0.1", 9464, timeout=5)
        again += 1
    t += 0.01
    time.sleep(max(0.0, t - time.time()))
print(f"  {n} scrapes, {again} reconnections", file=sys.stderr)
EOF
)

run() {
  local label=$1 with_load=$2 log loader=""
  log=$(mktemp)
  ip netns exec "$ns" "$bin" node --ros-args --params-file config/paper_mismatch.yaml \
    -p metrics_port:=9464 -p input_reliability:=reliable 2>"$log" &
  local node=$!
  sleep 2
  if [ "$with_load" = yes ]; then
    # As long as the play (SECONDS / 10 at 10x); waited for, so it reports its count.
    ip netns exec "$ns" python3 -c "$load_py" $((secs / 10)) &
    loader=$!
  fi
  ip netns exec "$ns" "$bin" play bags/paper_mismatch_1h --reliable --rate 10 \
    --until "$secs" --wait-for-subscribers 1 --delay 0.5 --topics /ins/velocity /aid/velocity >/dev/null
  sleep 1
  kill -TERM "$node"
  wait "$node" || true
  if [ -n "$loader" ]; then wait "$loader" || true; fi
  printf '%-34s %s\n' "$label" "$(grep -o 'p50 .*' "$log" || echo 'no latency line')"
  rm -f "$log"
}

for r in $(seq 1 "$rounds"); do
  run "round $r: no scraper" no
  run "round $r: stuck viewer + 100 scrapes/s" yes
done
