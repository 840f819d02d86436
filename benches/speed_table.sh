#!/usr/bin/env bash
# One run of every row of the README's speed table, with the command each row names.
# Release build; bags are simulated into a temporary directory (tmpfs when /dev/shm
# exists, so disk write-back does not count). Run on a quiet machine: the figures are
# wall times (and CPU time and peak RSS of each child, from getrusage).
# Usage: bash benches/speed_table.sh            (about 5 min on 2 cores)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --quiet --release --bin ins-health --example estimator_only
bin="$root/target/release/ins-health"
base=/dev/shm
[ -d "$base" ] && [ -w "$base" ] || base="${TMPDIR:-/tmp}"
work="$(mktemp -d "$base/ins-health-speed.XXXXXX")"
trap 'rm -rf "$work"' EXIT
params="$root/config/paper_mismatch.yaml"

# measure LABEL CMD...: wall, CPU (user+sys) and peak RSS of CMD, one line.
measure() {
    local label="$1"
    shift
    python3 - "$label" "$@" <<'PY'
import resource, subprocess, sys, time
label, cmd = sys.argv[1], sys.argv[2:]
t = time.perf_counter()
done = subprocess.run(cmd, stdout=subprocess.DEVNULL)
wall = time.perf_counter() - t
u = resource.getrusage(resource.RUSAGE_CHILDREN)
if done.returncode != 0:
    sys.exit(f"{label}: exit {done.returncode}")
print(f"{label}: {wall:.2f} s wall, {u.ru_utime + u.ru_stime:.2f} s CPU, "
      f"{u.ru_maxrss / 1024:.1f} MB peak RSS")
PY
}

echo "== machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
for h in 1 4 8 24; do
    "$bin" simulate --scenario paper --hours "$h" --seed 1 --output "$work/p${h}h.mcap" --bare >/dev/null
done
echo "== replay (output on $base): ins-health replay BAG --params-file config/paper_mismatch.yaml --output OUT --bare"
for h in 1 4 8 24; do
    measure "replay ${h} h ($(du -m "$work/p${h}h.mcap" | cut -f1) MB in)" \
        "$bin" replay "$work/p${h}h.mcap" --params-file "$params" --output "$work/r${h}h.mcap" --bare
    rm -f "$work/r${h}h.mcap"
done
for i in 1 2 3; do
    measure "replay 8 h, run $i" "$bin" replay "$work/p8h.mcap" --params-file "$params" \
        --output "$work/r8h.mcap" --bare
    rm -f "$work/r8h.mcap"
done
echo "== estimator alone, 8 h, two channels, 222 cells: target/release/examples/estimator_only 8 50"
for i in 1 2 3; do
    target/release/examples/estimator_only 8 50
done
echo "== fleet: 20 bags of 30 min, one after the other, then --jobs 2"
mkdir -p "$work/fleet" "$work/alone"
for k in $(seq -w 1 20); do
    "$bin" simulate --scenario paper --hours 0.5 --seed "$k" --output "$work/fleet/f$k.mcap" --bare >/dev/null
done
python3 - "$bin" "$params" "$work" <<'PY'
import glob, os, subprocess, sys, time
bin, params, work = sys.argv[1:]
bags = sorted(glob.glob(os.path.join(work, "fleet", "*.mcap")))
t = time.perf_counter()
for b in bags:
    subprocess.run([bin, "replay", b, "--params-file", params, "--output",
                    os.path.join(work, "alone", os.path.basename(b)), "--bare"],
                   stdout=subprocess.DEVNULL, check=True)
alone = time.perf_counter() - t
t = time.perf_counter()
subprocess.run([bin, "replay", *bags, "--params-file", params, "--output",
                os.path.join(work, "out"), "--bare", "--jobs", "2"],
               stdout=subprocess.DEVNULL, check=True)
fleet = time.perf_counter() - t
print(f"20 bags: one by one {alone:.2f} s, fleet --jobs 2 {fleet:.2f} s = {fleet / alone:.2f} of the sum")
PY
echo "== Python references, same flight, same run: bash tests/python/bench_bank.sh 8"
bash tests/python/bench_bank.sh 8
