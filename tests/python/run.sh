#!/usr/bin/env bash
# Cross-check our bags with independent Python decoders.
# Creates .venv/ in the crate root (gitignored) if needed, writes the sample bags into
# out/python-check/ and runs check_bags.py on them.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
.venv/bin/pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt
out="$root/out/python-check"
cargo run --quiet --example write_sample_bags -- "$out"
.venv/bin/python tests/python/check_bags.py "$out"
