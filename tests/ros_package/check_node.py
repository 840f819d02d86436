"""The installed executable started as `ros2 run ins_health ins_health` starts it, seen by
a Cyclone DDS peer: it answers list_parameters (rmw_cyclonedds's request mapping) with
every parameter of the installed config/ins_health.yaml, and stops cleanly at SIGTERM.
Run inside a network namespace (run.sh makes one): every participant on loopback.

Usage: check_node.py INSTALL_BASE
Exit status 0 when every check passed.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = 53

sys.path.insert(0, str(ROOT / "tests" / "python"))
from harness import check, node_env, result  # noqa: E402  (before cyclonedds)

from cyclonedds.domain import DomainParticipant  # noqa: E402
from param_services import ParamClient, config_entries  # noqa: E402

def main() -> int:
    install = Path(sys.argv[1]).resolve()
    exe = install / "ins_health" / "lib" / "ins_health" / "ins_health"
    config = install / "ins_health" / "share" / "ins_health" / "config" / "ins_health.yaml"
    env = node_env(DOMAIN)
    # The installed default file names no latitude: the coupled model refuses to guess.
    r = subprocess.run([exe, "--ros-args", "--params-file", config], env=env, capture_output=True, text=True, timeout=60)
    check(r.returncode == 2 and "latitude" in r.stderr,
          f"with the installed config alone: exit 2 naming the latitude it needs (exit {r.returncode}: {r.stderr.strip()[:200]})")
    node = subprocess.Popen([exe, "--ros-args", "--params-file", config, "-p", "site_latitude_deg:=45.0"],
                            env=env, stdin=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        dp = DomainParticipant(DOMAIN)
        client = ParamClient(dp)
        check(client.matched(20.0), "the node's parameter services matched the Cyclone client")
        rep = client.call("list_parameters", timeout=10.0, prefixes=[], depth=0)
        check(rep is not None, "list_parameters answered")
        if rep is not None:
            names = set(rep.result.names)
            keys = [k for k, _ in config_entries(config)]
            # The file writes some keys with a unit suffix (accel_sigma_mg); the node
            # declares the SI key (accel_sigma).
            missing = [k for k in keys if not any(k == n or k.startswith(n + "_") for n in names)]
            check(len(keys) > 40 and not missing,
                  f"list_parameters: all {len(keys)} parameters of the installed config ({len(names)} listed; missing {missing[:5]})")
    finally:
        node.send_signal(signal.SIGTERM)
        try:
            _, err = node.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            node.kill()
            _, err = node.communicate()
    check(node.returncode == 0, f"SIGTERM: exit 0 (exit {node.returncode})")
    bad = [line for line in err.splitlines() if " WARN " in line or " ERROR " in line]
    check(not bad, f"no WARN or ERROR in the node's log ({bad[:3]})")
    return result()


if __name__ == "__main__":
    sys.exit(main())
