"""The graph's topics, services and QoS presets, as the Rust side defines them.

``graph.json`` next to this file is the output of the ``plume_graph`` binary (from
``plume_runtime::names`` and ``plume_runtime::qos``); tests/python/test_ground_station.py fails
when it is out of date. Names are relative to a drone's namespace unless absolute:
:func:`resolve` puts them under one.

    TOPICS["SUPERVISOR_STATE"] == {"name": "supervisor/state", "type": "plume_msgs/msg/MissionState", "qos": "LATCHED"}
    SERVICES["SRV_SUPERVISOR_START"] == {"name": "supervisor/start", "type": "std_srvs/srv/Trigger"}
    QOS["LATCHED"] == {"reliability": "reliable", "durability": "transient_local", "history": "keep_last", "depth": 1, ...}
    AUTOPILOTS["px4"] == {"hold": "AUTO.LOITER", "handover": "OFFBOARD", "modes": ["MANUAL", ...]}
"""
from __future__ import annotations

import json
import re
from pathlib import Path

GRAPH_FILE = Path(__file__).with_name("graph.json")
_graph = json.loads(GRAPH_FILE.read_text())

QOS: dict[str, dict] = _graph["qos"]
TOPICS: dict[str, dict] = _graph["topics"]
SERVICES: dict[str, dict] = _graph["services"]
#: Per autopilot (``ardupilot``, ``px4``): its mode names as MAVROS prints them, the pilot's
#: position-hold mode and the handover mode the supervisor commands in (``mavlink_wire::modes``).
AUTOPILOTS: dict[str, dict] = _graph["autopilots"]


_NS_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def namespace(ns: str) -> str:
    """A drone's namespace as the tools hold it: "" for the root, else absolute and without a
    trailing slash (``drone1`` and ``/drone1/`` are ``/drone1``, as ``-r __ns:=`` takes them).
    Raises ValueError naming the bad token (rcl's rules: letters, digits, underscores, not
    starting with a digit)."""
    body = ns.strip("/")
    if not body:
        return ""
    for token in body.split("/"):
        if not _NS_TOKEN.fullmatch(token):
            raise ValueError(f"namespace {ns!r}: {token!r} is not a name (letters, digits and underscores, not starting with a digit)")
    return f"/{body}"


def namespace_arg(ns: str) -> str:
    """:func:`namespace` as an argparse ``type`` (its message, not argparse's generic one)."""
    import argparse

    try:
        return namespace(ns)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def resolve(name: str, ns: str = "") -> str:
    """``name`` under the namespace ``ns`` ("", "/drone1" or "drone1"; :func:`namespace`):
    absolute names stay."""
    if name.startswith("/"):
        return name
    return f"{namespace(ns)}/{name}"


def topic(topic_id: str, ns: str = "") -> tuple[str, str]:
    """(full name, type) of the graph's topic ``topic_id`` under ``ns``."""
    t = TOPICS[topic_id]
    return resolve(t["name"], ns), t["type"]


def service(service_id: str, ns: str = "") -> tuple[str, str]:
    """(full name, type) of the graph's service ``service_id`` under ``ns``."""
    s = SERVICES[service_id]
    return resolve(s["name"], ns), s["type"]


def by_name(name: str, ns: str = "") -> dict | None:
    """The topic whose full name under ``ns`` is ``name`` (or None): its type and QoS preset."""
    for t in TOPICS.values():
        if resolve(t["name"], ns) == name:
            return t
    return None
