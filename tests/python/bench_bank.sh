#!/usr/bin/env bash
# The estimator against Python references of its bank, on the same flight, in one run
# (so that the ratio comes from one machine state):
#   - ins-health's estimator alone (examples/estimator_only: the whole estimator,
#     alignment of the 50 Hz INS included),
#   - a numba kernel of the same 222-cell bank with full covariances
#     (tests/python/numba_bank.py; its final mixture state is checked against the
#     estimator's),
#   - FilterPy's MMAEFilterBank of 222 KalmanFilters (a few hundred updates timed,
#     extrapolated: the whole flight would take hours).
# Usage: bash tests/python/bench_bank.sh [HOURS=8] [FILTERPY_UPDATES=200]
# Creates .venv/ in the crate root if missing (shared with run.sh) and installs
# requirements-bench.txt into it.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
hours="${1:-8}"
fp_updates="${2:-200}"
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
py=.venv/bin/python
$py -m pip install --quiet --disable-pip-version-check -r tests/python/requirements-bench.txt
cargo build --quiet --release --example estimator_only --example bank_inputs
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
target/release/examples/bank_inputs "$hours" "$work/bank" >/dev/null
rust_line=$(target/release/examples/estimator_only "$hours" 50)
echo "$rust_line"
rust_s=$(echo "$rust_line" | sed -E 's/.* in ([0-9.]+) s.*/\1/')
numba_out=$(cd tests/python && "$root/$py" numba_bank.py "$work/bank")
echo "$numba_out"
numba_s=$(echo "$numba_out" | head -1 | sed -E 's/.* in ([0-9.]+) s.*/\1/')
fp_out=$(cd tests/python && "$root/$py" filterpy_bank.py "$work/bank" "$fp_updates")
echo "$fp_out"
fp_s=$(echo "$fp_out" | sed -E 's/.* would take ([0-9.]+) s.*/\1/')
$py - "$rust_s" "$numba_s" "$fp_s" "$hours" <<'PY'
import sys
rust, numba, fp, hours = (float(v) for v in sys.argv[1:])
print(f"{hours:g} h flight: ins-health {rust:.2f} s, numba {numba:.2f} s "
      f"(ins-health {numba / rust:.1f}x faster), FilterPy ~{fp:.0f} s "
      f"(ins-health ~{fp / rust:.0f}x faster)")
PY
