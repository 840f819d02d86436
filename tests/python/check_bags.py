#!/usr/bin/env python3
"""Cross-check bags written by ins-health with independent decoders.

Usage: check_bags.py SAMPLE_DIR

SAMPLE_DIR is what `cargo run --example write_sample_bags -- SAMPLE_DIR` writes:
`sample.mcap` (bare MCAP), `sample_bag/` (rosbag2 directory) and `expected.json`
(per topic: type, message count, first log time, the first message's fields and the
type hash). Every message of both bags is decoded with

  (a) the `mcap` + `mcap-ros2-support` packages (from the schemas in the file), and
  (b) `rosbags` AnyReader, with the ins_health_msgs types registered from msg/msg/*.msg
      and the standard types from rosbags' Jazzy store,

and the counts, types, first messages and type hashes are compared with expected.json.
Exits non-zero on the first mismatch; prints one line per check.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

MSG_DIR = Path(__file__).resolve().parents[2] / 'msg' / 'msg'


def same(decoded: object, want: object, where: str) -> None:
    """Compare a decoded message (object or numpy array) with the JSON of the Rust value."""
    if isinstance(want, dict):
        for key, value in want.items():
            if not hasattr(decoded, key):
                raise AssertionError(f'{where}: decoded message has no field {key!r}')
            same(getattr(decoded, key), value, f'{where}.{key}')
    elif isinstance(want, list):
        items = list(decoded)  # lists, tuples and numpy arrays
        if len(items) != len(want):
            raise AssertionError(f'{where}: {len(items)} elements, expected {len(want)}')
        for i, (d, w) in enumerate(zip(items, want)):
            same(d, w, f'{where}[{i}]')
    elif isinstance(want, bool):
        if bool(decoded) is not want:
            raise AssertionError(f'{where}: {decoded!r} != {want!r}')
    elif isinstance(want, float):
        if not (float(decoded) == want or (math.isnan(want) and math.isnan(float(decoded)))):
            raise AssertionError(f'{where}: {decoded!r} != {want!r}')
    elif isinstance(want, int):
        if int(decoded) != want:
            raise AssertionError(f'{where}: {decoded!r} != {want!r}')
    elif decoded != want:
        raise AssertionError(f'{where}: {decoded!r} != {want!r}')


def check_counts(label: str, counts: dict[str, int], types: dict[str, str], expected: dict) -> None:
    for topic, exp in expected['topics'].items():
        if counts.get(topic) != exp['count']:
            raise AssertionError(f'{label}: {topic}: {counts.get(topic)} messages, expected {exp["count"]}')
        if types.get(topic) != exp['type']:
            raise AssertionError(f'{label}: {topic}: type {types.get(topic)}, expected {exp["type"]}')
    extra = set(counts) - set(expected['topics'])
    if extra:
        raise AssertionError(f'{label}: unexpected topics {sorted(extra)}')
    print(f'ok {label}: {sum(counts.values())} messages on {len(counts)} topics')


def check_mcap_ros2(path: Path, expected: dict) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    label = f'mcap-ros2-support {path.name}'
    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    firsts: dict[str, object] = {}
    with path.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == 'ros2', header.profile
        summary = reader.get_summary()
        assert summary is not None
        for ch in summary.channels.values():
            exp = expected['topics'][ch.topic]
            assert ch.message_encoding == 'cdr', ch.message_encoding
            assert summary.schemas[ch.schema_id].encoding == 'ros2msg'
            assert ch.metadata['topic_type_hash'] == exp['type_hash'], (ch.topic, ch.metadata)
            assert ch.metadata['offered_qos_profiles'].startswith('- history: keep_last\n')
        meta = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        assert len(meta) == 1 and 'serialized_metadata' in meta[0].metadata, meta
        assert meta[0].metadata.get('ROS_DISTRO') == 'jazzy', meta[0].metadata
        last = -1
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            assert message.log_time >= last
            last = message.log_time
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            types[channel.topic] = schema.name
            if channel.topic not in firsts:
                firsts[channel.topic] = decoded
                assert message.log_time == expected['topics'][channel.topic]['first_log_time']
    check_counts(label, counts, types, expected)
    for topic, exp in expected['topics'].items():
        same(firsts[topic], exp['first'], f'{label}: {topic}')
    print(f'ok {label}: first message of every topic matches expected.json')


def typestore_with_ours():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for msg in sorted(MSG_DIR.glob('*.msg')):
        types.update(get_types_from_msg(msg.read_text(), f'ins_health_msgs/msg/{msg.stem}'))
    store.register(types)
    return store


def check_rosbags(path: Path, expected: dict) -> None:
    from rosbags.highlevel import AnyReader

    label = f'rosbags AnyReader {path.name}'
    store = typestore_with_ours()
    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    firsts: dict[str, object] = {}
    with AnyReader([path], default_typestore=store) as reader:
        for conn in reader.connections:
            exp = expected['topics'][conn.topic]
            # our hash equals the one rosbags computes for the same type
            ours = exp['type_hash']
            theirs = store.hash_rihs01(conn.msgtype)
            if ours != theirs:
                raise AssertionError(f'{label}: {conn.msgtype}: hash {ours} != rosbags {theirs}')
            qos = conn.ext.offered_qos_profiles
            assert len(qos) == 1, (conn.topic, qos)
        last = -1
        for conn, timestamp, rawdata in reader.messages():
            assert timestamp >= last
            last = timestamp
            msg = reader.deserialize(rawdata, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            types[conn.topic] = conn.msgtype
            if conn.topic not in firsts:
                firsts[conn.topic] = msg
                assert timestamp == expected['topics'][conn.topic]['first_log_time']
            # and with the store that has our .msg files registered, independently of
            # the definitions embedded in the bag
            store.deserialize_cdr(rawdata, conn.msgtype)
    check_counts(label, counts, types, expected)
    for topic, exp in expected['topics'].items():
        same(firsts[topic], exp['first'], f'{label}: {topic}')
    print(f'ok {label}: first message of every topic matches expected.json; type hashes agree')


def check_rosbags_metadata(bag_dir: Path, expected: dict) -> None:
    from rosbags.rosbag2 import Reader

    with Reader(bag_dir) as reader:
        assert reader.message_count == sum(t['count'] for t in expected['topics'].values())
        assert reader.ros_distro == 'jazzy', reader.ros_distro
        topics = {c.topic: c for c in reader.connections}
        for topic, exp in expected['topics'].items():
            assert topics[topic].msgcount == exp['count']
            assert topics[topic].digest == exp['type_hash'], topics[topic].digest
    print(f'ok rosbags Reader {bag_dir.name}: metadata.yaml counts, ros_distro and hashes')


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__)
        return 2
    sample = Path(sys.argv[1])
    expected = json.loads((sample / 'expected.json').read_text())
    bare = sample / 'sample.mcap'
    bag_dir = sample / 'sample_bag'
    dir_mcaps = sorted(bag_dir.glob('*.mcap'))
    assert len(dir_mcaps) == 1, dir_mcaps
    check_mcap_ros2(bare, expected)
    check_mcap_ros2(dir_mcaps[0], expected)
    check_rosbags(bare, expected)
    check_rosbags(bag_dir, expected)
    check_rosbags_metadata(bag_dir, expected)
    print('all checks passed')
    return 0


if __name__ == '__main__':
    sys.exit(main())
