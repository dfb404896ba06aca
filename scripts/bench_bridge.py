#!/usr/bin/env python3
"""mavlink_bridge performance benchmark (loopback only; run inside scripts/netns.sh).

Starts the bridge against a fake ArduCopter FCU on 127.0.0.1 (a child process: HEARTBEAT 1 Hz in
GUIDED, armed; LOCAL_POSITION_NED, ATTITUDE_QUATERNION and GLOBAL_POSITION_INT at 50 Hz; it
records every SET_POSITION_TARGET_LOCAL_NED the bridge sends) and publishes
`/mavros/setpoint_velocity/cmd_vel` at 20 Hz from Cyclone DDS, every message with its own value
(ENU x = i * 0.002 m/s, which the bridge sends as NED vy). Measured over the run:

- setpoint latency: DDS write -> first datagram carrying that value at the fake FCU (the bridge
  also re-streams the last setpoint at 20 Hz, so only the first arrival of each value counts);
- telemetry latency: LOCAL_POSITION_NED send (a sequence number in NED y) -> first
  /mavros/local_position/pose sample with that ENU x at a DDS reader;
- the bridge's CPU use (utime + stime from /proc/<pid>/stat over the run) and resident memory.

    scripts/netns.sh .venv/bin/python scripts/bench_bridge.py --seconds 30

Both latencies include this Python harness (its sockets, the DDS reader thread, the GIL);
the FCU runs in its own process so that the two directions do not share one interpreter.
"""
from __future__ import annotations

import argparse
import gc
import multiprocessing as mp
import os
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path
from plumetrack_ros.testing import free_udp_port

ROOT = Path(__file__).resolve().parents[1]
LOOPBACK = "127.0.0.1"
STEP = 0.002  # m/s per setpoint value


# --- the fake FCU (child process) -----------------------------------------------------------

def fake_fcu(sock: socket.socket, bridge_port: int, probe_port: int, stop: mp.Event, tel_hz: float, out: mp.Queue, sent_q: mp.Queue):
    from pymavlink.dialects.v20 import ardupilotmega as mav2

    to = (LOOPBACK, bridge_port)
    enc = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    boot = time.monotonic()
    first: dict[int, float] = {}  # setpoint value index -> first arrival
    counts = {"setpoints": 0, "other": 0, "frames_bad": 0}

    def receiver():
        sock.settimeout(0.1)
        while not stop.is_set():
            try:
                data, _ = sock.recvfrom(65535)
            except socket.timeout:
                continue
            t = time.monotonic()
            dec = mav2.MAVLink(None)
            dec.robust_parsing = True
            for m in dec.parse_buffer(data) or []:
                ty = m.get_type()
                if ty == "SET_POSITION_TARGET_LOCAL_NED":
                    counts["setpoints"] += 1
                    key = round(m.vy / STEP)
                    if key not in first and abs(m.vy - key * STEP) < STEP * 0.1:
                        first[key] = t
                elif ty == "BAD_DATA":
                    counts["frames_bad"] += 1
                else:
                    counts["other"] += 1

    rt = threading.Thread(target=receiver, daemon=True)
    rt.start()
    period = 1.0 / tel_hz
    seq = 0
    t_next = time.monotonic()
    next_hb = 0.0
    sent: list[tuple[int, float]] = []
    while not stop.is_set():
        now = time.monotonic()
        if now >= next_hb:
            hb = enc.heartbeat_encode(mav2.MAV_TYPE_QUADROTOR, mav2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                      mav2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav2.MAV_MODE_FLAG_GUIDED_ENABLED
                                      | mav2.MAV_MODE_FLAG_SAFETY_ARMED | mav2.MAV_MODE_FLAG_STABILIZE_ENABLED, 4,
                                      mav2.MAV_STATE_ACTIVE)
            sock.sendto(hb.pack(enc), to)
            next_hb = now + 1.0
        seq += 1
        ms = int((now - boot) * 1000)
        lpn = enc.local_position_ned_encode(ms, 0.0, float(seq), -5.0, 0.0, 0.0, 0.0).pack(enc)
        att = enc.attitude_quaternion_encode(ms, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01).pack(enc)
        glo = enc.global_position_int_encode(ms, 447275000, -930975000, 295000, 5000, 0, 0, 0, 9000).pack(enc)
        t = time.monotonic()
        sock.sendto(lpn, to)
        sent.append((seq, t))
        sock.sendto(seq.to_bytes(4, "little"), (LOOPBACK, probe_port))  # harness baseline, no bridge
        sock.sendto(att, to)
        sock.sendto(glo, to)
        t_next += period
        d = t_next - time.monotonic()
        if d > 0:
            time.sleep(d)
    rt.join(1)
    out.put((dict(first), dict(counts)))  # the receiver thread has stopped
    sent_q.put(sent)


# --- measurement helpers --------------------------------------------------------------------

def cpu_ticks(pid: int) -> int:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime, stime (fields 14, 15 of stat)


def rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def pct(xs: list[float], p: float) -> float:
    return xs[min(len(xs) - 1, int(p * len(xs)))]


