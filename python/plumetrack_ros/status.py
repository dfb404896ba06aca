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
STALE_S = {"SUPERVISOR_STATE": 3.0, "MAVROS_STATE": 3.0, "MAVROS_EXTENDED_STATE": 3.0, "DIAGNOSTICS": 3.0, "MAVROS_BATTERY": 5.0,
           "SIM_PLUME_MAP": 3.0}
DEFAULT_STALE_S = 1.0
#: Window of the rates, s.
RATE_WINDOW_S = 5.0
LEVELS = {0: "ok", 1: "warn", 2: "error", 3: "stale"}
#: Mission phases worth an alarm when entered.
ALARM_PHASES = ("HOLD", "FAILSAFE")


def finite(v):
    """``v`` if it is a finite number, else None (JSON has no NaN; the page's parser refuses it)."""
    return v if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None


def json_ready(obj):
    """``obj`` with every non-finite float replaced by None, for ``json.dumps(allow_nan=False)``."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    return obj


class Monitor:
    """Follows the graph's status topics on ``node`` (an rclpy node, or the stand-in's), and
    ``extra`` ones; topics in ``raw`` keep their newest message serialized (images). The last
    ``history`` transitions and alarms are kept (None: all, for a run's summary)."""

    def __init__(self, node, ns: str = "", extra: tuple[str, ...] = (), raw: tuple[str, ...] = (), history: int | None = 50):
        from . import ros

        self.ns = ns
        self.topics = list(dict.fromkeys([*WATCHED, *extra, *raw]))
        self.newest: dict[str, tuple[float, object]] = {}
        self.arrivals: dict[str, collections.deque] = {k: collections.deque() for k in self.topics}
        self.nodes: dict[str, tuple[float, int, str]] = {}  # hardware id → (seen, worst level, message)
        self.statuses: dict[str, tuple[float, dict]] = {}  # status name → (seen, status)
        self.transitions: collections.deque = collections.deque(maxlen=history)
        self.alarms: collections.deque = collections.deque(maxlen=None if history is None else 4 * history)
        self._was_stale: dict[str, bool] = {}
        self._node_level: dict[str, int] = {}
        for topic_id in self.topics:
            name, type_name = names.topic(topic_id, ns)
            cb = self._handler(topic_id, ros)
            if topic_id in raw:
                node.create_subscription(ros.get_message(type_name), name, cb, ros.topic_qos(topic_id), raw=True)
            else:
                node.create_subscription(ros.get_message(type_name), name, cb, ros.topic_qos(topic_id))

    def _handler(self, topic_id: str, ros):
        def on(msg) -> None:
            now = time.monotonic()
            m = msg if isinstance(msg, bytes) else ros.to_dict(msg)
            if topic_id == "SUPERVISOR_STATE":
                old = self.newest.get(topic_id)
                if old is None or old[1]["phase_name"] != m["phase_name"]:
                    self.transitions.append({"t": time.time(), "phase": m["phase_name"], "reason": m["reason"]})
                    if m["phase_name"] in ALARM_PHASES:
                        self._alarm("error" if m["phase_name"] == "FAILSAFE" else "warn", f"mission {m['phase_name']}: {m['reason']}")
            if topic_id == "MAVROS_STATE":
                old = self.newest.get(topic_id)
                if old is not None and old[1]["connected"] != m["connected"]:
                    self._alarm("error" if not m["connected"] else "ok", "FCU link " + ("back" if m["connected"] else "lost"))
            if topic_id == "DIAGNOSTICS":
                # one array per node and period: the node's worst status, and its message
                per: dict[str, tuple[int, str]] = {}
                for st in m["status"]:
                    node_id = st["hardware_id"] or st["name"].split(":")[0]
                    level = st["level"][0] if isinstance(st["level"], (bytes, bytearray)) else int(st["level"])  # rclpy: byte is bytes
                    self.statuses[st["name"]] = (now, {**st, "level": level})
                    if node_id not in per or level > per[node_id][0]:
                        per[node_id] = (level, st["message"] if level > 0 else "")
                for node_id, (level, text) in per.items():
                    self.nodes[node_id] = (now, level, text)
                    if level != self._node_level.get(node_id, 0) and (level > 0 or node_id in self._node_level):
                        self._alarm(LEVELS.get(level, "error"), f"{node_id}: {text or 'ok'}")
                    self._node_level[node_id] = level
            self.newest[topic_id] = (now, m)
            q = self.arrivals[topic_id]
            q.append(now)
            while q and q[0] < now - RATE_WINDOW_S:
                q.popleft()
        return on

    def _alarm(self, level: str, text: str) -> None:
        self.alarms.append({"t": time.time(), "level": level, "text": text})

    def check(self, now: float | None = None) -> None:
        """Notes as alarms the topics that went stale since the last check, and those back."""
        now = now or time.monotonic()
        for topic_id in self.topics:
            if topic_id not in self.newest:
                continue
            stale = self.stale(topic_id, now)
            if stale != self._was_stale.get(topic_id, False):
                self._alarm("warn" if stale else "ok", f"{names.resolve(names.TOPICS[topic_id]['name'], self.ns)} " + ("stale" if stale else "back"))
            self._was_stale[topic_id] = stale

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

    def msg(self, topic_id: str):
        got = self.newest.get(topic_id)
        return None if got is None else got[1]

    def summary(self) -> dict:
        """The operator's view, as plain values (JSON-ready); ``None`` where nothing came."""
        now = time.monotonic()
        st, bat, sup = self.msg("MAVROS_STATE"), self.msg("MAVROS_BATTERY"), self.msg("SUPERVISOR_STATE")
        act, pose, vel = self.msg("CONTROLLER_ACTION"), self.msg("MAVROS_LOCAL_POSE"), self.msg("MAVROS_LOCAL_VELOCITY")
        out = {
            "namespace": self.ns or "/",
            "link": None if st is None else {"connected": st["connected"], "mode": st["mode"], "armed": st["armed"],
                                              "stale": self.stale("MAVROS_STATE", now)},
            "battery": None if bat is None else {"percentage": finite(bat["percentage"] * 100.0), "voltage_v": finite(bat["voltage"]),
                                                  "stale": self.stale("MAVROS_BATTERY", now)},
            "mission": None if sup is None else {"phase": sup["phase_name"], "reason": sup["reason"], "controller": sup["controller"],
                                                  "time_in_phase_s": finite(sup["time_in_phase_s"]), "smoke_visible": sup["smoke_visible"],
                                                  "stale": self.stale("SUPERVISOR_STATE", now)},
            "controller": None if act is None else {"name": act["controller"], "action": act["action"], "smoke_visible": act["smoke_visible"],
                                                     "command_mps": [finite(act[k]) for k in ("forward_mps", "left_mps", "up_mps")],
                                                     "stale": self.stale("CONTROLLER_ACTION", now)},
            "perception": {"segment_rate_hz": round(self.rate("SMOKE_SEGMENT", now), 1), "stale": self.stale("SMOKE_SEGMENT", now)},
            "position_m": None if pose is None else [finite(pose["pose"]["position"][k]) for k in "xyz"],
            "velocity_mps": None if vel is None else [finite(vel["twist"]["linear"][k]) for k in "xyz"],
            "nodes": {n: {"alive": now - seen <= STALE_S["DIAGNOSTICS"], "level": LEVELS.get(level, str(level)), "message": text}
                      for n, (seen, level, text) in sorted(self.nodes.items())},
            "rates_hz": {k: round(self.rate(k, now), 1) for k in self.topics},
            "transitions": list(self.transitions),
            "alarms": list(self.alarms),
        }
        return out


def format_summary(s: dict) -> str:
    """``plumetrack status``'s text."""
    def flag(part: dict | None) -> str:
        return " (stale)" if part and part.get("stale") else ""

    def name(topic_id: str) -> str:
        return names.resolve(names.TOPICS[topic_id]["name"], s.get("namespace", "/"))

    lines = []
    link = s["link"]
    lines.append("link:        " + (f"no {name('MAVROS_STATE')}" if link is None else
                                    f"{'connected' if link['connected'] else 'DISCONNECTED'}, mode {link['mode']}, "
                                    f"{'armed' if link['armed'] else 'disarmed'}{flag(link)}"))
    bat = s["battery"]
    lines.append("battery:     " + (f"no {name('MAVROS_BATTERY')}" if bat is None else
                                    f"{bat['percentage']:.0f} %" if bat["percentage"] is not None else "unknown") +
                 ("" if bat is None or bat["voltage_v"] is None else f", {bat['voltage_v']:.1f} V") + flag(bat))
    m = s["mission"]
    lines.append("mission:     " + (f"no {name('SUPERVISOR_STATE')}" if m is None else
                                    f"{m['phase']} ({m['reason']}), {m['time_in_phase_s'] or 0:.1f} s in phase{flag(m)}"))
    c = s["controller"]
    lines.append("controller:  " + (f"no {name('CONTROLLER_ACTION')}" if c is None else
                                    f"{c['name']}, smoke {'visible' if c['smoke_visible'] else 'lost'}{flag(c)}"))
    p = s["perception"]
    lines.append(f"perception:  {name('SMOKE_SEGMENT')} {p['segment_rate_hz']:.1f} Hz{' (stale)' if p['stale'] else ''}")
    if s["position_m"] is not None:
        x, y, z = ("?" if v is None else f"{v:.1f}" for v in s["position_m"])
        lines.append(f"position:    x {x} m, y {y} m, z {z} m (map, ENU)")
    if not s["nodes"]:
        lines.append(f"nodes:       no {name('DIAGNOSTICS')}")
    for n, d in s["nodes"].items():
        lines.append(f"node:        {n}: {'alive' if d['alive'] else 'SILENT'}, {d['level']}" + (f" ({d['message']})" if d["message"] else ""))
    return "\n".join(lines)


class RunRecord:
    """The headless summary of a run for scripts and CI: the monitor looked at once a second
    (``sample``), then ``result()``: phases with their time, transitions, alarms, each topic's
    rate (min / mean / max over the samples after its first message, and min / median / max of
    its steady state, ``steady``) and the final view."""

    def __init__(self, mon: Monitor):
        self.mon = mon
        self.started = time.time()
        self.rates: dict[str, list[float]] = {k: [] for k in mon.topics}

    def sample(self, now: float | None = None) -> None:
        now = now or time.monotonic()
        self.mon.check(now)
        for k in self.mon.topics:
            if k in self.mon.newest:
                self.rates[k].append(self.mon.rate(k, now))

    @staticmethod
    def steady(v: list[float]) -> dict | None:
        """The rate samples of the steady state: from two rate windows after a topic's first
        message (its window full) to one window before the end (the graph stopping)."""
        w = int(RATE_WINDOW_S)
        v = v[2 * w:len(v) - w]
        if not v:
            return None
        m = sorted(v)
        return {"min": round(m[0], 2), "median": round(m[len(m) // 2], 2), "max": round(m[-1], 2), "samples": len(m)}

    def result(self) -> dict:
        end = time.time()
        trans = list(self.mon.transitions)
        phases: dict[str, float] = {}
        for a, b in zip(trans, trans[1:] + [{"t": end}]):
            phases[a["phase"]] = phases.get(a["phase"], 0.0) + max(0.0, min(b["t"], end) - max(a["t"], self.started))
        metrics = self.mon.msg("SIM_METRICS") if "SIM_METRICS" in self.mon.topics else None
        return {
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(self.started)),
            "duration_s": round(end - self.started, 2),
            "namespace": self.mon.ns or "/",
            "final_phase": trans[-1]["phase"] if trans else None,
            "phases_s": {k: round(v, 2) for k, v in phases.items()},
            "transitions": trans,
            "alarms": list(self.mon.alarms),
            "rates_hz": {names.resolve(names.TOPICS[k]["name"], self.mon.ns): {"min": round(min(v), 2), "mean": round(sum(v) / len(v), 2), "max": round(max(v), 2),
                                                   "samples": len(v), "steady": self.steady(v)}
                         for k, v in self.rates.items() if v},
            "silent_topics": [names.resolve(names.TOPICS[k]["name"], self.mon.ns) for k, v in self.rates.items() if not v],
            "metrics": metrics,
            "final": self.mon.summary(),
        }


def main(ns: str, wait_s: float, as_json: bool, watch_s: float = 0.0, until: list[str] | None = None,
         out: str | None = None) -> int:
    """One look (listen ``wait_s``, print), or with ``watch_s`` a run followed for up to that
    long, or until the mission is in one of ``until``, with its summary written to ``out``."""
    from . import ros
    from .serving import stop_on_signals

    stopped = stop_on_signals()  # a watch in a script's background stops on SIGINT/SIGTERM with its summary
    ros.rclpy.init()
    node = ros.rclpy.create_node("plumetrack_status")
    mon = Monitor(node, ns, extra=("SIM_METRICS",) if watch_s else (), history=None if watch_s else 50)
    if not watch_s:
        end = time.monotonic() + wait_s
        while time.monotonic() < end and not stopped.is_set():
            ros.rclpy.spin_once(node, timeout_sec=0.05)
        s = mon.summary()
        node.destroy_node()
        print(json.dumps(json_ready(s), indent=1, allow_nan=False) if as_json else format_summary(s))
        return 0 if s["link"] or s["mission"] else 1
    rec, end, next_sample, reached = RunRecord(mon), time.monotonic() + watch_s, 0.0, False
    seen_transitions = 0
    while time.monotonic() < end and not reached and not stopped.is_set():
        ros.rclpy.spin_once(node, timeout_sec=0.05)
        now = time.monotonic()
        if now >= next_sample:
            rec.sample(now)
            next_sample = now + 1.0
        for t in list(mon.transitions)[seen_transitions:]:
            print(f"{time.strftime('%H:%M:%S', time.localtime(t['t']))} {t['phase']}: {t['reason']}", flush=True)
        seen_transitions = len(mon.transitions)
        sup = mon.msg("SUPERVISOR_STATE")
        reached = bool(until) and sup is not None and sup["phase_name"] in until
    rec.sample()
    result = json_ready(rec.result())
    node.destroy_node()
    text = json.dumps(result, indent=1, allow_nan=False)
    if out:
        with open(out, "w") as f:
            f.write(text + "\n")
        print(f"plumetrack status: run summary in {out}")
    if as_json:
        print(text)
    else:
        print(format_summary(result["final"]))
    if until and not reached:
        print(f"plumetrack status: the mission was not {'/'.join(until)} within {watch_s:.0f} s", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main("", 3.0, "--json" in sys.argv))
