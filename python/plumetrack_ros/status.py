"""What the ground station knows about a drone, from the graph's topics: ``Monitor`` keeps the
newest message of each with when it came and its rate; ``summary()`` turns that into the
operator's view (link, mode, armed, battery, mission state, controller, perception rate, each
node alive). ``plumetrack status`` prints one; the dashboard and the headless run summary read
the same ``Monitor``.
"""
from __future__ import annotations

import collections
import json
import math
import sys
import time

from . import names

#: The graph's topics the monitor follows.
WATCHED = ["MAVROS_STATE", "MAVROS_EXTENDED_STATE", "MAVROS_BATTERY", "MAVROS_LOCAL_POSE", "MAVROS_LOCAL_VELOCITY",
           "SUPERVISOR_STATE", "CONTROLLER_ACTION", "SMOKE_SEGMENT", "DIAGNOSTICS"]
#: A topic whose newest message is older than this is stale, s (a 1 Hz latched state is not).
STALE_S = {"SUPERVISOR_STATE": 3.0, "MAVROS_STATE": 3.0, "MAVROS_EXTENDED_STATE": 3.0, "DIAGNOSTICS": 3.0, "MAVROS_BATTERY": 5.0}
DEFAULT_STALE_S = 1.0
#: Window of the rates, s.
RATE_WINDOW_S = 5.0
LEVELS = {0: "ok", 1: "warn", 2: "error", 3: "stale"}


class Monitor:
    """Follows the graph's status topics on ``node`` (an rclpy node, or the stand-in's)."""

    def __init__(self, node, ns: str = ""):
        from . import ros

        self.ns = ns
        self.newest: dict[str, tuple[float, dict]] = {}
        self.arrivals: dict[str, collections.deque] = {k: collections.deque() for k in WATCHED}
        self.nodes: dict[str, tuple[float, int, str]] = {}  # hardware id → (seen, worst level, message)
        self.transitions: collections.deque = collections.deque(maxlen=50)
        for topic_id in WATCHED:
            name, type_name = names.topic(topic_id, ns)
            node.create_subscription(ros.get_message(type_name), name, self._handler(topic_id, ros), ros.topic_qos(topic_id))

    def _handler(self, topic_id: str, ros):
        def on(msg) -> None:
            now = time.monotonic()
            m = ros.to_dict(msg)
            if topic_id == "SUPERVISOR_STATE":
                old = self.newest.get(topic_id)
                if old is None or old[1]["phase_name"] != m["phase_name"]:
                    self.transitions.append({"t": time.time(), "phase": m["phase_name"], "reason": m["reason"]})
            if topic_id == "DIAGNOSTICS":
                # one array per node and period: the node's worst status, and its message
                per: dict[str, tuple[int, str]] = {}
                for st in m["status"]:
                    node_id = st["hardware_id"] or st["name"].split(":")[0]
                    level = st["level"][0] if isinstance(st["level"], (bytes, bytearray)) else int(st["level"])  # rclpy: byte is bytes
                    if node_id not in per or level > per[node_id][0]:
                        per[node_id] = (level, st["message"] if level > 0 else "")
                for node_id, (level, text) in per.items():
                    self.nodes[node_id] = (now, level, text)
            self.newest[topic_id] = (now, m)
            q = self.arrivals[topic_id]
            q.append(now)
            while q and q[0] < now - RATE_WINDOW_S:
                q.popleft()
        return on

    def age(self, topic_id: str, now: float | None = None) -> float | None:
        got = self.newest.get(topic_id)
        return None if got is None else (now or time.monotonic()) - got[0]

    def rate(self, topic_id: str, now: float | None = None) -> float:
        now = now or time.monotonic()
        q = [t for t in self.arrivals[topic_id] if t >= now - RATE_WINDOW_S]
        if len(q) < 2:
            return 0.0
        return (len(q) - 1) / max(q[-1] - q[0], 1e-6)

    def stale(self, topic_id: str, now: float | None = None) -> bool:
        a = self.age(topic_id, now)
        return a is None or a > STALE_S.get(topic_id, DEFAULT_STALE_S)

    def msg(self, topic_id: str) -> dict | None:
        got = self.newest.get(topic_id)
        return None if got is None else got[1]

    def summary(self) -> dict:
        """The operator's view, as plain values (JSON-ready); ``None`` where nothing came."""
        now = time.monotonic()
        st, bat, sup = self.msg("MAVROS_STATE"), self.msg("MAVROS_BATTERY"), self.msg("SUPERVISOR_STATE")
        act, pose, vel = self.msg("CONTROLLER_ACTION"), self.msg("MAVROS_LOCAL_POSE"), self.msg("MAVROS_LOCAL_VELOCITY")
        finite = lambda v: v if isinstance(v, (int, float)) and math.isfinite(v) else None
        out = {
            "link": None if st is None else {"connected": st["connected"], "mode": st["mode"], "armed": st["armed"],
                                              "stale": self.stale("MAVROS_STATE", now)},
            "battery": None if bat is None else {"percentage": finite(bat["percentage"] * 100.0), "voltage_v": finite(bat["voltage"]),
                                                  "stale": self.stale("MAVROS_BATTERY", now)},
            "mission": None if sup is None else {"phase": sup["phase_name"], "reason": sup["reason"], "controller": sup["controller"],
                                                  "time_in_phase_s": finite(sup["time_in_phase_s"]), "smoke_visible": sup["smoke_visible"],
                                                  "stale": self.stale("SUPERVISOR_STATE", now)},
            "controller": None if act is None else {"name": act["controller"], "action": act["action"], "smoke_visible": act["smoke_visible"],
                                                     "command_mps": [act["forward_mps"], act["left_mps"], act["up_mps"]],
                                                     "stale": self.stale("CONTROLLER_ACTION", now)},
            "perception": {"segment_rate_hz": round(self.rate("SMOKE_SEGMENT", now), 1), "stale": self.stale("SMOKE_SEGMENT", now)},
            "position_m": None if pose is None else [pose["pose"]["position"][k] for k in "xyz"],
            "velocity_mps": None if vel is None else [vel["twist"]["linear"][k] for k in "xyz"],
            "nodes": {n: {"alive": now - seen <= STALE_S["DIAGNOSTICS"], "level": LEVELS.get(level, str(level)), "message": text}
                      for n, (seen, level, text) in sorted(self.nodes.items())},
            "rates_hz": {k: round(self.rate(k, now), 1) for k in WATCHED},
            "transitions": list(self.transitions),
        }
        return out


