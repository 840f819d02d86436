"""Sim time from a real publisher: a Cyclone DDS peer publishes rosgraph_msgs/msg/Clock on
/clock (as `ros2 bag play --clock` or a simulator does) and the node, started with
use_sim_time, stamps its /diagnostics with that time, not the system's. When /clock stops
the node keeps running and says so once (a WARN naming /clock); when it resumes, the
diagnostics follow the new time again. Run inside a network namespace (run_interop.sh).

Usage: cyclone_clock.py INS_HEALTH_BIN PARAMS_FILE
Exit status 0 when every check passed.
"""

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field

DOMAIN = 48
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from harness import check, node_env, result  # noqa: E402  (before cyclonedds)

from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl import types as t  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.qos import Policy, Qos  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
class Clock(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time = field(default_factory=Time)


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: t.uint8 = 0
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: t.sequence[KeyValue] = field(default_factory=list)


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header = field(default_factory=Header)
    status: t.sequence[DiagnosticStatus] = field(default_factory=list)


# Sim time: from 1000 s, 10x faster than the wall clock (a bag played at rate 10).
SIM_START_NS = 1_000_000_000_000
SPEED = 10.0
PERIOD_S = 0.01


def main() -> int:
    bin_, params = sys.argv[1], sys.argv[2]
    env = node_env(DOMAIN)
    node = subprocess.Popen(
        [bin_, "node", "--ros-args", "--params-file", params, "-p", "use_sim_time:=true"],
        env=env,
        stdin=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    log: list[str] = []
    reader_thread = threading.Thread(target=lambda: log.extend(iter(node.stderr.readline, "")), daemon=True)
    reader_thread.start()
    published: list[int] = []
    diags: list[tuple[float, int]] = []  # (wall time received, stamp ns)
    last_clock = 0
    try:
        dp = DomainParticipant(DOMAIN)
        clock_w = DataWriter(dp, Topic(dp, "rt/clock", Clock),
                             qos=Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1)))
        diag_r = DataReader(dp, Topic(dp, "rt/diagnostics", DiagnosticArray),
                            qos=Qos(Policy.Reliability.Reliable(1_000_000_000), Policy.History.KeepLast(100)))

        def drain():
            now = time.monotonic()
            for d in diag_r.take(N=100):
                if isinstance(d, DiagnosticArray):
                    diags.append((now, d.header.stamp.sec * 1_000_000_000 + d.header.stamp.nanosec))

        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not clock_w.get_matched_subscriptions():
            time.sleep(0.1)
        check(bool(clock_w.get_matched_subscriptions()), "the node's /clock subscription matched Cyclone's writer")

        def publish_for(seconds: float, sim_ns: int) -> int:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                clock_w.write(Clock(Time(sim_ns // 1_000_000_000, sim_ns % 1_000_000_000)))
                published.append(sim_ns)
                sim_ns += int(PERIOD_S * SPEED * 1e9)
                drain()
                time.sleep(PERIOD_S)
            return sim_ns

        sim = publish_for(6.0, SIM_START_NS)
        first_phase = [s for _, s in diags]
        # /clock stops: the node's time stands still.
        t_stop, n_stop, last_clock = time.monotonic(), len(diags), published[-1]
        while time.monotonic() < t_stop + 5.0:
            drain()
            time.sleep(0.05)
        during_stop = diags[n_stop:]
        alive_in_stop = node.poll() is None
        resumed_at = sim + int(60e9)  # the clock comes back a minute of sim time later
        n_resume = len(diags)
        publish_for(4.0, resumed_at)
        after = [s for _, s in diags[n_resume:]]
    finally:
        node.send_signal(signal.SIGTERM)
        try:
            rc = node.wait(timeout=10)
        except subprocess.TimeoutExpired:
            node.kill()
            rc = node.wait()
        reader_thread.join(timeout=5)

    wall_now = time.time_ns()
    print(f"published {len(published)} /clock messages; {len(diags)} diagnostics arrays received")
    check(len(first_phase) >= 20,
          f"/diagnostics while /clock runs: {len(first_phase)} arrays (60 s of sim time at a 1 s period)")
    stamped = [s for s in first_phase if s > 0]
    check(bool(stamped) and all(SIM_START_NS <= s <= max(published) for s in stamped),
          "every /diagnostics stamp is a /clock time (1000 s on), none the system's "
          f"({min(stamped, default=0) / 1e9:.2f} .. {max(stamped, default=0) / 1e9:.2f} s; wall {wall_now / 1e9:.0f} s)")
    check(all(b >= a for a, b in zip(stamped, stamped[1:])), "the stamps never go backwards")
    span = (max(stamped) - min(stamped)) / 1e9 if stamped else 0.0
    check(span >= 30.0, f"the stamps follow the sim time's pace (10x): {span:.1f} s of stamps over 6 s of wall time")
    check(alive_in_stop, "the node kept running while /clock was silent")
    check(all(s <= last_clock for _, s in during_stop),
          f"no /diagnostics stamped past the last /clock while it was silent ({len(during_stop)} arrays, "
          f"the last at most {last_clock / 1e9:.2f} s)")
    warned = [line for line in log if " WARN " in line and "/clock" in line]
    check(len(warned) == 1, f"one WARN naming /clock when it stopped ({warned[:2]})")
    check(bool(after) and all(s >= resumed_at for s in after if s > 0) and max(after, default=0) > resumed_at,
          f"/diagnostics follow the resumed /clock ({len(after)} arrays from {resumed_at / 1e9:.0f} s)")
    check(any("/clock resumed" in line for line in log), "the node says /clock resumed")
    check(rc == 0, f"SIGTERM: exit 0 (exit {rc})")
    others = [line for line in log if (" WARN " in line or " ERROR " in line) and "/clock" not in line]
    check(not others, f"no other WARN or ERROR ({others[:3]})")
    return result()


if __name__ == "__main__":
    sys.exit(main())
