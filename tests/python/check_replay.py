#!/usr/bin/env python3
"""Cross-check the bags written by `ins-health replay` with independent decoders.

Usage: check_replay.py BAG SUMMARY.json [BAG SUMMARY.json ...]

BAG is a replay output (a bare `.mcap` or a rosbag2 directory), SUMMARY.json what
`ins-health replay --json` printed for it. Every message is decoded with

  (a) `mcap` + `mcap-ros2-support`, from the schemas embedded in the file, and
  (b) `rosbags` AnyReader with ins_health_msgs registered from msg/msg/*.msg,

and the counts of `/ins_health/state` and `/diagnostics` are compared with the summary;
the states carry both channels ("east", "north") and the diagnostics name their
statuses `ins_health: ...`. Exits non-zero on the first mismatch.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from check_bags import typestore_with_ours  # noqa: E402

INPUTS = ('/ins/velocity', '/aid/velocity')
CHANNEL_STATUS = ['ins_health: east channel', 'ins_health: north channel', 'ins_health: inputs']


def status_names(error_model: str) -> list[str]:
    """The statuses of every /diagnostics message, in order; the coupled model adds its own."""
    extra = ['ins_health: coupled model'] if error_model == 'coupled' else []
    return CHANNEL_STATUS + extra + ['ins_health: overall']


def check_state(msg, where: str) -> None:
    axes = [c.axis for c in msg.channels]
    if axes != ['east', 'north']:
        raise AssertionError(f'{where}: channels {axes}')
    if msg.level not in (0, 1, 2, 3):
        raise AssertionError(f'{where}: level {msg.level}')
    for c in msg.channels:
        if not (math.isfinite(c.tau_w) and c.tau_w_lo <= c.tau_w <= c.tau_w_hi):
            raise AssertionError(f'{where}: tau_w {c.tau_w} not in [{c.tau_w_lo}, {c.tau_w_hi}]')
        if len(c.covariance) != 16 or len(c.state) != 4:
            raise AssertionError(f'{where}: state/covariance sizes')


def check_diag(msg, where: str, error_model: str) -> None:
    names = [s.name for s in msg.status]
    if names != status_names(error_model):
        raise AssertionError(f'{where}: status names {names}')


def check_counts(label: str, counts: dict[str, int], summary: dict) -> None:
    want = {'/ins_health/state': summary['states'], '/diagnostics': summary['diagnostics']}
    for topic, n in want.items():
        if counts.get(topic) != n:
            raise AssertionError(f'{label}: {topic}: {counts.get(topic)} messages, summary says {n}')
    if sum(counts.get(t, 0) for t in INPUTS) != summary['input_messages']:
        raise AssertionError(f'{label}: input topics hold {counts}, summary says {summary["input_messages"]}')
    print(f'ok {label}: {sum(counts.values())} messages on {len(counts)} topics match the summary')


def check_mcap_ros2(mcap_path: Path, summary: dict) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    label = f'mcap-ros2-support {mcap_path.name}'
    counts: dict[str, int] = {}
    with mcap_path.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        for _schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            where = f'{label}: {channel.topic} at {message.log_time}'
            if channel.topic == '/ins_health/state':
                check_state(decoded, where)
            elif channel.topic == '/diagnostics':
                check_diag(decoded, where, summary['error_model'])
    check_counts(label, counts, summary)


def check_rosbags(path: Path, summary: dict) -> None:
    from rosbags.highlevel import AnyReader

    label = f'rosbags AnyReader {path.name}'
    store = typestore_with_ours()
    counts: dict[str, int] = {}
    with AnyReader([path], default_typestore=store) as reader:
        for conn in reader.connections:
            ours = conn.digest if hasattr(conn, 'digest') else None
            if conn.topic in ('/ins_health/state', '/diagnostics') and ours:
                theirs = store.hash_rihs01(conn.msgtype)
                if ours != theirs:
                    raise AssertionError(f'{label}: {conn.msgtype}: hash {ours} != rosbags {theirs}')
        for conn, timestamp, rawdata in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            msg = reader.deserialize(rawdata, conn.msgtype)
            where = f'{label}: {conn.topic} at {timestamp}'
            if conn.topic == '/ins_health/state':
                check_state(msg, where)
                store.deserialize_cdr(rawdata, conn.msgtype)
            elif conn.topic == '/diagnostics':
                check_diag(msg, where, summary['error_model'])
    check_counts(label, counts, summary)


def main() -> int:
    args = sys.argv[1:]
    if not args or len(args) % 2:
        print(__doc__)
        return 2
    for bag, summary_path in zip(args[0::2], args[1::2]):
        path = Path(bag)
        summary = json.loads(Path(summary_path).read_text())
        mcaps = sorted(path.glob('*.mcap')) if path.is_dir() else [path]
        assert len(mcaps) == 1, mcaps
        check_mcap_ros2(mcaps[0], summary)
        check_rosbags(path, summary)
    print('all replay checks passed')
    return 0


if __name__ == '__main__':
    sys.exit(main())