def format_summary(s: dict) -> str:
    """``plumetrack status``'s text."""
    def flag(part: dict | None) -> str:
        return " (stale)" if part and part.get("stale") else ""

    lines = []
    link = s["link"]
    lines.append("link:        " + ("no /mavros/state" if link is None else
                                    f"{'connected' if link['connected'] else 'DISCONNECTED'}, mode {link['mode']}, "
                                    f"{'armed' if link['armed'] else 'disarmed'}{flag(link)}"))
    bat = s["battery"]
    lines.append("battery:     " + ("no /mavros/battery" if bat is None else
                                    f"{bat['percentage']:.0f} %" if bat["percentage"] is not None else "unknown") +
                 ("" if bat is None or bat["voltage_v"] is None else f", {bat['voltage_v']:.1f} V") + flag(bat))
    m = s["mission"]
    lines.append("mission:     " + ("no supervisor/state" if m is None else
                                    f"{m['phase']} ({m['reason']}), {m['time_in_phase_s'] or 0:.1f} s in phase{flag(m)}"))
    c = s["controller"]
    lines.append("controller:  " + ("no controller/action" if c is None else f"{c['name']}, smoke {'visible' if c['smoke_visible'] else 'lost'}{flag(c)}"))
    p = s["perception"]
    lines.append(f"perception:  smoke/segment {p['segment_rate_hz']:.1f} Hz{' (stale)' if p['stale'] else ''}")
    if s["position_m"] is not None:
        x, y, z = s["position_m"]
        lines.append(f"position:    x {x:.1f} m, y {y:.1f} m, z {z:.1f} m (map, ENU)")
    if not s["nodes"]:
        lines.append("nodes:       no /diagnostics")
    for n, d in s["nodes"].items():
        lines.append(f"node:        {n}: {'alive' if d['alive'] else 'SILENT'}, {d['level']}" + (f" ({d['message']})" if d["message"] else ""))
    return "\n".join(lines)


def main(ns: str, wait_s: float, as_json: bool) -> int:
    from . import ros

    ros.rclpy.init()
    node = ros.rclpy.create_node("plumetrack_status")
    mon = Monitor(node, ns)
    end = time.monotonic() + wait_s
    while time.monotonic() < end:
        ros.rclpy.spin_once(node, timeout_sec=0.05)
    s = mon.summary()
    node.destroy_node()
    print(json.dumps(s, indent=1) if as_json else format_summary(s))
    return 0 if s["link"] or s["mission"] else 1


if __name__ == "__main__":
    sys.exit(main("", 3.0, "--json" in sys.argv))
