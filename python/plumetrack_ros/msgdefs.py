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

from cyclonedds.idl import IdlMeta, IdlStruct, types



def definition_roots() -> list[Path]:
    """Where ``pkg/msg/Name.msg`` files are looked for, first match wins: the folders in
    ``PLUME_INTERFACES`` (``:``-separated), this source tree's ``interfaces/ros`` (an editable
    install, as scripts/setup.sh makes), then ``share/`` of every ``AMENT_PREFIX_PATH`` prefix
    (where ROS 2 installs ``plume_msgs`` built with colcon from ``interfaces/ros``)."""
    roots = [Path(p) for p in os.environ.get("PLUME_INTERFACES", "").split(":") if p]
    roots.append(Path(__file__).resolve().parents[2] / "interfaces" / "ros")
    roots += [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(":") if p]
    return roots


def _definition_file(pkg: str, kind: str, file_name: str) -> Path:
    tried = []
    for root in definition_roots():
        path = root / pkg / kind / file_name
        if path.exists():
            return path
        tried.append(str(path))
    raise KeyError(f"no definition {pkg}/{kind}/{file_name}; looked at " + ", ".join(tried) + " (set PLUME_INTERFACES to the folder holding plume_msgs/, std_msgs/, ...)")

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
    default: str | None = None  # the .msg file's default value, as written (``float64 w 1``)


def _text(type_name: str) -> str:
    m = re.fullmatch(r"([^/]+)/srv/(.+)_(Request|Response)", type_name)
    if m:
        pkg, srv, half = m.groups()
        text = _definition_file(pkg, "srv", f"{srv}.srv").read_text()
        if text.startswith("---\n"):
            req, resp = "", text[4:]
        else:
            req, _, resp = text.partition("\n---\n")
        return req if half == "Request" else resp
    pkg, kind, name = type_name.split("/")
    return _definition_file(pkg, kind, f"{name}.msg").read_text()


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
        out.append(Field(base, rest[0], array, size, " ".join(rest[1:]) or None))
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


ZERO = {"bool": False, "string": "", "wstring": "", "float32": 0.0, "float64": 0.0}


def _literal(f: Field):
    """The .msg default of a primitive field (``float64 w 1``, ``bool read_only false``)."""
    import yaml

    v = yaml.safe_load(f.default)
    if f.base in ("float32", "float64"):
        return [float(x) for x in v] if f.array else float(v)
    if f.base in ("string", "wstring"):
        return [str(x) for x in v] if f.array else str(v)
    return v


def _default(f: Field) -> dataclasses.Field:
    """A field's default, as rclpy's generated classes have: the .msg file's default value, else
    zero, empty, or a default message."""
    if f.base in PRIMITIVES and f.default is not None:
        value = _literal(f)
        return dataclasses.field(default_factory=lambda: list(value)) if isinstance(value, list) else dataclasses.field(default=value)
    if f.base in PRIMITIVES:
        zero = ZERO.get(f.base, 0)
        if f.array == "fixed":
            return dataclasses.field(default_factory=lambda: [zero] * f.size)
        return dataclasses.field(default_factory=list) if f.array else dataclasses.field(default=zero)
    if f.array == "fixed":
        return dataclasses.field(default_factory=lambda: [msg_type(f.base)() for _ in range(f.size)])
    return dataclasses.field(default_factory=list) if f.array else dataclasses.field(default_factory=msg_type(f.base))


def parse_constants(type_name: str) -> dict[str, Any]:
    """The constants of a message (``uint8 PHASE_IDLE=0``), as class attributes of rclpy's classes."""
    out = {}
    for raw in _text(type_name).splitlines():
        line = raw.split("#")[0].strip()
        m = re.fullmatch(r"(\w+)\s+(\w+)\s*=\s*(.+)", line)
        if not m:
            continue
        ty, name, value = m.groups()
        if ty in ("string", "wstring"):
            out[name] = value.strip().strip("'\"")
        elif ty in ("float32", "float64"):
            out[name] = float(value)
        elif ty == "bool":
            out[name] = value.strip().lower() in ("true", "1")
        else:
            out[name] = int(value, 0)
    return out


@lru_cache(maxsize=None)
def msg_type(type_name: str) -> type[IdlStruct]:
    """The IdlStruct class of ``pkg/msg/Name`` (or a service half): every field has rclpy's
    default, so ``Cls()`` and ``Cls(field=value)`` work as with rclpy's classes, and the
    message's constants are class attributes."""
    fields = parse_fields(type_name)
    ns = IdlMeta.__prepare__(type_name.replace("/", "_"), (IdlStruct,), typename=dds_type_name(type_name))
    if not fields:
        ns["__annotations__"]["structure_needs_at_least_one_member"] = types.uint8
        ns["structure_needs_at_least_one_member"] = 0
    for f in fields:
        ns["__annotations__"][f.name] = _annotation(f)
        ns[f.name] = _default(f)
    cls = dataclasses.dataclass(IdlMeta(type_name.replace("/", "_"), (IdlStruct,), ns))
    for name, value in parse_constants(type_name).items():
        setattr(cls, name, value)
    cls._type_name = type_name
    return cls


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
