"""The node's parameter services called as rmw_cyclonedds calls them.

rmw_cyclonedds puts a 16-byte header (a client id and a sequence number, both 64-bit)
before the request's fields and expects the same header before the reply's; it sends
no related-sample-identity inline QoS (rmw_fastrtps does). The IDL types below are
rcl_interfaces' services as ROS 2 maps them to DDS (`rcl_interfaces::srv::dds_::X_`)
with that header as the first two members, so the bytes on the wire are those of a
Cyclone-based ROS 2 client (`ros2 param` on a Cyclone install).
"""

import time
from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

SRV = "rcl_interfaces::srv::dds_::"
MSG = "rcl_interfaces::msg::dds_::"


@dataclass
class ParameterValue(IdlStruct, typename=MSG + "ParameterValue_"):
    type: t.uint8 = 0
    bool_value: bool = False
    integer_value: t.int64 = 0
    double_value: t.float64 = 0.0
    string_value: str = ""
    byte_array_value: t.sequence[t.uint8] = field(default_factory=list)
    bool_array_value: t.sequence[bool] = field(default_factory=list)
    integer_array_value: t.sequence[t.int64] = field(default_factory=list)
    double_array_value: t.sequence[t.float64] = field(default_factory=list)
    string_array_value: t.sequence[str] = field(default_factory=list)


@dataclass
class Parameter(IdlStruct, typename=MSG + "Parameter_"):
    name: str
    value: ParameterValue


@dataclass
class FloatingPointRange(IdlStruct, typename=MSG + "FloatingPointRange_"):
    from_value: t.float64
    to_value: t.float64
    step: t.float64


@dataclass
class IntegerRange(IdlStruct, typename=MSG + "IntegerRange_"):
    from_value: t.int64
    to_value: t.int64
    step: t.uint64


@dataclass
class ParameterDescriptor(IdlStruct, typename=MSG + "ParameterDescriptor_"):
    name: str
    type: t.uint8
    description: str
    additional_constraints: str
    read_only: bool
    dynamic_typing: bool
    floating_point_range: t.sequence[FloatingPointRange, 1]
    integer_range: t.sequence[IntegerRange, 1]


@dataclass
class ListParametersResult(IdlStruct, typename=MSG + "ListParametersResult_"):
    names: t.sequence[str]
    prefixes: t.sequence[str]


@dataclass
class SetParametersResult(IdlStruct, typename=MSG + "SetParametersResult_"):
    successful: bool
    reason: str


@dataclass
class ListReq(IdlStruct, typename=SRV + "ListParameters_Request_"):
    client_id: t.uint64
    seq: t.int64
    prefixes: t.sequence[str]
    depth: t.uint64


@dataclass
class ListRep(IdlStruct, typename=SRV + "ListParameters_Response_"):
    client_id: t.uint64
    seq: t.int64
    result: ListParametersResult


@dataclass
class GetReq(IdlStruct, typename=SRV + "GetParameters_Request_"):
    client_id: t.uint64
    seq: t.int64
    names: t.sequence[str]


@dataclass
class GetRep(IdlStruct, typename=SRV + "GetParameters_Response_"):
    client_id: t.uint64
    seq: t.int64
    values: t.sequence[ParameterValue]


@dataclass
class DescribeReq(IdlStruct, typename=SRV + "DescribeParameters_Request_"):
    client_id: t.uint64
    seq: t.int64
    names: t.sequence[str]


@dataclass
class DescribeRep(IdlStruct, typename=SRV + "DescribeParameters_Response_"):
    client_id: t.uint64
    seq: t.int64
    descriptors: t.sequence[ParameterDescriptor]


@dataclass
class SetReq(IdlStruct, typename=SRV + "SetParameters_Request_"):
    client_id: t.uint64
    seq: t.int64
    parameters: t.sequence[Parameter]


@dataclass
class SetRep(IdlStruct, typename=SRV + "SetParameters_Response_"):
    client_id: t.uint64
    seq: t.int64
    results: t.sequence[SetParametersResult]


SERVICES = {
    "list_parameters": (ListReq, ListRep),
    "get_parameters": (GetReq, GetRep),
    "describe_parameters": (DescribeReq, DescribeRep),
    "set_parameters": (SetReq, SetRep),
}

CLIENT_ID = 0x1122334455667788