def row(name: str, lat: list[float], n_sent: int) -> str:
    if not lat:
        return f"| {name} | 0 / {n_sent} | - | - | - | - |"
    lat = sorted(lat)
    return (f"| {name} | {len(lat)} / {n_sent} | {statistics.median(lat) * 1e3:.2f} | {pct(lat, 0.99) * 1e3:.2f} | "
            f"{lat[-1] * 1e3:.2f} | {statistics.fmean(lat) * 1e3:.2f} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="mavlink_bridge latency and CPU benchmark (inside scripts/netns.sh)")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--rate", type=float, default=20.0, help="cmd_vel rate, Hz")
    ap.add_argument("--telemetry-hz", type=float, default=50.0)
    ap.add_argument("--bridge", default=str(Path(os.environ.get("PLUME_BIN_DIR", ROOT / "target" / "release")) / "mavlink_bridge"))
    ap.add_argument("--log", default="", help="file for the bridge's output (default: discarded)")
    a = ap.parse_args(argv)
    if int(a.seconds * a.rate) * STEP > 2.4:
        ap.error("too many setpoints: values would exceed the bridge's 2.5 m/s clamp")
    if Path("/proc/net/dev").read_text().count(":") != 1:
        print("bench_bridge: run inside scripts/netns.sh (loopback-only network namespace)", file=sys.stderr)
        return 2

    # every socket of ours is bound before the bridge's port is chosen, so none can take it
    fcu_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the fake FCU's (used by the child)
    fcu_sock.bind((LOOPBACK, 0))
    fcu_sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    fcu_port = fcu_sock.getsockname()[1]
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the harness's own latency: FCU child -> this process
    probe.bind((LOOPBACK, 0))
    bridge_port = free_udp_port()
    ctx = mp.get_context("fork")  # before any DDS participant exists in this process
    stop, out, sent_q = ctx.Event(), ctx.Queue(), ctx.Queue()
    child = ctx.Process(target=fake_fcu, args=(fcu_sock, bridge_port, probe.getsockname()[1], stop, a.telemetry_hz, out, sent_q), daemon=True)
    child.start()

    log = open(a.log, "w") if a.log else subprocess.DEVNULL
    bridge = subprocess.Popen([a.bridge, "--ros-args", "-p", f"fcu_url:=udp://{LOOPBACK}:{bridge_port}@{LOOPBACK}:{fcu_port}"],
                              stdout=log, stderr=subprocess.STDOUT)
    try:
        return run(a, bridge, stop, out, sent_q, child, probe)
    finally:
        stop.set()
        if bridge.poll() is None:
            bridge.send_signal(2)
            try:
                bridge.wait(10)
            except subprocess.TimeoutExpired:
                bridge.kill()
        child.join(5)


