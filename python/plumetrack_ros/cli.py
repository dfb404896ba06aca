"""``plumetrack``: the ground station's command line.

    plumetrack status [--ns /drone1] [--json]        one look at the drone: link, mode, battery, mission, nodes
    plumetrack status --watch 120 --until DONE --out run.json   a run followed, summarised as JSON
    plumetrack dashboard [--port 8780]                the live web dashboard (prints its URL with the token)
    plumetrack foxglove [--port 8765]                 the graph served to Foxglove (its WebSocket protocol)
    plumetrack echo supervisor/state [--count 1]      a topic as JSON lines (type and QoS from the graph)
    plumetrack call supervisor/start                  a service: supervisor/start|abort, controller/select pid,
    plumetrack call controller/select pid               /mavros/set_mode GUIDED, /mavros/cmd/arming true,
    plumetrack call /mavros/set_mode GUIDED             or any service with a JSON request and --type
    plumetrack mission wait DONE --timeout 90         the mission tools (python -m plumetrack_ros.mission)
    plumetrack topic info /parameter_events -v        ros2 topic echo/pub/info
    plumetrack param get /plume_controller pid.kh      ros2 param list/get/set/describe/dump
    plumetrack bag record runs/b                       MCAP recording and replay

Topic and service names are the graph's (``plumetrack_ros.names``, exported by the Rust side),
relative to ``--ns`` unless absolute. Built on rclpy's API (:mod:`plumetrack_ros.ros`): rclpy
itself where ROS 2 is sourced, else Cyclone DDS with ROS 2 naming (the nodes then answer services
when they run with ``RMW_IMPLEMENTATION=rmw_cyclonedds_cpp``).
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from . import names

#: The request field a bare value fills, for the services an operator calls by hand.
SHORTHAND = {
    "SRV_CONTROLLER_SELECT": "controller",
    "SRV_MAVROS_SET_MODE": "custom_mode",
    "SRV_MAVROS_ARMING": "value",
}


def _ros():
    from . import ros

    return ros


def find_topic(name: str, ns: str, type_name: str | None) -> tuple[str, str, str]:
    """(full name, type, QoS preset) of ``name``: from the graph, or ``--type`` for other topics."""
    full = names.resolve(name, ns)
    t = names.by_name(full, ns)
    if t is not None:
        return full, type_name or t["type"], t["qos"]
    if type_name is None:
        raise SystemExit(f"plumetrack: {full} is not a topic of the graph; give its type with --type pkg/msg/Name")
    return full, type_name, "RELIABLE"


def echo(a: argparse.Namespace) -> int:
    ros = _ros()
    full, type_name, preset = find_topic(a.topic, a.ns, a.type)
    ros.rclpy.init()
    node = ros.rclpy.create_node("plumetrack_echo")
    seen = [0]

    def show(msg) -> None:
        print(json.dumps(ros.to_dict(msg)), flush=True)
        seen[0] += 1

    node.create_subscription(ros.get_message(type_name), full, show, ros.qos_of(a.qos or preset))
    end = time.monotonic() + a.timeout if a.timeout else float("inf")
    try:
        while (a.count == 0 or seen[0] < a.count) and time.monotonic() < end:
            ros.rclpy.spin_once(node, timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    node.destroy_node()
    if a.count and seen[0] < a.count:
        print(f"plumetrack: {seen[0]} of {a.count} messages on {full} within {a.timeout:.0f} s", file=sys.stderr)
        return 1
    return 0


def parse_request(service_id: str | None, values: list[str]) -> dict:
    """The request as a dict: one JSON object, ``field:=value`` pairs (YAML-typed, as
    ``ros2 service call`` takes), or for the services in :data:`SHORTHAND` a bare value."""
    import yaml

    if not values:
        return {}
    if len(values) == 1 and values[0].lstrip().startswith("{"):
        return json.loads(values[0])
    if all(":=" in v for v in values):
        return {k: yaml.safe_load(v) for k, v in (x.split(":=", 1) for x in values)}
    if service_id in SHORTHAND and len(values) == 1:
        return {SHORTHAND[service_id]: yaml.safe_load(values[0])}
    raise SystemExit("plumetrack: give the request as JSON ('{\"field\": value}') or field:=value pairs")


def call(a: argparse.Namespace) -> int:
    ros = _ros()
    full = names.resolve(a.service, a.ns)
    service_id = next((i for i, s in names.SERVICES.items() if names.resolve(s["name"], a.ns) == full), None)
    type_name = a.type or (names.SERVICES[service_id]["type"] if service_id else None)
    if type_name is None:
        raise SystemExit(f"plumetrack: {full} is not a service of the graph; give its type with --type pkg/srv/Name")
    srv = ros.get_service(type_name)
    try:
        request = ros.from_dict(srv.Request, parse_request(service_id, a.request))
    except (ValueError, KeyError, TypeError) as e:
        raise SystemExit(f"plumetrack: bad request for {type_name}: {e}")
    ros.rclpy.init()
    node = ros.rclpy.create_node("plumetrack_call")
    client = node.create_client(srv, full)
    if not client.wait_for_service(timeout_sec=a.timeout):
        print(f"plumetrack: service {full} not available within {a.timeout:.0f} s", file=sys.stderr)
        return 2
    future = client.call_async(request)
    ros.rclpy.spin_until_future_complete(node, future, timeout_sec=a.timeout)
    if not future.done():
        print(f"plumetrack: no reply from {full} within {a.timeout:.0f} s", file=sys.stderr)
        return 2
    reply = ros.to_dict(future.result())
    print(json.dumps(reply))
    node.destroy_node()
    ok = reply.get("success", reply.get("mode_sent", True))
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    tools = {"mission": "mission", "topic": "topic", "param": "params", "bag": "bag", "dashboard": "dashboard", "foxglove": "foxglove_live"}
    if argv and argv[0] in tools:
        import importlib

        return importlib.import_module(f"plumetrack_ros.{tools[argv[0]]}").main(argv[1:])
    ap = argparse.ArgumentParser(prog="plumetrack", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ns", default="", type=names.namespace_arg, help="the drone's namespace (e.g. /drone1)")
    sub = ap.add_subparsers(dest="verb", required=True)
    st = sub.add_parser("status", help="one look at the drone")
    st.add_argument("--wait", type=float, default=3.0, help="seconds to listen (default 3)")
    st.add_argument("--json", action="store_true", help="print the summary as JSON")
    st.add_argument("--watch", type=float, default=0.0, metavar="S", help="follow the run for up to S seconds and summarise it")
    st.add_argument("--until", default="", help="with --watch: stop when the mission is in one of these phases (DONE,FAILSAFE)")
    st.add_argument("--out", help="with --watch: write the run summary (JSON: phases, transitions, alarms, rates) to this file")
    e = sub.add_parser("echo", help="a topic as JSON lines")
    e.add_argument("topic")
    e.add_argument("--type", help="pkg/msg/Name, for a topic that is not the graph's")
    e.add_argument("--qos", choices=sorted(names.QOS), help="QoS preset (default: the topic's)")
    e.add_argument("--count", type=int, default=0, help="exit after N messages (0: never)")
    e.add_argument("--timeout", type=float, default=0.0, help="give up after S seconds (0: never)")
    c = sub.add_parser("call", help="call a service")
    c.add_argument("service")
    c.add_argument("request", nargs="*", help="JSON, field:=value pairs, or a bare value for controller/select, set_mode, arming")
    c.add_argument("--type", help="pkg/srv/Name, for a service that is not the graph's")
    c.add_argument("--timeout", type=float, default=10.0)
    for verb in tools:
        sub.add_parser(verb, help=f"see plumetrack {verb} --help")
    a = ap.parse_args(argv)
    if a.verb == "status":
        from .status import main as status_main

        if (a.until or a.out) and not a.watch:
            raise SystemExit("plumetrack status: --until and --out go with --watch S")
        return status_main(a.ns, a.wait, a.json, a.watch, [p for p in a.until.split(",") if p], a.out)
    return {"echo": echo, "call": call}[a.verb](a)


if __name__ == "__main__":
    sys.exit(main())
