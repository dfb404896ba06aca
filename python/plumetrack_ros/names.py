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
from pathlib import Path

GRAPH_FILE = Path(__file__).with_name("graph.json")
_graph = json.loads(GRAPH_FILE.read_text())

QOS: dict[str, dict] = _graph["qos"]
TOPICS: dict[str, dict] = _graph["topics"]
SERVICES: dict[str, dict] = _graph["services"]
#: Per autopilot (``ardupilot``, ``px4``): its mode names as MAVROS prints them, the pilot's
#: position-hold mode and the handover mode the supervisor commands in (``mavlink_wire::modes``).
AUTOPILOTS: dict[str, dict] = _graph["autopilots"]


def resolve(name: str, ns: str = "") -> str:
    """``name`` under the namespace ``ns`` ("" or "/drone1"): absolute names stay."""
    if name.startswith("/"):
        return name
    return f"{ns.rstrip('/')}/{name}"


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