def run(a, bridge, stop, out, sent_q, child, probe) -> int:
    sys.path.insert(0, str(ROOT / "scripts"))
    sys.path.insert(0, str(ROOT / "tests" / "python"))
    from cyclonedds.core import Policy, Qos
    from plumetrack_ros.dds import LATCHED, SENSOR, XCDR1, RosParticipant, wait_matched
    from plumetrack_ros.msgdefs import from_json

    sys.setswitchinterval(0.0005)
    part = RosParticipant()
    state = part.subscriber("/mavros/state", "mavros_msgs/msg/State", LATCHED)
    deep = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1000), XCDR1)
    pose = part.subscriber("/mavros/local_position/pose", "geometry_msgs/msg/PoseStamped", deep)
    cmd = part.publisher("/mavros/setpoint_velocity/cmd_vel", "geometry_msgs/msg/TwistStamped", SENSOR)
    for e, what in ((state, "/mavros/state"), (pose, "local_position/pose"), (cmd, "setpoint_velocity/cmd_vel")):
        if not wait_matched(e, 20):
            print(f"bench_bridge: the bridge's {what} never matched (bridge exit: {bridge.poll()})", file=sys.stderr)
            return 1
    end = time.monotonic() + 15
    while time.monotonic() < end and not any(s.connected for s in state.take(N=16)):
        time.sleep(0.05)

    # the DDS reader thread: first arrival of each pose value
    from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
    from cyclonedds.util import duration
    ws = WaitSet(part.dp)
    cond = ReadCondition(pose, ViewState.Any | InstanceState.Any | SampleState.NotRead)
    ws.attach(cond)
    pose_first: dict[int, float] = {}
    reading = threading.Event()
    reading.set()

    def reader():
        while reading.is_set():
            ws.wait(duration(milliseconds=50))
            got = pose.take(N=256, condition=cond)
            t = time.monotonic()
            for s in got:
                pose_first.setdefault(int(round(s.pose.position.x)), t)

    probe_first: dict[int, float] = {}

    def prober():
        probe.settimeout(0.1)
        while reading.is_set():
            try:
                data, _ = probe.recvfrom(64)
            except socket.timeout:
                continue
            probe_first.setdefault(int.from_bytes(data[:4], "little"), time.monotonic())

    rt = threading.Thread(target=reader, daemon=True)
    rt.start()
    pt = threading.Thread(target=prober, daemon=True)
    pt.start()
    time.sleep(2.0)  # warm-up

    tck = os.sysconf("SC_CLK_TCK")
    written: dict[int, float] = {}
    n = int(a.seconds * a.rate)
    period = 1.0 / a.rate
    gc.disable()  # no collector pauses in this process while latencies are measured
    c0, w0 = cpu_ticks(bridge.pid), time.monotonic()
    t_next = time.monotonic()
    for i in range(1, n + 1):
        now = time.time()
        msg = from_json("geometry_msgs/msg/TwistStamped", {
            "header": {"stamp": {"sec": int(now), "nanosec": int((now % 1) * 1e9)}, "frame_id": "map"},
            "twist": {"linear": {"x": i * STEP, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}})
        written[i] = time.monotonic()
        cmd.write(msg)
        # after a stall of this process, no catching up: two writes back to back would reach the
        # bridge in one loop turn, where only the newer is sent
        t_next = max(t_next + period, time.monotonic() + period / 2)
        d = t_next - time.monotonic()
        if d > 0:
            time.sleep(d)
    c1, w1 = cpu_ticks(bridge.pid), time.monotonic()
    rss = rss_kib(bridge.pid)
    gc.enable()
    time.sleep(0.5)
    reading.clear()
    rt.join(2)
    pt.join(2)
    stop.set()
    first, counts = out.get(timeout=10)
    sent = sent_q.get(timeout=10)
    child.join(5)
    alive = bridge.poll() is None

    sp_lat = [first[i] - written[i] for i in written if i in first]
    # A setpoint the bridge took together with a newer one (both waiting in one loop turn) is
    # superseded: only the newer goes out. Its latency is until that newer value reached the FCU.
    newest_after: dict[int, float] = {}
    t_min = float("inf")
    for i in sorted(written, reverse=True):
        if i in first:
            t_min = min(t_min, first[i])
        newest_after[i] = t_min
    superseded = sorted(i for i in written if i not in first)
    eff_lat = [newest_after[i] - written[i] for i in written if newest_after[i] < float("inf")]
    tel = [(q, t) for q, t in sent if w0 <= t <= w1]
    tel_lat = [pose_first[q] - t for q, t in tel if q in pose_first]
    base_lat = [probe_first[q] - t for q, t in tel if q in probe_first]
    wall = w1 - w0
    cpu_s = (c1 - c0) / tck
    print(f"\nmavlink_bridge benchmark: {wall:.1f} s, cmd_vel {a.rate:.0f} Hz, telemetry {a.telemetry_hz:.0f} Hz "
          f"(LOCAL_POSITION_NED + ATTITUDE_QUATERNION + GLOBAL_POSITION_INT), heartbeat 1 Hz; "
          f"{os.cpu_count()} CPUs, loopback netns")
    print()
    print("| path | matched | p50 ms | p99 ms | max ms | mean ms |")
    print("|---|---|---|---|---|---|")
    print(row("cmd_vel DDS write -> SET_POSITION_TARGET_LOCAL_NED with that value at FCU", sp_lat, len(written)))
    print(row("cmd_vel DDS write -> that value or a newer one at FCU", eff_lat, len(written)))
    print(row("LOCAL_POSITION_NED send -> local_position/pose at DDS reader", tel_lat, len(tel)))
    print(row("baseline, no bridge: FCU child UDP send -> a thread of this process", base_lat, len(tel)))
    print()
    print("| bridge process | value |")
    print("|---|---|")
    print(f"| CPU (utime+stime) | {cpu_s:.2f} s over {wall:.1f} s = {100 * cpu_s / wall:.1f} % of one core |")
    print(f"| resident memory (VmRSS, end) | {rss / 1024:.1f} MiB |")
    print(f"| SET_POSITION_TARGET_LOCAL_NED frames received | {counts['setpoints']} ({counts['setpoints'] / wall:.1f}/s incl. re-streams) |")
    print(f"| other frames from the bridge | {counts['other']} (bad: {counts['frames_bad']}) |")
    print(f"| still running at the end | {'yes' if alive else 'NO'} |")
    tel_missing = sorted(q for q, _ in tel if q not in pose_first)
    if superseded:
        gaps = ", ".join(f"{i} ({(newest_after[i] - written[i]) * 1e3:.0f} ms)" for i in superseded[:12])
        print(f"\nsuperseded setpoints (never sent: a newer one was taken in the same loop turn), with the time until "
              f"the newer one reached the FCU: {len(superseded)} of {len(written)}: {gaps}")
    if tel_missing:
        print(f"positions that never reached DDS: {len(tel_missing)} of {len(tel)}: {tel_missing[:20]}; DDS sample_lost "
              f"on the pose reader: {pose.get_sample_lost_status().total_count}")
    ok = alive and len(eff_lat) == len(written)
    if not ok:
        print(f"bench_bridge: FAILED: bridge alive {alive}, setpoints never followed by any newer one at the FCU: "
              f"{len(written) - len(eff_lat)}", file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
