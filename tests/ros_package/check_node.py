"""The installed executable started as `ros2 run ins_health ins_health` starts it, seen by
a Cyclone DDS peer: it answers list_parameters (rmw_cyclonedds's request mapping) with
every parameter of the installed config/ins_health.yaml, and stops cleanly at SIGTERM.
Run inside a network namespace (run.sh makes one): every participant on loopback.

Usage: check_node.py INSTALL_BASE
Exit status 0 when every check passed.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = 53
os.environ["CYCLONEDDS_URI"] = """<CycloneDDS><Domain id="any"><General>
<Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
<AllowMulticast>false</AllowMulticast></General>
<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
<Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>"""

from cyclonedds.domain import DomainParticipant  # noqa: E402

sys.path.insert(0, str(ROOT / "tests" / "python"))
from param_services import ParamClient, config_entries  # noqa: E402

failures: list[str] = []


def check(ok: bool, what: str) -> None:
    print(("ok   " if ok else "FAIL ") + what, flush=True)
    if not ok:
        failures.append(what)


def main() -> int:
    install = Path(sys.argv[1]).resolve()
    exe = install / "ins_health" / "lib" / "ins_health" / "ins_health"
    config = install / "ins_health" / "share" / "ins_health" / "config" / "ins_health.yaml"
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("CYCLONEDDS_URI")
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
    print(f"{len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
