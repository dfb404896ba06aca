"""Cyclone DDS IDL classes built from the project's ROS 2 ``.msg``/``.srv`` files.

``msg_type("std_msgs/msg/Header")`` gives an ``IdlStruct`` class named the ROS 2 way
(``std_msgs::msg::dds_::Header_``); ``"pkg/srv/Name_Request"`` / ``"_Response"`` give the
halves of a service. ``from_json``/``to_json`` convert to and from plain dicts whose keys
are the ``.msg`` field names.
"""
from __future__ import annotations

import dataclasses
import os
import re
from functools import lru_cache
from pathlib import Path
from typing import Any

from cyclonedds.idl import IdlStruct, make_idl_struct, types

ROOT = Path(os.environ.get("PLUME_INTERFACES", Path(__file__).resolve().parents[2] / "interfaces" / "ros"))

PRIMITIVES = {
    "bool": bool,
    "byte": types.uint8,
    "char": types.uint8,
    "int8": types.int8,
    "uint8": types.uint8,
    "int16": types.int16,
    "uint16": types.uint16,
    "int32": types.int32,
    "uint32": types.uint32,
    "int64": types.int64,
    "uint64": types.uint64,
    "float32": types.float32,
    "float64": types.float64,
    "string": str,
    "wstring": str,
}


@dataclasses.dataclass
class Field:
    base: str  # primitive name or pkg/msg/Name
    name: str
    array: str | None  # None, "unbounded", "bounded", "fixed"
    size: int | None


def _text(type_name: str) -> str:
    m = re.fullmatch(r"([^/]+)/srv/(.+)_(Request|Response)", type_name)
    if m:
        pkg, srv, half = m.groups()
        text = (ROOT / pkg / "srv" / f"{srv}.srv").read_text()
        if text.startswith("---\n"):
            req, resp = "", text[4:]
        else:
            req, _, resp = text.partition("\n---\n")
        return req if half == "Request" else resp
    pkg, kind, name = type_name.split("/")
    path = ROOT / pkg / kind / f"{name}.msg"
    if not path.exists():
        raise KeyError(f"no definition for {type_name!r} at {path}")
    return path.read_text()


def parse_fields(type_name: str) -> list[Field]:
    """Fields of a message, as the Rust crate's ``definitions::parse_fields`` reads them."""
    pkg = type_name.split("/")[0]
    out = []
    for raw in _text(type_name).splitlines():
        line = raw.split("#")[0].strip()
        if not line:
            continue
        ty, *rest = line.split()
        if any("=" in t for t in rest):
            continue  # constant
        array, size = None, None
        if "[" in ty:
            ty, inner = ty[: ty.index("[")], ty[ty.index("[") + 1 : -1]
            if inner == "":
                array = "unbounded"
            elif inner.startswith("<="):
                array, size = "bounded", int(inner[2:])
            else:
                array, size = "fixed", int(inner)
        ty = ty.split("<=")[0]
        if ty in PRIMITIVES:
            base = ty
        elif ty == "Header":
            base = "std_msgs/msg/Header"
        elif "/" in ty:
            p, n = ty.split("/")
            base = f"{p}/msg/{n}"
        else:
            base = f"{pkg}/msg/{ty}"
        out.append(Field(base, rest[0], array, size))
    return out


def full_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of a message (MCAP, rosbag2): its own definition, then each
    message type it uses, once, after a line of 80 ``=`` and ``MSG: pkg/Name`` — as the Rust
    crate's ``definitions::full_definition``."""
    out = _text(type_name).rstrip() + "\n"
    seen, order, queue = set(), [], [type_name]
    while queue:
        for f in parse_fields(queue.pop(0)):
            if f.base not in PRIMITIVES and f.base not in seen:
                seen.add(f.base)
                order.append(f.base)
                queue.append(f.base)
    for dep in order:
        out += "=" * 80 + "\nMSG: " + dep.replace("/msg/", "/", 1) + "\n" + _text(dep).rstrip() + "\n"
    return out


def ros_type_name(dds_name: str) -> str | None:
    """``pkg::msg::dds_::Name_`` → ``pkg/msg/Name`` (None for a name not built that way)."""
    m = re.fullmatch(r"(\w+)::(msg|srv)::dds_::(\w+)_", dds_name)
    return f"{m.group(1)}/{m.group(2)}/{m.group(3)}" if m else None


def dds_type_name(type_name: str) -> str:
    pkg, kind, name = type_name.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def _element(base: str):
    return PRIMITIVES[base] if base in PRIMITIVES else msg_type(base)


def _annotation(f: Field):
    el = _element(f.base)
    if f.array is None:
        return el
    if f.array == "fixed":
        return types.array[el, f.size]
    if f.array == "bounded":
        return types.sequence[el, f.size]
    return types.sequence[el]


def field_annotations(type_name: str) -> dict[str, Any]:
    fields = parse_fields(type_name)
    if not fields:
        return {"structure_needs_at_least_one_member": types.uint8}
    return {f.name: _annotation(f) for f in fields}


@lru_cache(maxsize=None)
def msg_type(type_name: str) -> type[IdlStruct]:
    """The IdlStruct class of ``pkg/msg/Name`` (or a service half)."""
    cls_name = type_name.replace("/", "_")
    return make_idl_struct(cls_name, dds_type_name(type_name), field_annotations(type_name))


def from_json(type_name: str, value: dict) -> IdlStruct:
    """Builds an instance from a dict keyed by ``.msg`` field names."""
    fields = parse_fields(type_name)
    if not fields:
        return msg_type(type_name)(structure_needs_at_least_one_member=value.get("structure_needs_at_least_one_member", 0))
    kwargs = {}
    for f in fields:
        v = value[f.name]
        if f.base not in PRIMITIVES:
            v = [from_json(f.base, x) for x in v] if f.array else from_json(f.base, v)
        elif f.base == "float32" or f.base == "float64":
            v = [float(x) for x in v] if f.array else float(v)
        kwargs[f.name] = v
    return msg_type(type_name)(**kwargs)


def to_json(type_name: str, obj: IdlStruct) -> dict:
    fields = parse_fields(type_name)
    if not fields:
        return {"structure_needs_at_least_one_member": obj.structure_needs_at_least_one_member}
    out = {}
    for f in fields:
        v = getattr(obj, f.name)
        if f.base not in PRIMITIVES:
            v = [to_json(f.base, x) for x in v] if f.array else to_json(f.base, v)
        elif f.array:
            v = list(v)
        out[f.name] = v
    return out


def cdr_payload(obj: IdlStruct) -> bytes:
    """XCDR1 little-endian payload, without the 4-byte encapsulation header."""
    return obj.serialize(use_version_2=False)[4:]
