"""The mission from the ground station: follow ``supervisor/state``, start or abort the mission,
hand the vehicle over in a flight mode (as the pilot does), print a run's metrics.

    python -m plumetrack_ros.mission wait WAIT_FOR_GUIDED --timeout 30
    python -m plumetrack_ros.mission wait DONE,FAILSAFE --timeout 90 --fail-on FAILSAFE
    python -m plumetrack_ros.mission follow                   # print every transition until Ctrl-C
    python -m plumetrack_ros.mission set-mode GUIDED          # /mavros/set_mode once connected, like a pilot's switch
    python -m plumetrack_ros.mission start | abort            # supervisor/start, supervisor/abort
    python -m plumetrack_ros.mission report runs/S-pid        # report.json of plume_sim: ours vs the paper

``wait`` prints every transition (phase and reason) it sees and exits 0 when the state is one of
those named (and, with ``--reason TEXT``, its reason contains TEXT: a state that an earlier one
shares its phase with, such as the pilot's takeback, cannot be mistaken for it), 1 when it is one
of ``--fail-on`` or on timeout, 2 when the supervisor is not found.
Written against rclpy's API (``plumetrack_ros.ros``: rclpy where ROS 2 is sourced, else Cyclone DDS
with ROS 2 naming, when the nodes run with RMW_IMPLEMENTATION=rmw_cyclonedds_cpp for their
services to answer it); run inside scripts/netns.sh here. Also ``plumetrack mission ...``.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from . import names

METRICS = [("mean_dm_pct", "mu_m %"), ("max_dm_pct", "d_m,max %"), ("mean_dc_pct", "mu_c %"), ("max_dc_pct", "d_c,max %"), ("t_r_pct", "t_R %")]


def _node(name: str):
    from . import ros

    if not ros.rclpy.ok():
        ros.rclpy.init()
    return ros, ros.rclpy.create_node(name)


def wait(states: list[str], fail_on: list[str], timeout_s: float, ns: str, reason: str = "") -> int:
    from . import names

    ros, node = _node("plumetrack_mission")
    topic, type_name = names.topic("SUPERVISOR_STATE", ns)
    got: list = []
    node.create_subscription(ros.get_message(type_name), topic, got.append, ros.topic_qos("SUPERVISOR_STATE"))
    found_by = time.monotonic() + min(timeout_s, 20.0 if states else 3600.0)
    while node.count_publishers(topic) == 0:
        if time.monotonic() > found_by:
            print(f"mission: no {topic} publisher", file=sys.stderr)
            return 2
        ros.rclpy.spin_once(node, timeout_sec=0.05)
    last = None
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        ros.rclpy.spin_once(node, timeout_sec=0.05)
        while got:
            m = got.pop(0)
            key = (m.phase_name, m.reason)
            if key != last:
                last = key
                print(f"supervisor: {m.phase_name} ({m.reason})", flush=True)
            if m.phase_name in fail_on:
                return 1
            if m.phase_name in states and reason in m.reason:
                return 0
    print(f"mission: not {'/'.join(states)} within {timeout_s:.0f} s (last: {last[0] if last else 'nothing'})", file=sys.stderr)
    return 1


def wait_connected(timeout_s: float, ns: str = "") -> bool:
    """Waits for mavros/state (under ``ns``) to say connected (the bridge hears the FCU's heartbeat)."""
    from . import names

    ros, node = _node("plumetrack_mission")
    topic, type_name = names.topic("MAVROS_STATE", ns)
    connected: list[bool] = []
    node.create_subscription(ros.get_message(type_name), topic, lambda m: connected.append(m.connected), ros.topic_qos("MAVROS_STATE"))
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        ros.rclpy.spin_once(node, timeout_sec=0.05)
        if any(connected):
            return True
    return False


def call(service: str, srv_type: str, request: dict, timeout_s: float) -> dict:
    """Calls ``service`` (a full name) with ``request`` (a dict); the response as a dict."""
    ros, node = _node("plumetrack_mission")
    srv = ros.get_service(srv_type)
    client = node.create_client(srv, service)
    if not client.wait_for_service(timeout_sec=timeout_s):
        raise TimeoutError(f"service {service} not available")
    future = client.call_async(ros.from_dict(srv.Request, request))
    ros.rclpy.spin_until_future_complete(node, future, timeout_sec=timeout_s)
    if not future.done():
        raise TimeoutError(f"no reply from {service} within {timeout_s} s")
    return ros.to_dict(future.result())


def report(run_dir: Path) -> int:
    path = run_dir / "report.json"
    if not path.exists():
        print(f"mission: {path}: no report (did plume_sim run with run.report_dir?)", file=sys.stderr)
        return 1
    r = json.loads(path.read_text())
    paper = r.get("paper") or {}
    fmt = lambda v: "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.1f}"
    print(f"run {run_dir}: scenario {r['scenario']}, controller {r['controller']}, {r['samples']} samples, L_ref {fmt(r['l_ref_m'])} m")
    print(f"  {'metric':<10} {'this run':>9} {'paper':>14}")
    for key, label in METRICS:
        p = paper.get(key)
        ptxt = f"{p[0]:.1f} ± {p[1]:.1f}" if isinstance(p, list) and len(p) == 2 else "—"
        print(f"  {label:<10} {fmt(r['metrics'].get(key)):>9} {ptxt:>14}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="mission", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ns", default="", type=names.namespace_arg, help="the drone's namespace (e.g. /drone1): its supervisor and mavros")
    sub = ap.add_subparsers(dest="verb", required=True)
    w = sub.add_parser("wait")
    w.add_argument("states", help="comma-separated phase names")
    w.add_argument("--fail-on", default="", help="comma-separated phase names that mean failure")
    w.add_argument("--reason", default="", help="and the state's reason contains this text")
    w.add_argument("--timeout", type=float, default=30.0)
    sub.add_parser("follow")
    m = sub.add_parser("set-mode")
    m.add_argument("mode")
    m.add_argument("--timeout", type=float, default=10.0)
    for verb in ("start", "abort"):
        sub.add_parser(verb).add_argument("--timeout", type=float, default=10.0)
    rp = sub.add_parser("report")
    rp.add_argument("run_dir", type=Path)
    a = ap.parse_args(argv)
    ns = a.ns
    try:
        if a.verb == "follow":
            try:
                return wait([], [], float("inf"), ns)
            except KeyboardInterrupt:
                return 0
        if a.verb == "wait":
            return wait(a.states.split(","), [s for s in a.fail_on.split(",") if s], a.timeout, ns, a.reason)
        if a.verb == "set-mode":
            if not wait_connected(a.timeout, ns):
                print(f"mission: {names.topic('MAVROS_STATE', ns)[0]} not connected within {a.timeout:.0f} s", file=sys.stderr)
                return 1
            r = call(*names.service("SRV_MAVROS_SET_MODE", ns), {"base_mode": 0, "custom_mode": a.mode}, a.timeout)
            print(f"set_mode {a.mode}: {'sent' if r['mode_sent'] else 'refused'}")
            return 0 if r["mode_sent"] else 1
        if a.verb in ("start", "abort"):
            r = call(*names.service(f"SRV_SUPERVISOR_{a.verb.upper()}", ns), {}, a.timeout)
            print(f"supervisor/{a.verb}: {r['message']}")
            return 0 if r["success"] else 1
        return report(a.run_dir)
    except TimeoutError as e:
        print(f"mission: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
