"""A bag written by the Humble build (`--features humble`) as Humble's rosbag2 reads it.

Humble's reader (rosbag2_storage's yaml.hpp, metadata up to version 5) takes
`offered_qos_profiles` as a string and parses that string as a YAML list of profiles
with the rmw numeric policies; on version 9's list it fails with "bad conversion".
This check reads metadata.yaml the same way, field by field as Humble's decoder does,
and the MCAP channels' metadata; then rosbags (an independent reader) reads the bag.

Usage: check_humble_bag.py BAG_DIR
"""

from __future__ import annotations

import sys
from pathlib import Path

from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from ruamel.yaml import YAML

sys.path.insert(0, str(Path(__file__).parent))
from harness import check, result  # noqa: E402

# The keys of a profile Humble's QoS decoder reads, and the numeric policy ranges
# (rmw_qos_history/reliability/durability/liveliness_policy_t).
PROFILE_KEYS = {"history", "depth", "reliability", "durability", "deadline", "lifespan",
                "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions"}
POLICIES = {"history": range(0, 4), "reliability": range(0, 4), "durability": range(0, 4),
            "liveliness": range(0, 5)}


def check_profiles(text: str, where: str) -> None:
    profiles = YAML(typ="safe").load(text) if text else []
    ok = isinstance(profiles, list) and len(profiles) >= 1
    for p in profiles if ok else []:
        ok &= isinstance(p, dict) and set(p) == PROFILE_KEYS
        ok &= all(isinstance(p.get(k), int) and p[k] in r for k, r in POLICIES.items())
        ok &= all(isinstance(p.get(k), dict) and set(p[k]) == {"sec", "nsec"}
                  for k in ("deadline", "lifespan", "liveliness_lease_duration"))
    check(ok, f"{where}: QoS profiles in Humble's form (numeric policies): {text[:60]!r}")


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__)
        return 2
    bag = Path(sys.argv[1])
    meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    check(meta["version"] == 5, f"metadata version {meta['version']} (Humble writes and reads 5)")
    for key in ("storage_identifier", "duration", "starting_time", "message_count",
                "topics_with_message_count", "relative_file_paths", "compression_format",
                "compression_mode", "files"):
        check(key in meta, f"metadata has {key}, which Humble's decoder reads")
    for key in ("custom_data", "ros_distro"):
        check(key not in meta, f"metadata has no {key} (version 6 and 8)")
    for t in meta["topics_with_message_count"]:
        tm = t["topic_metadata"]
        name = tm["name"]
        check(isinstance(tm["offered_qos_profiles"], str), f"{name}: offered_qos_profiles is a string")
        check_profiles(tm["offered_qos_profiles"], f"{name} (metadata.yaml)")
        check("type_description_hash" not in tm, f"{name}: no type_description_hash (version 7)")
    for f in meta["relative_file_paths"]:
        with open(bag / f, "rb") as fh:
            summary = make_reader(fh).get_summary()
        for c in summary.channels.values():
            check_profiles(c.metadata.get("offered_qos_profiles", ""), f"{c.topic} (MCAP channel)")
            check("topic_type_hash" not in c.metadata, f"{c.topic}: no topic_type_hash channel metadata")
    with Reader(bag) as r:
        n = sum(1 for _ in r.messages())
    check(n == meta["message_count"] and n > 0, f"rosbags reads {n} of {meta['message_count']} messages")
    return result()


if __name__ == "__main__":
    sys.exit(main())
