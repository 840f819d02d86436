"""What the Python checks share: a list of checks printed as they run, and Cyclone DDS
held to loopback. Import it before cyclonedds: the library reads CYCLONEDDS_URI when it
loads."""

import os

# Cyclone on 127.0.0.1 only, unicast discovery (the scripts also run in a network
# namespace of their own, with only `lo` up).
LOOPBACK_URI = """<CycloneDDS><Domain id="any"><General>
<Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
<AllowMulticast>false</AllowMulticast></General>
<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
<Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>"""
os.environ["CYCLONEDDS_URI"] = LOOPBACK_URI

failures: list[str] = []


def check(ok: bool, what: str) -> None:
    print(("ok   " if ok else "FAIL ") + what, flush=True)
    if not ok:
        failures.append(what)


def node_env(domain: int) -> dict:
    """The environment of an ins-health node under test: the domain, discovery on this
    host, and none of Cyclone's settings."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("CYCLONEDDS_URI", None)
    return env


def result() -> int:
    """Exit status: 0 when every check passed."""
    print(f"{len(failures)} failure(s)")
    return 1 if failures else 0
