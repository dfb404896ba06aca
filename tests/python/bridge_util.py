"""Helpers for the mavlink_bridge process tests: free ports, starting the bridge against a UDP
FCU endpoint, DDS readers that timestamp every sample, MAVLink frames built by hand (unknown
message ids, a bogus 0xFD header) and a two-way UDP relay that sniffs what passes. 127.0.0.1 only."""
from __future__ import annotations

import socket
import struct
import threading
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav2

from conftest import Proc, binary
from plumetrack_ros.dds import LATCHED, RosParticipant, wait_matched
from plumetrack_ros.testing import free_udp_port

LOOPBACK = "127.0.0.1"
VEL_ONLY_MASK = 0x5C7  # 1479: what MAVROS sends for setpoint_velocity


def start_bridge(tmp_path, fcu_port: int, *params: str, bind_port: int | None = None, name: str = "mavlink_bridge"):
    """The bridge bound to 127.0.0.1:bind_port, talking to the FCU at 127.0.0.1:fcu_port.
    Returns (Proc, bind_port). `params` are extra `name:=value` strings. Its services speak
    Cyclone's request/reply mapping (RMW_IMPLEMENTATION=rmw_cyclonedds_cpp, as a ROS 2 user on
    Cyclone DDS has it), the one plumetrack_ros.params.ServiceClient speaks."""
    bind_port = bind_port or free_udp_port()
    args = [binary("mavlink_bridge"), "--ros-args", "-p", f"fcu_url:=udp://{LOOPBACK}:{bind_port}@{LOOPBACK}:{fcu_port}"]
    for p in params:
        args += ["-p", p]
    p = Proc(args, env={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, tmp_path=tmp_path, name=name)
    # bound once it logs its link (so no socket of ours can take the free port first)
    p.wait_for("FCU link", 10)
    return p, bind_port


def stop_bridge(p: Proc):
    rc = p.stop()
    text = p.text()
    assert "panicked" not in text, text[-4000:]
    assert rc in (0, -2), f"bridge exit status {rc}\n{text[-4000:]}"


def wait_state(reader, cond, timeout_s: float):
    """The first /mavros/state sample satisfying cond, else None; every sample seen is returned too."""
    seen = []
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        for s in reader.take(N=32):
            seen.append(s)
            if cond(s):
                return s, seen
        time.sleep(0.02)
    return None, seen


def state_reader(part: RosParticipant, timeout_s: float = 15.0):
    r = part.subscriber("/mavros/state", "mavros_msgs/msg/State", LATCHED)
    return r, wait_matched(r, timeout_s)


class Timestamped:
    """Takes samples from a reader on its own thread and stamps each with time.monotonic() as it
    is taken (a waitset wakes the thread; the wait runs without the GIL)."""

    def __init__(self, part: RosParticipant, reader):
        from cyclonedds.core import ReadCondition, SampleState, ViewState, InstanceState, WaitSet
        from cyclonedds.util import duration

        self.reader = reader
        self._ws = WaitSet(part.dp)
        self._cond = ReadCondition(reader, ViewState.Any | InstanceState.Any | SampleState.NotRead)
        self._ws.attach(self._cond)
        self._timeout = duration(milliseconds=50)
        self.samples: list[tuple[float, object]] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self):
        while not self._stop.is_set():
            self._ws.wait(self._timeout)
            got = self.reader.take(N=256, condition=self._cond)
            if got:
                now = time.monotonic()
                with self._lock:
                    self.samples.extend((now, s) for s in got)

    def snapshot(self):
        with self._lock:
            return list(self.samples)

    def stop(self):
        self._stop.set()
        self._t.join(2)


# --- MAVLink frames by hand -------------------------------------------------------------------

def x25(data: bytes, crc_extra: int) -> int:
    c = mavutil.x25crc(data)
    c.accumulate(bytes([crc_extra]))
    return c.crc


def v2_frame(msgid: int, payload: bytes, sysid: int = 1, compid: int = 1, seq: int = 0, crc_extra: int = 0) -> bytes:
    """A MAVLink 2 frame with a correct X.25 checksum for the given CRC_EXTRA (any msgid)."""
    hdr = bytes([0xFD, len(payload), 0, 0, seq & 0xFF, sysid, compid]) + struct.pack("<I", msgid)[:3]
    crc = x25(hdr[1:] + payload, crc_extra)
    return hdr + payload + struct.pack("<H", crc)


def bogus_v2_header(claimed_len: int = 255) -> bytes:
    """A MAVLink 2 header announcing `claimed_len` payload bytes that never come."""
    return bytes([0xFD, claimed_len, 0, 0, 0, 1, 1]) + struct.pack("<I", mav2.MAVLINK_MSG_ID_LOCAL_POSITION_NED)[:3]


class Relay:
    """Two-way UDP relay between the bridge and an FCU endpoint that decodes (pymavlink) every
    datagram passing through, in both directions.

    The bridge talks to `bridge_side` (127.0.0.1:port); the FCU sees the relay's second socket as
    its peer. `frames` holds (t, direction, message) with direction 'up' (bridge -> FCU) or
    'down' (FCU -> bridge)."""

    def __init__(self, fcu_port: int, bridge_port: int | None = None):
        self.fcu = (LOOPBACK, fcu_port)
        self.a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.a.bind((LOOPBACK, 0))
        self.b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.b.bind((LOOPBACK, 0))
        self.port = self.a.getsockname()[1]
        self.bridge_addr = (LOOPBACK, bridge_port) if bridge_port else None
        self.frames: list[tuple[float, str, object]] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._pump, args=(self.a, "up"), daemon=True),
                         threading.Thread(target=self._pump, args=(self.b, "down"), daemon=True)]
        for t in self._threads:
            t.start()

    def _pump(self, sock, direction):
        dec = mav2.MAVLink(None)
        dec.robust_parsing = True
        sock.settimeout(0.1)
        while not self._stop.is_set():
            try:
                data, addr = sock.recvfrom(65535)
            except socket.timeout:
                continue
            except OSError:
                return
            if direction == "up":
                self.bridge_addr = addr
                self.b.sendto(data, self.fcu)
            elif self.bridge_addr is not None:
                self.a.sendto(data, self.bridge_addr)
            now = time.monotonic()
            msgs = [m for m in (dec.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]
            with self._lock:
                self.frames.extend((now, direction, m) for m in msgs)

    def find(self, direction: str, type_: str, cond=lambda m: True, since: float = 0.0):
        with self._lock:
            return [m for t, d, m in self.frames if d == direction and t >= since and m.get_type() == type_ and cond(m)]

    def wait(self, direction: str, type_: str, cond, timeout_s: float, since: float = 0.0):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            got = self.find(direction, type_, cond, since)
            if got:
                return got[0]
            time.sleep(0.02)
        return None

    def close(self):
        self._stop.set()
        for t in self._threads:
            t.join(1)
        self.a.close()
        self.b.close()
