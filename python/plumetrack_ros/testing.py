"""Helpers for tests and benchmarks that start the graph's processes (tests/python, the
scripts/bench_*.py drivers): loopback ports and node processes with their output in a file."""
from __future__ import annotations

import os
import socket
import subprocess
import time
from pathlib import Path

LOOPBACK = "127.0.0.1"


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((LOOPBACK, 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((LOOPBACK, 0))
        return s.getsockname()[1]


class Proc:
    """A node process whose output is collected in a file (``tmp_path/<name>.log``). Every one
    started is in ``Proc.live``, so a test fixture can kill those still running when a test
    ends early (tests/python/conftest.py does)."""

    live: list["Proc"] = []

    def __init__(self, args, env=None, tmp_path=None, name="node"):
        self.log = (Path(tmp_path) / f"{name}.log") if tmp_path else Path(os.devnull)
        self.out = open(self.log, "w")
        self.p = subprocess.Popen([str(a) for a in args], stdout=self.out, stderr=subprocess.STDOUT, env={**os.environ, **(env or {})})
        Proc.live.append(self)

    def text(self) -> str:
        if not self.out.closed:
            self.out.flush()
        return self.log.read_text()

    def wait_for(self, needle: str, timeout_s: float) -> bool:
        """Waits until ``needle`` is in the output (False on timeout or if the process ended without it)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if needle in self.text():
                return True
            if self.p.poll() is not None:
                return needle in self.text()
            time.sleep(0.05)
        return False

    def stop(self) -> int:
        """SIGINT, then SIGKILL after 10 s; the exit status."""
        if self.p.poll() is None:
            self.p.send_signal(2)
            try:
                self.p.wait(10)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()
        self.out.close()
        return self.p.returncode
