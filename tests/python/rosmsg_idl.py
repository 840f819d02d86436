"""Cyclone DDS (Python) IDL types built at run time from ROS 2 `.msg` definitions.

ROS 2 maps `pkg/msg/Name` to the DDS type `pkg::msg::dds_::Name_`, fields in order,
`T[N]` to an array, `T[]` and `T[<=N]` to sequences, `string` to a CDR string, `byte` to
an octet. `MsgTypes` reads `.msg` files and ROS 2 MCAP schema texts (a main definition
followed by `====` / `MSG: pkg/Name` blocks for its dependencies) and builds one
`IdlStruct` dataclass per message, so the test's Cyclone types come from the same
definitions as the node's, not from a hand copy.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types as pytypes
from pathlib import Path

from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t

PRIMITIVES = {
    "bool": bool,
    "byte": t.uint8,
    "char": t.uint8,
    "float32": t.float32,
    "float64": t.float64,
    "int8": t.int8,
    "uint8": t.uint8,
    "int16": t.int16,
    "uint16": t.uint16,
    "int32": t.int32,
    "uint32": t.uint32,
    "int64": t.int64,
    "uint64": t.uint64,
    "string": str,
}

FIELD = re.compile(
    r"^(?P<type>[A-Za-z0-9_/]+)(?P<bound><=\d+)?(?P<array>\[(?P<size><=)?(?P<n>\d*)\])?"
    r"\s+(?P<name>[a-z][a-z0-9_]*)(\s+.*)?$"
)

CONSTANT = re.compile(r"^\S+\s+[A-Z][A-Z0-9_]*\s*=")


@dataclasses.dataclass
class Field:
    name: str
    base: str  # primitive name or "pkg/Name"
    kind: str  # "scalar", "array", "sequence"
    size: int | None


def parse_fields(pkg: str, text: str) -> list[Field]:
    """Fields of one message definition; constants and comments skipped."""
    fields = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if CONSTANT.match(line):
            continue
        m = FIELD.match(line)
        if not m:
            raise ValueError(f"{pkg}: cannot parse field line {raw!r}")
        base = m["type"]
        if base not in PRIMITIVES:
            if "/" not in base:
                base = "std_msgs/Header" if base == "Header" else f"{pkg}/{base}"
            else:
                p, n = base.split("/", 1)
                base = f"{p}/{n.split('/')[-1]}"
        if m["array"] is None:
            kind, size = "scalar", None
        elif m["size"] or not m["n"]:
            kind, size = "sequence", int(m["n"]) if m["n"] else None
        else:
            kind, size = "array", int(m["n"])
        fields.append(Field(m["name"], base, kind, size))
    return fields


class MsgTypes:
    """Message definitions by full name (`pkg/Name`) and the IDL classes built from them."""

    def __init__(self) -> None:
        self.defs: dict[str, list[Field]] = {}
        self._classes: dict[str, type] = {}

    def add_msg_dir(self, pkg: str, directory: Path) -> None:
        for f in sorted(directory.glob("*.msg")):
            self.defs[f"{pkg}/{f.stem}"] = parse_fields(pkg, f.read_text())

    def add_schema(self, name: str, text: str) -> None:
        """A ROS 2 MCAP schema (`ros2msg`): the main type and its dependencies."""
        blocks = re.split(r"\n=+\n", "\n" + text)
        full = name.replace("/msg/", "/")
        for i, block in enumerate(blocks):
            if i == 0:
                body = block
            else:
                first, _, body = block.lstrip("\n").partition("\n")
                if not first.startswith("MSG: "):
                    raise ValueError(f"schema {name}: block without MSG: line")
                full = first[5:].strip().replace("/msg/", "/")
            self.defs.setdefault(full, parse_fields(full.split("/")[0], body))

    def idl(self, full: str) -> type:
        """The Cyclone class of `pkg/Name` (or `pkg/msg/Name`)."""
        full = full.replace("/msg/", "/")
        if full in self._classes:
            return self._classes[full]
        if full not in self.defs:
            raise KeyError(f"no definition of {full}")
        pkg, name = full.split("/")
        annotations = {}
        for f in self.defs[full]:
            base = PRIMITIVES.get(f.base) or self.idl(f.base)
            if f.kind == "array":
                annotations[f.name] = t.array[base, f.size]
            elif f.kind == "sequence":
                annotations[f.name] = t.sequence[base, f.size] if f.size else t.sequence[base]
            else:
                annotations[f.name] = base
        cls = pytypes.new_class(
            name,
            (IdlStruct,),
            {"typename": f"{pkg}::msg::dds_::{name}_"},
            lambda ns: ns.update({"__annotations__": annotations, "__module__": __name__}),
        )
        cls = dataclasses.dataclass(cls)
        self._classes[full] = cls
        return cls

    def from_obj(self, full: str, obj) -> object:
        """Convert a decoded message (attributes, e.g. mcap-ros2-support's) to the IDL class."""
        full = full.replace("/msg/", "/")
        cls = self.idl(full)
        kwargs = {}
        for f in self.defs[full]:
            v = getattr(obj, f.name)
            if f.base not in PRIMITIVES:
                v = [self.from_obj(f.base, x) for x in v] if f.kind != "scalar" else self.from_obj(f.base, v)
            elif f.kind != "scalar":
                v = list(v)
            kwargs[f.name] = v
        return cls(**kwargs)

    def diff(self, full: str, a, b, path: str = "") -> list[str]:
        """Field-by-field differences of two decoded messages (NaN equals NaN)."""
        full = full.replace("/msg/", "/")
        out = []
        for f in self.defs[full]:
            va, vb = getattr(a, f.name), getattr(b, f.name)
            p = f"{path}.{f.name}" if path else f.name
            if f.kind == "scalar":
                va, vb = [va], [vb]
            else:
                va, vb = list(va), list(vb)
                if len(va) != len(vb):
                    out.append(f"{p}: length {len(va)} vs {len(vb)}")
                    continue
            for i, (x, y) in enumerate(zip(va, vb)):
                q = p if f.kind == "scalar" else f"{p}[{i}]"
                if f.base not in PRIMITIVES:
                    out.extend(self.diff(f.base, x, y, q))
                elif not same(x, y):
                    out.append(f"{q}: {x!r} vs {y!r}")
        return out


def same(x, y) -> bool:
    if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
        return True
    return x == y
