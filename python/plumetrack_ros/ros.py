"""rclpy, or its stand-in: the one import the ground-station tools make.

    from plumetrack_ros.ros import rclpy, get_message, QoSProfile

Where ROS 2 is sourced (``rclpy`` and ``rosidl_runtime_py`` importable, and ``plume_msgs`` built
with colcon from ``interfaces/ros``), these are rclpy's own. Otherwise they come from
:mod:`plumetrack_ros.compat`, the same API over Cyclone DDS with the bytes rclpy on
rmw_cyclonedds_cpp sends. ``PLUMETRACK_BACKEND=cyclonedds`` forces the stand-in (to compare the
two where both exist). ``BACKEND`` says which is in use.

``to_dict(msg)`` / ``from_dict(cls, d)`` convert a message to and from a dict keyed by the
``.msg`` field names (JSON output of ``plumetrack echo``, requests of ``plumetrack call``).
"""
from __future__ import annotations

import os
from typing import Any

from . import names

try:
    if os.environ.get("PLUMETRACK_BACKEND", "") == "cyclonedds":
        raise ImportError("PLUMETRACK_BACKEND=cyclonedds")
    import rclpy  # type: ignore[no-redef]
    from rclpy.node import Node  # type: ignore[no-redef]
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # type: ignore[no-redef]
    from rosidl_runtime_py.convert import message_to_ordereddict  # type: ignore
    from rosidl_runtime_py.set_message import set_message_fields  # type: ignore
    from rosidl_runtime_py.utilities import get_message, get_service  # type: ignore[no-redef]

    BACKEND = "rclpy"

    def to_dict(msg) -> dict[str, Any]:
        return dict(message_to_ordereddict(msg))

    def from_dict(cls, d: dict[str, Any]):
        msg = cls()
        set_message_fields(msg, d)
        return msg

except ImportError:
    from . import compat as rclpy  # noqa: F811
    from .compat import (  # noqa: F401
        DurabilityPolicy,
        HistoryPolicy,
        Node,
        QoSProfile,
        ReliabilityPolicy,
        get_message,
        get_service,
        qos_profile_sensor_data,
    )
    from .msgdefs import from_json, to_json

    BACKEND = "cyclonedds"

    def to_dict(msg) -> dict[str, Any]:
        return to_json(type(msg)._type_name, msg)

    def from_dict(cls, d: dict[str, Any]):
        unknown = set(d) - set(cls.__annotations__)
        if unknown:
            raise ValueError(f"{cls._type_name} has no field {', '.join(sorted(unknown))} (fields: {', '.join(cls.__annotations__)})")
        return from_json(cls._type_name, _merge(to_json(cls._type_name, cls()), d))

    def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
        """``base`` with ``over``'s values, nested dicts merged (fields not given keep defaults)."""
        out = dict(base)
        for k, v in over.items():
            out[k] = _merge(base[k], v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
        return out


def qos_of(preset: str) -> QoSProfile:
    """The rclpy QoS profile of one of the graph's presets (``names.QOS``, exported by the Rust
    side): ``SENSOR``, ``RELIABLE``, ``RELIABLE_LAST``, ``LATCHED``, ``SERVICES``, ..."""
    q = names.QOS[preset]
    return QoSProfile(
        depth=q["depth"],
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE if q["reliability"] == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if q["durability"] == "transient_local" else DurabilityPolicy.VOLATILE,
    )


def topic_qos(topic_id: str) -> QoSProfile:
    """The QoS of the graph's topic ``topic_id`` (``names.TOPICS``), as both ends use it."""
    return qos_of(names.TOPICS[topic_id]["qos"])
