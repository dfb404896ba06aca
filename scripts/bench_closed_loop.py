#!/usr/bin/env python3
"""The closed loop's latency and CPU: camera frame → velocity setpoint on the MAVLink wire, through
the real process graph at 30 Hz (loopback only; run inside scripts/netns.sh).

    scripts/netns.sh .venv/bin/python scripts/bench_closed_loop.py --seconds 30

Starts plume_sim (params/sim.yaml, scenario S, camera 30 Hz, airborne in LOITER), mavlink_bridge,
smoke_perception (the shipped model), plume_controller and mission_supervisor (autostart) with
their params/ files; a UDP relay between the bridge and the simulator records every MAVLink
SET_POSITION_TARGET_LOCAL_NED with its time on the wire. After the hand-over to GUIDED it reads
/smoke/segment and /mavros/local_position/pose over DDS. Each valid segment (its stamp is its
camera frame's) determines the setpoint it should cause: the PID law (params/plume_controller.yaml
defaults), rotated by the vehicle's yaw, in NED; the first setpoint on the wire with those values is
that frame's (within 1 s), and frame → wire latency is its wire time less the frame stamp (one clock: the
machine's). Segment → wire is the same setpoint's wire time less the segment's DDS source timestamp
(perception's write). A frame whose setpoint never reaches the wire (superseded before it was
sent) is not counted. Prints p50/p90/p99 latency and each node's CPU (% of one core, from /proc
over the window).
"""
from __future__ import annotations

import argparse
import math
import os
import select
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from plumetrack_ros.dds import SENSOR, RosParticipant, wait_matched  # noqa: E402
from plumetrack_ros.mission import call, wait_connected  # noqa: E402
from plumetrack_ros.testing import free_udp_port as free_port

P = ROOT / "params"
NODES = ["plume_sim", "mavlink_bridge", "smoke_perception", "plume_controller", "mission_supervisor"]
KH, KV, FORWARD = 3.0, 5.0, 1.0  # params/plume_controller.yaml
SET_POSITION_TARGET_LOCAL_NED = 84
#: A frame's setpoint is looked for this long after its stamp; one not on the wire by then was
#: superseded (or its values recur later by chance) and is not counted.
MATCH_WINDOW_S = 1.0


class Relay(threading.Thread):
    """UDP relay bridge ↔ simulator that timestamps the setpoints the bridge sends."""

    def __init__(self, listen_port: int, sim_port: int):
        super().__init__(daemon=True)
        from pymavlink.dialects.v20 import ardupilotmega as mav

        self.mav = mav
        self.sock_bridge = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock_bridge.bind(("127.0.0.1", listen_port))
        self.sock_sim = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock_sim.bind(("127.0.0.1", 0))
        self.sim = ("127.0.0.1", sim_port)
        self.bridge = None
        self.setpoints: list[tuple[float, float, float, float]] = []  # wire time, vx, vy, vz (NED)
        self.stop = False

    def run(self) -> None:
        dec = self.mav.MAVLink(None)
        dec.robust_parsing = True
        while not self.stop:
            ready, _, _ = select.select([self.sock_bridge, self.sock_sim], [], [], 0.1)
            for s in ready:
                data, addr = s.recvfrom(65535)
                t = time.time()
                if s is self.sock_bridge:
                    self.bridge = addr
                    self.sock_sim.sendto(data, self.sim)
                    for m in dec.parse_buffer(data) or []:
                        if m.get_msgId() == SET_POSITION_TARGET_LOCAL_NED:
                            self.setpoints.append((t, m.vx, m.vy, m.vz))
                elif self.bridge is not None:
                    self.sock_bridge.sendto(data, self.bridge)


def cpu_seconds(pid: int) -> float:
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def pct(v: list[float], q: float) -> float:
    s = sorted(v)
    return s[min(len(s) - 1, round((len(s) - 1) * q))] if s else float("nan")


