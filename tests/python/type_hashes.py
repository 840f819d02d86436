"""The type hashes a node announces in its endpoints' USER_DATA, read by Cyclone DDS from
the discovery data (DCPSPublication, DCPSSubscription) as `ros2 topic info -v` reads them.

ROS 2 Iron and later put `typehash=RIHS01_<64 hex>;` in the USER_DATA of every reader
and writer (rmw_dds_common's encoding); Humble puts none. The hashes of the standard
types are the ones Jazzy ships (share/<package>/msg/*.json); the node's own types must
carry the hash its bags carry (`topic_type_hash`).
"""

from __future__ import annotations

import hashlib
import json
import re
import time

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription
from cyclonedds.qos import Policy

# Published by Jazzy (the same values as src/io/msgs/tests.rs and ros2-client's table).
JAZZY = {
    "geometry_msgs::msg::dds_::TwistStamped_": "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64",
    "diagnostic_msgs::msg::dds_::DiagnosticArray_": "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
    "rcl_interfaces::msg::dds_::Log_": "RIHS01_e28ce254ca8abc06abf92773b74602cdbf116ed34fbaf294fb9f81da9f318eac",
    "rcl_interfaces::msg::dds_::ParameterEvent_": "RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204",
}
# Endpoints rmw announces without a hash: the graph's own topic (its type description
# is not one ros2-client carries).
WITHOUT = {"ros_discovery_info"}
HASH = re.compile(r"typehash=(RIHS01_[0-9a-f]{64});")

# type_description_interfaces/msg/FieldType ids, and the unbounded-sequence offset.
UINT8, UINT64, STRING, SEQUENCE = 3, 9, 17, 144


def rihs01(type_name: str, fields: list[tuple[str, int]]) -> str:
    """REP-2016's hash of a type with scalar or sequence-of-scalar fields only (no
    nested types): SHA-256 of the canonical JSON rosidl computes it from. Written here
    from the REP, apart from both Rust implementations, to check what they announce."""
    desc = {
        "type_description": {
            "type_name": type_name,
            "fields": [
                {"name": n, "type": {"type_id": tid, "capacity": 0, "string_capacity": 0, "nested_type_name": ""}}
                for n, tid in fields
            ],
        },
        "referenced_type_descriptions": [],
    }
    text = json.dumps(desc, separators=(", ", ": "))
    return "RIHS01_" + hashlib.sha256(text.encode()).hexdigest()


# The request and response messages a service's request and reply endpoints announce
# (rmw_cyclonedds takes the request's and the response's type support).
SERVICE_MESSAGES = {
    "rcl_interfaces::srv::dds_::ListParameters_Request_":
        rihs01("rcl_interfaces/srv/ListParameters_Request", [("prefixes", STRING + SEQUENCE), ("depth", UINT64)]),
    "rcl_interfaces::srv::dds_::GetParameterTypes_Request_":
        rihs01("rcl_interfaces/srv/GetParameterTypes_Request", [("names", STRING + SEQUENCE)]),
    "rcl_interfaces::srv::dds_::GetParameterTypes_Response_":
        rihs01("rcl_interfaces/srv/GetParameterTypes_Response", [("types", UINT8 + SEQUENCE)]),
}


def node_endpoints(dp, seconds: float = 5.0):
    """(kind, topic, type, user_data) of every endpoint not of `dp`'s own participant."""
    own = dp.guid
    found = {}
    readers = {
        "writer": BuiltinDataReader(dp, BuiltinTopicDcpsPublication),
        "reader": BuiltinDataReader(dp, BuiltinTopicDcpsSubscription),
    }
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for kind, r in readers.items():
            for s in r.take(N=200):
                if getattr(s, "participant_key", own) == own:
                    continue
                ud = s.qos[Policy.Userdata]
                found[s.key] = (kind, s.topic_name, s.type_name, bytes(ud.data) if ud else b"")
        time.sleep(0.2)
    return list(found.values())


def check_type_hashes(dp, check, distro: str, own_types: dict[str, str]) -> None:
    """Every endpoint of the node announces its type hash (Jazzy) or none (Humble).
    `own_types`: DDS type name -> hash its bags carry."""
    endpoints = node_endpoints(dp)
    print(f"discovery data: {len(endpoints)} endpoints of the node")
    check(len(endpoints) >= 10, f"the node's endpoints seen in DCPSPublication/DCPSSubscription ({len(endpoints)})")
    if distro == "humble":
        with_hash = [(k, t) for k, t, _, ud in endpoints if b"typehash=" in ud]
        check(not with_hash, f"humble: no endpoint announces a type hash ({with_hash[:3]})")
        return
    expected = dict(JAZZY, **SERVICE_MESSAGES, **own_types)
    missing, wrong, checked = [], [], 0
    for kind, topic, type_name, ud in endpoints:
        m = HASH.search(ud.decode("utf-8", "replace"))
        if topic in WITHOUT:
            continue
        if not m:
            missing.append((kind, topic, ud))
            continue
        want = expected.get(type_name)
        if want is not None:
            checked += 1
            if m.group(1) != want:
                wrong.append((topic, type_name, m.group(1)))
    check(not missing, f"jazzy: every reader and writer announces typehash=RIHS01_...; (missing: {missing[:3]})")
    check(not wrong, f"jazzy: {checked} endpoints of known types carry Jazzy's, REP-2016's or the bags' hash (wrong: {wrong[:3]})")
    seen = {ty for _, _, ty, _ in endpoints}
    check(all(t in seen for t in SERVICE_MESSAGES), "the service messages checked against REP-2016 are among them")
    services = {t for _, t, ty, ud in endpoints if "::srv::" in ty and HASH.search(ud.decode("utf-8", "replace"))}
    check(len(services) >= 12, f"jazzy: the parameter services' request and reply topics carry hashes ({len(services)})")
    types = {ty for _, _, ty, _ in endpoints}
    check(all(t in types for t in own_types), f"the node's own types among its endpoints ({sorted(own_types)})")
