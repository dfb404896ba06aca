"""``topic echo`` / ``pub`` / ``info`` over Cyclone DDS with ROS 2 naming (like ``ros2 topic``).

    python -m plumetrack_ros.topic echo /drone1/chatter std_msgs/msg/String --count 3
    python -m plumetrack_ros.topic pub /chatter std_msgs/msg/String '{"data": "hi"}' --rate 10 --count 5
    python -m plumetrack_ros.topic info /parameter_events --verbose
Messages are JSON objects keyed by the .msg field names. ``info`` lists the publishers and
subscriptions of a topic that DDS discovery reports within ``--wait`` seconds (this tool's own
participant left out), with their types and QoS, as ``ros2 topic info [-v]`` prints them.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from cyclonedds.core import Policy

from .dds import LATCHED, RELIABLE, SENSOR, RosParticipant, wait_matched
from .msgdefs import from_json, ros_type_name, to_json

QOS = {"reliable": RELIABLE, "sensor": SENSOR, "latched": LATCHED}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="topic")
    sub = ap.add_subparsers(dest="verb", required=True)
    e = sub.add_parser("echo")
    e.add_argument("topic")
    e.add_argument("type")
    e.add_argument("--count", type=int, default=0, help="exit after N messages (0: never)")
    e.add_argument("--timeout", type=float, default=0.0, help="give up after S seconds (0: never)")
    e.add_argument("--qos", choices=QOS, default="reliable")
    p = sub.add_parser("pub")
    p.add_argument("topic")
    p.add_argument("type")
    p.add_argument("message", help="JSON")
    p.add_argument("--rate", type=float, default=1.0)
    p.add_argument("--count", type=int, default=1)
    p.add_argument("--qos", choices=QOS, default="reliable")
    p.add_argument("--wait-matched", type=float, default=10.0, help="wait up to S seconds for a subscriber")
    i = sub.add_parser("info")
    i.add_argument("topic")
    i.add_argument("-v", "--verbose", action="store_true", help="each endpoint with its QoS")
    i.add_argument("--wait", type=float, default=3.0, help="seconds of discovery to collect (default 3)")
    a = ap.parse_args(argv)
    part = RosParticipant()
    if a.verb == "info":
        return info(part, a.topic, a.wait, a.verbose)
    if a.verb == "echo":
        r = part.subscriber(a.topic, a.type, QOS[a.qos])
        seen, end = 0, (time.monotonic() + a.timeout) if a.timeout else None
        while a.count == 0 or seen < a.count:
            if end and time.monotonic() > end:
                print(f"topic: timed out after {seen} messages", file=sys.stderr)
                return 1
            for m in r.take(N=32):
                print(json.dumps(to_json(a.type, m)), flush=True)
                seen += 1
            time.sleep(0.005)
        return 0
    msg = from_json(a.type, json.loads(a.message))
    w = part.publisher(a.topic, a.type, QOS[a.qos])
    if not wait_matched(w, a.wait_matched):
        print(f"topic: no subscriber on {a.topic} after {a.wait_matched} s", file=sys.stderr)
    for i in range(a.count):
        w.write(msg)
        if i + 1 < a.count:
            time.sleep(1.0 / a.rate)
    return 0


def endpoints(part: RosParticipant, topic: str, wait_s: float) -> dict[str, list]:
    """``{"PUBLISHER": [...], "SUBSCRIPTION": [...]}``: the DcpsEndpoint samples of `topic` (a ROS
    name) discovered within `wait_s`, other participants' only, one per endpoint."""
    from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription
    from cyclonedds.sub import InvalidSample

    readers = {"PUBLISHER": BuiltinDataReader(part.dp, BuiltinTopicDcpsPublication),
               "SUBSCRIPTION": BuiltinDataReader(part.dp, BuiltinTopicDcpsSubscription)}
    own = part.dp.guid
    found: dict[str, dict] = {kind: {} for kind in readers}
    end = time.monotonic() + wait_s
    while time.monotonic() < end:
        for kind, reader in readers.items():
            for e in reader.take(N=256):
                if not isinstance(e, InvalidSample) and e.topic_name == "rt" + topic and e.participant_key != own:
                    found[kind][e.key] = e
        time.sleep(0.05)
    return {kind: sorted(eps.values(), key=lambda e: str(e.key)) for kind, eps in found.items()}


def _qos_lines(q) -> list[str]:
    rel = "RELIABLE" if Policy.Reliability in q and isinstance(q[Policy.Reliability], Policy.Reliability.Reliable) else "BEST_EFFORT"
    dur = "TRANSIENT_LOCAL" if Policy.Durability in q and q[Policy.Durability] == Policy.Durability.TransientLocal else "VOLATILE"
    # history is not part of what DDS discovery announces: ros2 topic info -v says UNKNOWN too
    return [f"  Reliability: {rel}", "  History (Depth): UNKNOWN", f"  Durability: {dur}"]


def info(part: RosParticipant, topic: str, wait_s: float, verbose: bool) -> int:
    eps = endpoints(part, topic, wait_s)
    types = sorted({ros_type_name(e.type_name) or e.type_name for kind in eps.values() for e in kind})
    print(f"Type: {', '.join(types)}" if types else "Type: (no endpoint discovered)")
    for kind, label in (("PUBLISHER", "Publisher"), ("SUBSCRIPTION", "Subscription")):
        print(f"{label} count: {len(eps[kind])}")
        if verbose:
            for e in eps[kind]:
                print()
                print(f"Participant: {e.participant_key}")
                print(f"Topic type: {ros_type_name(e.type_name) or e.type_name}")
                print(f"Endpoint type: {kind}")
                print(f"GID: {e.key}")
                print("QoS profile:")
                print("\n".join(_qos_lines(e.qos)))
        if verbose:
            print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
