"""Cyclone DDS (Python) <-> ins-health node interop on loopback.

Publishes geometry_msgs/TwistStamped on rt/ins/velocity and rt/aid/velocity and reads
ins_health state headers from rt/ins_health/state, with Cyclone restricted to 127.0.0.1
(unicast discovery to 127.0.0.1 peers, no multicast). Run inside a network namespace:

    ip netns add insh-test && ip netns exec insh-test ip link set lo up
    ip netns exec insh-test env ROS_DOMAIN_ID=33 target/debug/ins-health node &
    ip netns exec insh-test .venv-cyclone/bin/python tests/python/cyclone_interop.py 33

Exit status 0 when at least one InsHealth sample arrived within the timeout.
"""

import os
import sys
import time
from dataclasses import dataclass

DOMAIN = int(sys.argv[1]) if len(sys.argv) > 1 else 0
# Cyclone: loopback only, no multicast at all, SPDP unicast to the RTPS well-known
# ports on 127.0.0.1 (participant indexes 0..9).
os.environ["CYCLONEDDS_URI"] = """<CycloneDDS><Domain id="any"><General>
<Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
<AllowMulticast>false</AllowMulticast></General>
<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
<Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>"""

from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import float64, int32, uint32, uint8  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.qos import Policy, Qos  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3


@dataclass
class TwistStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    header: Header
    twist: Twist


@dataclass
class InsHealthHead(IdlStruct, typename="ins_health_msgs::msg::dds_::InsHealth_"):
    """Only the leading fields of InsHealth (header, level, message). Cyclone's plain-CDR
    decoder ignores the trailing bytes (channels, inputs), so this prefix type reads the
    node's messages; declare ChannelHealth/InputCounters for the full type."""

    header: Header
    level: uint8
    message: str


def main() -> int:
    dp = DomainParticipant(DOMAIN)
    sensor = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
    reliable = Qos(Policy.Reliability.Reliable(1_000_000_000), Policy.History.KeepLast(10))
    ins = DataWriter(dp, Topic(dp, "rt/ins/velocity", TwistStamped), qos=sensor)
    aid = DataWriter(dp, Topic(dp, "rt/aid/velocity", TwistStamped), qos=sensor)
    state = DataReader(dp, Topic(dp, "rt/ins_health/state", InsHealthHead), qos=reliable)
    deadline = time.time() + 20
    k = 0
    got = 0
    while time.time() < deadline and got < 3:
        t = time.time_ns()
        msg = TwistStamped(
            Header(Time(t // 1_000_000_000, t % 1_000_000_000), "enu"),
            Twist(Vector3(1.0, 2.0, 0.0), Vector3(0.0, 0.0, 0.0)),
        )
        ins.write(msg)
        if k % 5 == 0:
            aid.write(msg)
        k += 1
        for s in state.take(N=10):
            got += 1
            print("InsHealth", s.level, s.message, flush=True)
        time.sleep(0.02)
    print(f"received {got} InsHealth samples", flush=True)
    return 0 if got > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
