#!/usr/bin/env python3
"""What the dashboard's ROS thread spends on one camera frame, side by side in one sitting:
the generic decoder (the message class's ``deserialize``, then the pixels into numpy) against
``plumetrack_ros.images`` (the serialized message read in place, then every 2nd pixel as RGB),
and the whole ``View.frame`` (with a mask over it). No DDS: messages are serialized here.

    .venv/bin/python scripts/bench_dashboard.py [--frames 200]

Prints the median and the 90th percentile per frame, in milliseconds, and the frame's size on
the websocket.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from plumetrack_ros import names
from plumetrack_ros.dashboard import EXTRA, RAW, View
from plumetrack_ros.images import parse_image, to_rgb
from plumetrack_ros.ros import from_dict, get_message
from plumetrack_ros.status import Monitor

IMAGE = get_message("sensor_msgs/msg/Image")


class Node:
    """Keeps the monitor's callbacks, so frames are fed straight in."""

    def __init__(self):
        self.callbacks = {}

    def create_subscription(self, cls, name, callback, qos, raw=False):
        self.callbacks[name] = callback


def image(h: int, w: int, encoding: str, data: bytes) -> bytes:
    ch = len(data) // (h * w)
    return from_dict(IMAGE, {"height": h, "width": w, "encoding": encoding, "step": w * ch, "data": data}).serialize()


def timed(fn, n: int) -> tuple[float, float]:
    ms = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        ms.append((time.perf_counter() - t) * 1e3)
    ms.sort()
    return statistics.median(ms), ms[int(0.9 * (len(ms) - 1))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=200)
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    raw = image(480, 640, "rgb8", rng.integers(0, 256, 480 * 640 * 3, dtype=np.uint8).tobytes())
    mask = image(480, 640, "mono8", ((rng.random(480 * 640) > 0.5) * 255).astype(np.uint8).tobytes())

    def generic():
        m = IMAGE.deserialize(raw)
        np.asarray(m.data, np.uint8).reshape(m.height, m.width, 3)[::2, ::2].copy()

    def in_place():
        to_rgb(parse_image(raw), 320)

    node = Node()
    view = View(Monitor(node, "", extra=EXTRA, raw=RAW))
    cam, msk = names.topic("CAMERA_IMAGE")[0], names.topic("SMOKE_MASK")[0]
    size = [0]

    def frame():
        node.callbacks[cam](raw)
        node.callbacks[msk](mask)
        size[0] = len(view.frame())

    print(f"640x480 rgb8, {a.frames} frames (ms per frame: median, 90th percentile)")
    for label, fn in (("generic deserialize + numpy", generic), ("images.parse_image + to_rgb", in_place),
                      ("View.frame (with the mask)", frame)):
        med, p90 = timed(fn, a.frames)
        print(f"  {label:30s} {med:7.2f} {p90:7.2f}")
    print(f"  frame on the websocket: {size[0]} bytes; at 10 Hz {size[0] * 10 / 1e6:.2f} MB/s")


if __name__ == "__main__":
    main()