def expected_ned(eh: float, ev: float, yaw: float) -> tuple[float, float, float]:
    left = max(-2.5, min(2.5, -KH * eh))
    up = max(-4.0, min(4.0, KV * ev))
    e = math.cos(yaw) * FORWARD - math.sin(yaw) * left
    n = math.sin(yaw) * FORWARD + math.cos(yaw) * left
    h = math.hypot(e, n)
    if h > 2.5:
        e, n = e * 2.5 / h, n * 2.5 / h
    return n, e, -up


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--bin", default=str(ROOT / "target" / "release"))
    a = ap.parse_args()
    if sorted(line.split(":")[0].strip() for line in Path("/proc/net/dev").read_text().splitlines()[2:]) != ["lo"]:
        sys.exit("run inside scripts/netns.sh (a private network namespace with loopback only)")
    os.environ.update(ROS_LOCALHOST_ONLY="1", RMW_IMPLEMENTATION="rmw_cyclonedds_cpp")
    sim_port, relay_port, bridge_port = free_port(), free_port(), free_port()
    relay = Relay(relay_port, sim_port)
    relay.start()
    logs = Path(os.environ.get("TMPDIR", "/tmp"))
    args = {
        "plume_sim": ["--params-file", P / "sim.yaml", "--params-file", P / "scenarios" / "S.yaml", "-p", "autopilot.airborne_mode:=LOITER",
                      "-p", f"mavlink.bind:=127.0.0.1:{sim_port}", "-p", "run.stop_at_source_m:=5.0"],
        "mavlink_bridge": ["--params-file", P / "mavlink_bridge.yaml", "-p", f"fcu_url:=udp://127.0.0.1:{bridge_port}@127.0.0.1:{relay_port}"],
        "smoke_perception": ["--params-file", P / "smoke_perception.yaml", "-p", "mode:=segment"],
        "plume_controller": ["--params-file", P / "plume_controller.yaml"],
        # Faults are not what is measured: no end by smoke lost.
        "mission_supervisor": ["--params-file", P / "mission_supervisor.yaml", "-p", "autostart:=true", "-p", "smoke_lost_timeout_s:=600.0"],
    }
    procs = {n: subprocess.Popen([f"{a.bin}/{n}", "--ros-args", *map(str, args[n])], stdout=open(logs / f"bench_{n}.log", "w"),
                                 stderr=subprocess.STDOUT) for n in NODES}
    try:
        part = RosParticipant()
        seg = part.subscriber("/smoke/segment", "plume_msgs/msg/SmokeSegment", SENSOR)
        pose = part.subscriber("/mavros/local_position/pose", "geometry_msgs/msg/PoseStamped", SENSOR)
        for e in (seg, pose):
            if not wait_matched(e, 30):
                sys.exit(f"no DDS match (logs: {logs}/bench_*.log)")
        if not wait_connected(30):
            sys.exit("the bridge never connected to the simulator")
        time.sleep(2.0)
        if not call("/mavros/set_mode", "mavros_msgs/srv/SetMode", {"base_mode": 0, "custom_mode": "GUIDED"}, 15)["mode_sent"]:
            sys.exit("GUIDED refused")
        time.sleep(2.0)
        seg.take(N=1000)
        cpu0 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
        t0 = time.monotonic()
        segments, yaw = [], None
        while time.monotonic() - t0 < a.seconds:
            for m in pose.take(N=100):
                q = m.pose.orientation
                yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
            for s in seg.take(N=100):
                if s.valid and yaw is not None:
                    segments.append((s.header.stamp.sec + s.header.stamp.nanosec * 1e-9, s.sample_info.source_timestamp * 1e-9, s.eh, s.ev, yaw))
            time.sleep(0.005)
        elapsed = time.monotonic() - t0
        cpu = {n: 100.0 * (cpu_seconds(p.pid) - cpu0[n]) / elapsed for n, p in procs.items()}
    finally:
        relay.stop = True
        for p in procs.values():
            p.send_signal(2)
        for p in procs.values():
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
    wire = list(relay.setpoints)
    lat, seg_lat = [], []
    for stamp, published, eh, ev, y in segments:
        want = expected_ned(eh, ev, y)
        for t, vx, vy, vz in wire:
            if t > stamp + MATCH_WINDOW_S:
                break
            if t >= published and abs(vx - want[0]) < 1e-4 and abs(vy - want[1]) < 1e-4 and abs(vz - want[2]) < 1e-4:
                lat.append(1e3 * (t - stamp))
                seg_lat.append(1e3 * (t - published))
                break
    print(f"closed loop, {elapsed:.0f} s after the hand-over: {len(segments)} valid segments, {len(wire)} setpoints on the wire, "
          f"{len(lat)} frames traced to the wire")
    if lat:
        print(f"camera frame -> MAVLink setpoint: p50 {pct(lat, 0.5):.1f} ms, p90 {pct(lat, 0.9):.1f} ms, p99 {pct(lat, 0.99):.1f} ms, "
              f"max {max(lat):.1f} ms")
        print(f"smoke/segment published -> MAVLink setpoint: p50 {pct(seg_lat, 0.5):.1f} ms, p90 {pct(seg_lat, 0.9):.1f} ms, "
              f"p99 {pct(seg_lat, 0.99):.1f} ms, max {max(seg_lat):.1f} ms")
    print("CPU, % of one core: " + ", ".join(f"{n} {c:.0f}" for n, c in cpu.items()))
    return 0 if len(lat) >= 20 else 1


if __name__ == "__main__":
    sys.exit(main())
