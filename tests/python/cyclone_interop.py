"""Interop with another vendor's DDS: Cyclone DDS (Python) <-> `ins-health node`.

Cyclone publishes the first SECONDS of a bag's `/ins/velocity` and `/aid/velocity`
(geometry_msgs/msg/TwistStamped) at SPEEDUP x recorded time, and receives
`/ins_health/state` (ins_health_msgs/msg/InsHealth) and `/diagnostics`
(diagnostic_msgs/msg/DiagnosticArray) from the node, with every IDL type built at run
time from `msg/msg/*.msg` and the bag's schemas (rosmsg_idl.py). What it sent is also
written to an MCAP file and replayed with `ins-health replay`; the node's parameter
services are called with rmw_cyclonedds's request header (param_services.py); the decoded live states
must equal the replay's field by field (the replay output is decoded by
mcap-ros2-support, an independent decoder). The diagnostics are checked against the
states: names, hardware_id (set with `-p`), levels, counters, and the final status the
node publishes at SIGTERM.

Everything stays on loopback: Cyclone is bound to 127.0.0.1 without multicast (unicast
discovery to 127.0.0.1), the node uses ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, and the
caller runs this inside a network namespace of its own with only `lo` up
(tests/python/run_interop.sh does all of it).

The node's endpoints are read from Cyclone's discovery data: under `--distro jazzy`
(the default build) each announces its type hash in USER_DATA, under `--distro humble`
none does (type_hashes.py).

Usage: cyclone_interop.py INS_HEALTH_BIN BAG PARAMS_FILE OUT_DIR [SECONDS [SPEEDUP]] [--distro jazzy|humble]
Exit status 0 when every check passed.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_ros2.decoder import DecoderFactory

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = 47
HARDWARE_ID = "cyclone-rig"
VELOCITY_TOPICS = ("/ins/velocity", "/aid/velocity")

sys.path.insert(0, str(Path(__file__).parent))
from harness import check, failures, node_env  # noqa: E402  (before cyclonedds)

from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.qos import Policy, Qos  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402

from rosmsg_idl import MsgTypes  # noqa: E402
from param_services import check_parameters, check_rosout, rosout_reader  # noqa: E402
from type_hashes import check_type_hashes  # noqa: E402

def mcap_files(bag: Path) -> list[Path]:
    return [bag] if bag.is_file() else sorted(bag.glob("*.mcap"))


def read_bag(bag: Path, seconds: float):
    """(schemas by name, [(topic, schema name, stamp_ns, raw cdr, decoded)]) of the velocities."""
    schemas: dict[str, str] = {}
    msgs = []
    factory = DecoderFactory()
    decoders = {}
    for f in mcap_files(bag):
        with open(f, "rb") as fh:
            for schema, channel, message in make_reader(fh).iter_messages(topics=list(VELOCITY_TOPICS)):
                schemas[schema.name] = schema.data.decode()
                dec = decoders.setdefault(schema.id, factory.decoder_for("cdr", schema))
                m = dec(message.data)
                stamp = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                msgs.append((channel.topic, schema.name, stamp, message.data, m))
    msgs.sort(key=lambda x: (x[2], x[0]))
    if not msgs:
        raise SystemExit(f"{bag}: no velocity messages")
    t0 = msgs[0][2]
    return schemas, [m for m in msgs if m[2] - t0 <= seconds * 1e9]


def write_sent(path: Path, schemas: dict[str, str], sent) -> None:
    """The published samples as a bare ROS 2 MCAP, for `ins-health replay`."""
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2", library="cyclone_interop.py")
        ids = {n: w.register_schema(n, "ros2msg", s.encode()) for n, s in schemas.items()}
        chans = {}
        for seq, (topic, schema, stamp, data, _) in enumerate(sent):
            if topic not in chans:
                chans[topic] = w.register_channel(topic, "cdr", ids[schema])
            w.add_message(chans[topic], log_time=stamp, publish_time=stamp, data=data, sequence=seq)
        w.finish()


def replay_states(bin_: str, bag: Path, params: str, out: Path):
    subprocess.run(
        [bin_, "replay", str(bag), "--params-file", params, "--output", str(out), "--bare"],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    factory = DecoderFactory()
    states = []
    with open(out, "rb") as fh:
        for schema, _, message in make_reader(fh).iter_messages(topics=["/ins_health/state"]):
            states.append(factory.decoder_for("cdr", schema)(message.data))
    return states


def stamp_of(m) -> int:
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


def dds_type(ros_type: str) -> str:
    """`pkg/msg/Name` -> `pkg::msg::dds_::Name_`."""
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def main() -> int:
    argv = sys.argv[1:]
    distro = "jazzy"
    if "--distro" in argv:
        i = argv.index("--distro")
        distro = argv[i + 1]
        del argv[i:i + 2]
    if len(argv) < 4 or distro not in ("jazzy", "humble"):
        print(__doc__)
        return 2
    bin_, bag, params, out = argv[0], Path(argv[1]), argv[2], Path(argv[3])
    seconds = float(argv[4]) if len(argv) > 4 else 120.0
    speedup = float(argv[5]) if len(argv) > 5 else 10.0
    out.mkdir(parents=True, exist_ok=True)

    schemas, sent = read_bag(bag, seconds)
    types = MsgTypes()
    types.add_msg_dir("ins_health_msgs", ROOT / "msg" / "msg")
    for name, text in schemas.items():
        types.add_schema(name, text)
    # diagnostic_msgs: from the node's own replay output schemas (written by our bag
    # writer from the same definitions ROS ships).
    write_sent(out / "sent.mcap", schemas, sent)
    expected = replay_states(bin_, out / "sent.mcap", params, out / "replayed.mcap")
    own_hashes = {}
    with open(out / "replayed.mcap", "rb") as fh:
        summary = make_reader(fh).get_summary()
        for s in summary.schemas.values():
            types.add_schema(s.name, s.data.decode())
        for c in summary.channels.values():
            if c.metadata.get("topic_type_hash"):
                own_hashes[dds_type(summary.schemas[c.schema_id].name)] = c.metadata["topic_type_hash"]
    check((distro == "humble") == (not own_hashes),
          f"{distro}: the replay's bag carries type hashes {'never' if distro == 'humble' else 'for ' + str(sorted(own_hashes))}")

    Twist = "geometry_msgs/TwistStamped"
    State = "ins_health_msgs/InsHealth"
    Diag = "diagnostic_msgs/DiagnosticArray"
    env = node_env(DOMAIN)
    node = subprocess.Popen(
        [bin_, "node", "--ros-args", "--params-file", params, "-p", f"hardware_id:={HARDWARE_ID}"],
        env=env,
        stdin=subprocess.DEVNULL,
    )
    try:
        dp = DomainParticipant(DOMAIN)
        sensor = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
        reliable_in = Qos(Policy.Reliability.Reliable(1_000_000_000), Policy.History.KeepLast(10_000))
        writers = {t: DataWriter(dp, Topic(dp, "rt" + t, types.idl(Twist)), qos=sensor) for t in VELOCITY_TOPICS}
        state_r = DataReader(dp, Topic(dp, "rt/ins_health/state", types.idl(State)), qos=reliable_in)
        diag_r = DataReader(dp, Topic(dp, "rt/diagnostics", types.idl(Diag)), qos=reliable_in)
        log_r = rosout_reader(dp)
        live, diags, logs = [], [], []

        def drain():
            live.extend(s for s in state_r.take(N=1000) if isinstance(s, types.idl(State)))
            diags.extend(s for s in diag_r.take(N=1000) if isinstance(s, types.idl(Diag)))
            logs.extend(r for r in log_r.take(N=1000) if hasattr(r, "msg"))

        # Discovery: wait until the node's readers have matched both writers.
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            if all(len(w.get_matched_subscriptions()) > 0 for w in writers.values()):
                break
            time.sleep(0.1)
        check(
            all(len(w.get_matched_subscriptions()) > 0 for w in writers.values()),
            "the node's subscriptions matched Cyclone's writers",
        )
        time.sleep(1.0)  # and its writers our readers (SEDP both ways)
        # Parameter services, called as rmw_cyclonedds does (16-byte request header).
        check_parameters(dp, check, ROOT / "config" / "ins_health.yaml", {
            "hardware_id": HARDWARE_ID,
            "error_model": "paper",
            "tau_w_nominal": 360.0,
            "tau_w_cells": 13,
            "use_sim_time": False,
            "ins_frame": "enu",
        })

        # Type hashes in the endpoints' discovery data (USER_DATA).
        check_type_hashes(dp, check, distro, own_hashes)

        t_start, s_start = time.monotonic(), sent[0][2]
        for topic, _, stamp, _, m in sent:
            due = t_start + (stamp - s_start) / 1e9 / speedup
            while (now := time.monotonic()) < due:
                drain()
                time.sleep(min(0.002, due - now))
            writers[topic].write(types.from_obj(Twist, m))
        end = time.monotonic() + 5
        while time.monotonic() < end and len(live) < len(expected):
            drain()
            time.sleep(0.01)
        time.sleep(0.5)
        drain()
        n_before_term = len(diags)
        t_term = time.monotonic()
        node.send_signal(signal.SIGTERM)
        try:
            rc = node.wait(timeout=5)
        except subprocess.TimeoutExpired:
            rc = None
        t_exit = time.monotonic() - t_term
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            drain()
            time.sleep(0.01)
    finally:
        if node.poll() is None:
            node.kill()
            node.wait()

    n_ins = sum(1 for m in sent if m[0] == "/ins/velocity")
    print(f"sent {len(sent)} samples ({n_ins} INS) over {seconds:.0f} s of flight at {speedup:g}x")
    print(f"received {len(live)} states (replay: {len(expected)}), {len(diags)} diagnostics arrays")
    check(rc == 0, f"node exited with status 0 after SIGTERM (status {rc}, {t_exit:.2f} s)")
    check(t_exit < 2.0, f"node exited within 2 s of SIGTERM ({t_exit:.2f} s)")

    # States: every replay state arrived, with the same stamps, and equal field by field.
    check(len(live) == len(expected), f"all {len(expected)} states received")
    by_stamp = {stamp_of(s): s for s in expected}
    compared = 0
    for i, a in enumerate(live):
        b = by_stamp.get(stamp_of(a))
        if b is None:
            check(False, f"live state {i} at {stamp_of(a)} ns has no replay counterpart")
            continue
        d = types.diff(State, a, b)
        # The reason texts quote statistics as of the last diagnostics period (node timer
        # in live, bag time in replay); INS accepted may lead by one (DDS keeps no order
        # across topics, so the INS sample stamped like the aid may already be counted).
        d = [x for x in d if not x.startswith(("message", "channels[0].message", "channels[1].message"))]
        d = [x for x in d if not (x.startswith("inputs.ins.accepted") and abs(a.inputs.ins.accepted - b.inputs.ins.accepted) <= 1)]
        if d:
            check(False, f"state {i}: {len(d)} fields differ from replay: {d[:5]}")
        compared += 1
    check(compared == len(live) and compared > 0, f"{compared} states equal to replay field by field")
    if live:
        last = live[-1]
        check([c.axis for c in last.channels] == ["east", "north"], "channels east, north")
        check(last.header.frame_id != "", f"frame_id set ({last.header.frame_id!r})")
        check(
            abs(last.inputs.ins.accepted - n_ins) <= 1,
            f"INS accepted {last.inputs.ins.accepted} of {n_ins} sent (loopback, best effort)",
        )
        for c in last.channels:
            check(c.tau_w_lo <= c.tau_w <= c.tau_w_hi, f"{c.axis}: tau_w {c.tau_w:.0f} s inside its interval")
            check(c.sigma_w_lo <= c.sigma_w <= c.sigma_w_hi, f"{c.axis}: sigma_w inside its interval")
            cov = list(c.covariance)
            check(all(cov[4 * r + k] == cov[4 * k + r] for r in range(4) for k in range(4)), f"{c.axis}: covariance symmetric")

    # Diagnostics: names, hardware id, levels consistent with the states, final status.
    names = {"ins_health: east channel", "ins_health: north channel", "ins_health: inputs", "ins_health: overall"}
    # 1 Hz of message time (header stamps), plus one on each level change.
    check(n_before_term >= int(seconds), f"{n_before_term} diagnostics arrays before SIGTERM (>= 1 Hz over {seconds:.0f} s)")
    check(all({s.name for s in d.status} == names for d in diags), "every array has the east, north, inputs and overall statuses")
    check(all(s.hardware_id == HARDWARE_ID for d in diags for s in d.status), f"hardware_id {HARDWARE_ID!r} (set with -p)")
    final = diags[n_before_term:]
    check(
        len(final) >= 1 and all(s.message.endswith("(node shutting down)") for s in final[-1].status),
        "a final diagnostics array at SIGTERM",
    )
    if final and live:
        fin = {s.name: s for s in final[-1].status}
        last = live[-1]
        for k, axis in enumerate(("east", "north")):
            st = fin[f"ins_health: {axis} channel"]
            check(st.level == bytes([last.channels[k].level]) or st.level == last.channels[k].level,
                  f"final {axis} diagnostics level {st.level!r} = state level {last.channels[k].level}")
            values = {kv.key: kv.value for kv in st.values}
            sigma = f"{last.channels[k].sigma_w / (3.141592653589793 / 180 / 3600):.6f}"
            check(values.get("sigma_w_deg_h") == sigma, f"final {axis} sigma_w_deg_h {values.get('sigma_w_deg_h')} = state {sigma}")
            for key in ("tau_w_s", "tau_w_lo_s", "tau_w_hi_s", "sigma_w_lo_deg_h", "sigma_w_hi_deg_h", "glr", "block_nis"):
                try:
                    float(values.get(key, "x"))
                    ok = True
                except ValueError:
                    ok = False
                check(ok, f"final {axis} {key} is a plain number ({values.get(key)!r})")
        inputs = {kv.key: kv.value for kv in fin["ins_health: inputs"].values}
        check(inputs.get("ins_accepted") == str(last.inputs.ins.accepted) or
              abs(int(inputs.get("ins_accepted", "-9")) - last.inputs.ins.accepted) <= 1,
              f"final ins_accepted {inputs.get('ins_accepted')} = state {last.inputs.ins.accepted}")
        check(inputs.get("aid_accepted") == str(last.inputs.aid.accepted),
              f"final aid_accepted {inputs.get('aid_accepted')} = state {last.inputs.aid.accepted}")

    # /rosout: the start record and one record per channel level change of the states.
    changes = []
    for k, axis in enumerate(("east", "north")):
        prev = 0
        for s in live:
            lv = s.channels[k].level
            if lv != prev:
                changes.append(f"{axis} channel: ")
                prev = lv
    check_rosout(logs, check, "ins_health", changes)

    if failures:
        print(f"{len(failures)} checks FAILED", flush=True)
        return 1
    print("cyclone interop: all checks passed", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