class ParamClient:
    """Requests and replies on `rq/<node>/<service>Request` / `rr/...Reply`."""

    def __init__(self, dp, node: str = "/ins_health"):
        qos = Qos(Policy.Reliability.Reliable(1_000_000_000), Policy.History.KeepLast(10))
        self.ends = {}
        for srv, (req, rep) in SERVICES.items():
            w = DataWriter(dp, Topic(dp, f"rq{node}/{srv}Request", req), qos=qos)
            r = DataReader(dp, Topic(dp, f"rr{node}/{srv}Reply", rep), qos=qos)
            self.ends[srv] = (w, r)
        self.seq = 0

    def matched(self, timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(len(w.get_matched_subscriptions()) > 0 and len(r.get_matched_publications()) > 0
                   for w, r in self.ends.values()):
                return True
            time.sleep(0.1)
        return False

    def call(self, srv: str, timeout: float = 5.0, **fields):
        req_t, rep_t = SERVICES[srv]
        w, r = self.ends[srv]
        self.seq += 1
        w.write(req_t(client_id=CLIENT_ID, seq=self.seq, **fields))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for rep in r.take(N=10):
                if isinstance(rep, rep_t) and rep.client_id == CLIENT_ID and rep.seq == self.seq:
                    return rep
            time.sleep(0.02)
        return None


def config_entries(path) -> list[tuple[str, bool]]:
    """Parameter keys of a generated parameters file (`    key: value  # ...`), each
    with whether it has a value (a key with none is an unset parameter)."""
    out = []
    for line in open(path, encoding="utf-8"):
        s = line.split("#", 1)[0]
        if s.startswith("    ") and ":" in s and s.strip():
            key, value = s.strip().split(":", 1)
            out.append((key, bool(value.strip())))
    return out


def config_keys(path) -> list[str]:
    """Parameter keys of a generated parameters file."""
    return [k for k, _ in config_entries(path)]


def check_parameters(dp, check, config_path, expect: dict) -> None:
    """list/get/describe return every parameter of the config with value and
    description; set_parameters on a read-only one is refused with a reason."""
    c = ParamClient(dp)
    check(c.matched(), "parameter services matched (rq/rr topics, Cyclone types)")
    rep = c.call("list_parameters", prefixes=[], depth=0)
    check(rep is not None, "list_parameters answered a request in rmw_cyclonedds's header mapping")
    if rep is None:
        return
    names = set(rep.result.names)
    # The file writes a few keys in their unit-suffix form (accel_sigma_mg); the node
    # declares the SI key (accel_sigma).
    keys, unset = [], set()
    for k, has_value in config_entries(config_path):
        bases = [n for n in names if k == n or k.startswith(n + "_")]
        keys.append(max(bases, key=len) if bases else k)
        if not has_value:
            unset.add(keys[-1])
    missing = [k for k in keys if k not in names]
    check(not missing and len(keys) > 40, f"list_parameters: all {len(keys)} parameters of the config ({len(names)} listed; missing {missing[:5]})")
    got = c.call("get_parameters", names=keys)
    check(got is not None and len(got.values) == len(keys), "get_parameters answered with one value per name")
    if got is not None:
        values = dict(zip(keys, got.values))
        check(all((v.type == 0) == (k in unset) for k, v in values.items()),
              f"get_parameters: every value set (type != NOT_SET) but the unset {sorted(unset)}")
        for k, want in expect.items():
            v = values.get(k)
            have = None if v is None else {1: v.bool_value, 2: v.integer_value, 3: v.double_value, 4: v.string_value}.get(v.type)
            ok = have == want or (isinstance(want, float) and isinstance(have, float) and abs(have - want) <= 1e-12 * abs(want))
            check(ok, f"get_parameters: {k} = {have!r} (expected {want!r})")
    d = c.call("describe_parameters", names=keys)
    check(d is not None and len(d.descriptors) == len(keys), "describe_parameters answered with one descriptor per name")
    if d is not None:
        bad = [x.name for x in d.descriptors if not x.description or "missing" in x.description]
        check(not bad, f"describe_parameters: every parameter has its description (without: {bad[:5]})")
        check(all(x.read_only for x in d.descriptors), "describe_parameters: every parameter read-only")
        by = {x.name: x for x in d.descriptors}
        check(all(by[k].type == 3 for k in unset if k in by), f"describe_parameters: the unset {sorted(unset)} declared as doubles")
        if "tau_w_cells" in by:
            r = list(by["tau_w_cells"].integer_range)
            check(len(r) == 1 and r[0].from_value == 3 and r[0].to_value == 200, f"tau_w_cells integer range {r}")
    s = c.call("set_parameters", parameters=[Parameter("aid_timeout", ParameterValue(type=3, double_value=9.0))])
    check(s is not None and len(s.results) == 1, "set_parameters answered")
    if s is not None and s.results:
        res = s.results[0]
        check(not res.successful and "read-only" in res.reason, f"set_parameters on aid_timeout refused: {res.reason!r}")


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32
    nanosec: t.uint32


@dataclass
class Log(IdlStruct, typename=MSG + "Log_"):
    stamp: Time
    level: t.uint8
    name: str
    msg: str
    file: str
    function: str
    line: t.uint32


def rosout_reader(dp):
    """A reader of `/rosout` with rcl's QoS (reliable, transient local, last 1000)."""
    qos = Qos(Policy.Reliability.Reliable(1_000_000_000), Policy.Durability.TransientLocal,
              Policy.History.KeepLast(1000))
    return DataReader(dp, Topic(dp, "rt/rosout", Log), qos=qos)


def check_rosout(records, check, node: str, level_changes: list[str]) -> None:
    """The node's start record and one INFO record per channel level change."""
    mine = [r for r in records if r.name == node]
    print(f"/rosout: {len(records)} records, {len(mine)} from logger {node!r}")
    check(any(r.level == 20 and " up: " in r.msg for r in mine), "/rosout: the node's start record (INFO)")
    texts = [r.msg for r in mine if r.level == 20]
    missing = [c for c in level_changes if not any(m.startswith(c) for m in texts)]
    check(not missing, f"/rosout: an INFO record for each of the {len(level_changes)} level changes (missing {missing[:3]})")
