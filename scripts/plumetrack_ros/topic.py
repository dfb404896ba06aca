"""``topic echo`` / ``topic pub`` over Cyclone DDS with ROS 2 naming (like ``ros2 topic``).

    python -m plumetrack_ros.topic echo /drone1/chatter std_msgs/msg/String --count 3
    python -m plumetrack_ros.topic pub /chatter std_msgs/msg/String '{"data": "hi"}' --rate 10 --count 5
Messages are JSON objects keyed by the .msg field names.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from .dds import LATCHED, RELIABLE, SENSOR, RosParticipant, wait_matched
from .msgdefs import from_json, to_json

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
    a = ap.parse_args(argv)
    part = RosParticipant()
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


if __name__ == "__main__":
    sys.exit(main())
