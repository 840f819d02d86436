"""Fails when Cargo.toml's rust-version is lower than a dependency's.

The declared MSRV must at least be the floor the dependency tree sets; the std APIs the
crate itself uses are checked against it by clippy's incompatible_msrv lint.
"""

import json
import subprocess
import sys


def version(text):
    return tuple(int(part) for part in text.split("."))[:3] + (0,) * (3 - len(text.split(".")))


meta = json.loads(
    subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--locked"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
)
ours = next(p for p in meta["packages"] if p["name"] == "ins_health")
declared = ours.get("rust_version")
if not declared:
    sys.exit("Cargo.toml has no rust-version")
deps = [
    (version(p["rust_version"]), p["name"], p["version"])
    for p in meta["packages"]
    if p["name"] != "ins_health" and p.get("rust_version")
]
floor = max(deps)
print(f"declared rust-version {declared}; highest dependency floor {floor[1]} {floor[2]} needs {'.'.join(map(str, floor[0][:2]))}")
if version(declared) < floor[0]:
    sys.exit(f"rust-version {declared} is below what {floor[1]} {floor[2]} needs")
