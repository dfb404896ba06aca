#!/usr/bin/env python3
"""Idle cost of each node: CPU (% of one core) of the node running with nothing to do — no FCU,
no camera, nothing publishing to it — over a window, after a warm-up. Run inside scripts/netns.sh:

    scripts/netns.sh .venv/bin/python scripts/bench_idle.py --seconds 30 [--bin DIR ...]

Each node of NODES is started alone with its params/ file (the bridge on a UDP port nobody talks
to, perception in mode off), left WARMUP_S to finish discovery and start-up, then measured over
--seconds from /proc (utime + stime). With several --bin folders (a before and an after build)
the nodes of every folder run side by side in the same sitting, so the VM's drift hits them alike.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path
from plumetrack_ros.testing import free_udp_port as free_port

ROOT = Path(__file__).resolve().parents[1]
P = ROOT / "params"
#: Start-up work (discovery, model loading) is not idle: measured from this long after the start.
WARMUP_S = 5.0


def nodes() -> dict[str, list[str]]:
    return {
        "mavlink_bridge": ["--params-file", str(P / "mavlink_bridge.yaml"), "-p", f"fcu_url:=udp://127.0.0.1:{free_port()}@"],
        "mission_supervisor": ["--params-file", str(P / "mission_supervisor.yaml")],
        "plume_controller": ["--params-file", str(P / "plume_controller.yaml")],
        "smoke_perception": ["--params-file", str(P / "smoke_perception.yaml"), "-p", "mode:=off"],
        "listener": [],
    }


def cpu_seconds(pid: int) -> float:
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--bin", action="append", help="folder of node binaries (repeat to compare builds side by side)")
    a = ap.parse_args()
    bins = a.bin or [str(ROOT / "target" / "release")]
    if sorted(line.split(":")[0].strip() for line in Path("/proc/net/dev").read_text().splitlines()[2:]) != ["lo"]:
        sys.exit("run inside scripts/netns.sh (a private network namespace with loopback only)")
    os.environ.update(ROS_LOCALHOST_ONLY="1")
    logs = Path(os.environ.get("TMPDIR", "/tmp"))
    procs = {}
    for i, b in enumerate(bins):
        for name, args in nodes().items():
            # Each build in its own ROS namespace and domain, so the two sets do not talk.
            cmd = [f"{b}/{name}", "--ros-args", "-r", f"__ns:=/idle{i}", *args]
            env = dict(os.environ, ROS_DOMAIN_ID=str(40 + i))
            procs[(b, name)] = subprocess.Popen(cmd, stdout=open(logs / f"idle_{i}_{name}.log", "w"), stderr=subprocess.STDOUT, env=env)
    try:
        time.sleep(WARMUP_S)
        dead = [f"{n} ({b})" for (b, n), p in procs.items() if p.poll() is not None]
        if dead:
            sys.exit(f"exited during start-up: {', '.join(dead)} (logs: {logs}/idle_*.log)")
        cpu0 = {k: cpu_seconds(p.pid) for k, p in procs.items()}
        t0 = time.monotonic()
        time.sleep(a.seconds)
        elapsed = time.monotonic() - t0
        cpu = {k: 100.0 * (cpu_seconds(p.pid) - cpu0[k]) / elapsed for k, p in procs.items()}
    finally:
        for p in procs.values():
            p.send_signal(2)
        for p in procs.values():
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
    print(f"idle CPU, % of one core, over {elapsed:.1f} s after {WARMUP_S:.0f} s of start-up:")
    for b in bins:
        print(f"  {b}: " + ", ".join(f"{n} {cpu[(b, n)]:.2f}" for n in nodes()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
