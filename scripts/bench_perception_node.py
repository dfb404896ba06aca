#!/usr/bin/env python3
"""smoke_perception at the camera's 30 Hz: does the node keep up without a growing backlog?
(loopback only; run inside scripts/netns.sh)

    scripts/netns.sh .venv/bin/python scripts/bench_perception_node.py --seconds 30

Starts plume_sim (params/sim.yaml: the drone hovering in the plume 40 m downwind, camera 640x480
rgb8 at 30 Hz) and smoke_perception (params/smoke_perception.yaml: the shipped segmentation model,
one intra-op thread) in segment mode, and reads from Cyclone DDS:
- /camera/camera_info, published with every frame, for the camera rate;
- /smoke/segment, one per processed frame: the output rate, how many hold a valid segment (and
  its median area and offsets eh, ev), and the latency from the frame's
  stamp (the simulator's wall clock) to its arrival here, in the first and the last third of the
  run — a growing backlog shows as a later third slower than the first;
- the node's /diagnostics: frames in, stale, bad, and its per-stage p50.
Exits non-zero when the node processed fewer than 95 % of the frames or the last third's median
latency exceeds the first third's by more than 20 ms.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from plumetrack_ros.dds import RELIABLE, SENSOR, RosParticipant, wait_matched  # noqa: E402
from plumetrack_ros.msgdefs import to_json  # noqa: E402


def pct(v: list[float], q: float) -> float:
    s = sorted(v)
    return s[round((len(s) - 1) * q)] if s else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--model", default=str(ROOT / "models" / "smoke_seg_320x256.onnx"))
    ap.add_argument("--bin", default=str(ROOT / "target" / "release"))
    a = ap.parse_args()
    if sorted(line.split(":")[0].strip() for line in Path("/proc/net/dev").read_text().splitlines()[2:]) != ["lo"]:
        sys.exit("run inside scripts/netns.sh (a private network namespace with loopback only)")
    os.environ["ROS_LOCALHOST_ONLY"] = "1"
    logs = Path(os.environ.get("TMPDIR", "/tmp"))
    sim = subprocess.Popen([f"{a.bin}/plume_sim", "--ros-args", "--params-file", str(ROOT / "params" / "sim.yaml")],
                           stdout=open(logs / "bench_sim.log", "w"), stderr=subprocess.STDOUT)
    node = subprocess.Popen([f"{a.bin}/smoke_perception", "--ros-args", "--params-file", str(ROOT / "params" / "smoke_perception.yaml"),
                             "-p", "mode:=segment", "-p", f"segment.model:={a.model}"],
                            stdout=open(logs / "bench_perception.log", "w"), stderr=subprocess.STDOUT)
    try:
        part = RosParticipant()
        info = part.subscriber("/camera/camera_info", "sensor_msgs/msg/CameraInfo", SENSOR)
        seg = part.subscriber("/smoke/segment", "plume_msgs/msg/SmokeSegment", SENSOR)
        diag = part.subscriber("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", RELIABLE)
        for e in (info, seg, diag):
            if not wait_matched(e, 20):
                sys.exit("no DDS match (see bench_sim.log / bench_perception.log in TMPDIR)")
        time.sleep(3.0)  # start-up: first frames, model warm-up
        for r in (info, seg, diag):
            r.take(N=1000)
        frames, lat, valid, last_diag = 0, [], [], None
        t0 = time.monotonic()
        while time.monotonic() - t0 < a.seconds:
            frames += len(info.take(N=100))
            now = time.time()
            for s in seg.take(N=100):
                st = s.header.stamp
                lat.append((time.monotonic() - t0, 1e3 * (now - (st.sec + st.nanosec * 1e-9))))
                if s.valid:
                    valid.append((s.area_fraction, s.eh, s.ev))
            for d in diag.take(N=10):
                d = to_json("diagnostic_msgs/msg/DiagnosticArray", d)
                last_diag = next((x for x in d["status"] if x["name"].endswith("pipeline")), last_diag)
            time.sleep(0.005)
        elapsed = time.monotonic() - t0
        if node.poll() is not None or sim.poll() is not None:
            sys.exit("a node exited (see bench_sim.log / bench_perception.log in TMPDIR)")
    finally:
        for p in (node, sim):
            p.terminate()
            p.wait(10)
    third = a.seconds / 3
    first = [x for t, x in lat if t < third]
    last = [x for t, x in lat if t >= 2 * third]
    print(f"camera {frames / elapsed:.1f} Hz, smoke/segment {len(lat) / elapsed:.1f} Hz over {elapsed:.0f} s "
          f"({len(lat)} of {frames} frames)")
    print(f"stamp -> segment latency ms: first third p50 {pct(first, 0.5):.1f} p90 {pct(first, 0.9):.1f} p99 {pct(first, 0.99):.1f}; "
          f"last third p50 {pct(last, 0.5):.1f} p90 {pct(last, 0.9):.1f} p99 {pct(last, 0.99):.1f}")
    if valid:
        print(f"valid segments: {len(valid)} of {len(lat)}; median area {100 * statistics.median(v[0] for v in valid):.1f} % of the frame, "
              f"eh {statistics.median(v[1] for v in valid):+.2f}, ev {statistics.median(v[2] for v in valid):+.2f}")
    else:
        print(f"valid segments: none of {len(lat)}")
    if last_diag:
        kv = {v["key"]: v["value"] for v in last_diag["values"]}
        print("node diagnostics:", ", ".join(f"{k} {v}" for k, v in kv.items()))
    ok = len(lat) >= 0.95 * frames and statistics.median(last) <= statistics.median(first) + 20.0
    print("keeps up: yes" if ok else "keeps up: NO")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
