"""mavlink_bridge under garbage: a pymavlink fake FCU on 127.0.0.1 streams HEARTBEAT (1 Hz) and
LOCAL_POSITION_NED (50 Hz) to the bridge with random and adversarial datagrams between the frames
(random bytes, lone 0xFD / 0xFE, truncated frames, bad CRCs, a 0xFD header claiming 255 bytes
followed by a valid frame in the same datagram, a valid frame followed by junk, valid frames of
unknown message ids, MAVLink 1 frames, unknown incompat flags, oversized datagrams up to 65000 bytes,
heartbeats from the wrong ids).

Checked: the bridge decodes exactly the valid frames (its /diagnostics "frames received" equals the
number of valid frames sent); nothing from a corrupt frame is published; every valid position
arrives on /mavros/local_position/pose (SENSOR QoS, read best effort with a deep history; a
sequence number rides in NED y = ENU x) — losses in the bridge's DDS writer are reported and only
tolerated up to DDS_LOSS_MAX; MAVLink-send -> DDS-receive latency under 100 ms (p50/p99/max
printed; the stream is sent from a child process; a spike only counts against the bridge if a probe
sent at the same moment straight to the test process was on time). A fake that sends only garbage leaves
/mavros/state without `connected: true`, and the bridge survives 10,000 random datagrams and still
connects afterwards."""
from __future__ import annotations

import gc
import json
import random
import socket
import statistics
import subprocess
import sys
import threading
import time

import pytest
from cyclonedds.core import Policy, Qos
from pymavlink.dialects.v20 import ardupilotmega as mav2

from bridge_util import (LOOPBACK, Timestamped, bogus_v2_header, start_bridge, state_reader, stop_bridge,
                         v2_frame, wait_state, x25)
from plumetrack_ros.dds import RELIABLE, XCDR1, RosParticipant, wait_matched

RATE_HZ = 50.0
STREAM_S = 20.0
MAX_LATENCY_S = 0.100
DDS_LOSS_MAX = 0.01  # fraction of decoded positions the DDS layer may drop (see the test)
POISON = -1000.0  # ENU x of positions carried by corrupt frames: never published
EMBEDDED = 1_000_000  # ENU x offset of valid frames sharing a datagram with garbage
#: The bridge publishes pose with SENSOR QoS (best effort, keep last 5); the reader is best
#: effort too, with a history deep enough that nothing is overwritten between takes.
POSE_QOS = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1000), XCDR1)


class FakeFcu:
    """ArduCopter-looking FCU (system 1, component 1) on a UDP socket; sends to the bridge."""

    def __init__(self, bind_port: int, bridge_port: int, rng: random.Random):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOOPBACK, bind_port))  # where the bridge sends: bound, so nothing it sends is refused
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
        self.port = self.sock.getsockname()[1]
        self.to = (LOOPBACK, bridge_port)
        self.enc = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
        self.rng = rng
        self.boot = time.monotonic()
        self.sent_kinds: dict[str, int] = {}

    def ms(self) -> int:
        return int((time.monotonic() - self.boot) * 1000)

    def send(self, data: bytes, kind: str):
        self.sent_kinds[kind] = self.sent_kinds.get(kind, 0) + 1
        self.sock.sendto(data, self.to)

    def heartbeat(self, sysid=1, compid=1) -> bytes:
        enc = self.enc if (sysid, compid) == (1, 1) else mav2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        return enc.heartbeat_encode(mav2.MAV_TYPE_QUADROTOR, mav2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                    mav2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav2.MAV_MODE_FLAG_GUIDED_ENABLED
                                    | mav2.MAV_MODE_FLAG_SAFETY_ARMED, 4, mav2.MAV_STATE_ACTIVE).pack(enc)

    def position(self, enu_x: float, v1: bool = False) -> bytes:
        # NED y = ENU x (east); NED z -2 = 2 m up
        return self.enc.local_position_ned_encode(self.ms(), 0.0, enu_x, -2.0, 0.0, 0.0, 0.0).pack(self.enc, force_mavlink1=v1)

    def garbage(self, k: int):
        """One adversarial datagram of kind k % 12. Corrupt position frames carry POISON - k."""
        rng = self.rng
        kind = k % 12
        if kind == 0:
            self.send(rng.randbytes(rng.randrange(1, 300)), "random")
        elif kind == 1:
            self.send(b"\xfd", "lone 0xFD")
        elif kind == 2:
            self.send(b"\xfe", "lone 0xFE")
        elif kind == 3:
            f = self.position(POISON - k)
            self.send(f[: rng.randrange(1, len(f) - 1)], "truncated v2")
        elif kind == 4:
            f = bytearray(self.position(POISON - k))
            f[-1] ^= 0x5A
            self.send(bytes(f), "bad CRC v2")
        elif kind == 5:
            f = bytearray(self.position(POISON - k, v1=True))
            f[-2] ^= 0x01
            self.send(bytes(f), "bad CRC v1")
        elif kind == 6:
            # unknown message ids: 0xABCDE (MAVLink 2) and 3 (MAVLink 1; no message 3 in common/ardupilotmega)
            payload = rng.randbytes(20)
            self.send(v2_frame(0xABCDE, payload, crc_extra=77), "unknown id v2")
            hdr = bytes([0xFE, len(payload), 0, 1, 1, 3])
            self.send(hdr + payload + x25(hdr[1:] + payload, 13).to_bytes(2, "little"), "unknown id v1")
        elif kind == 7:
            self.send(rng.randbytes(rng.choice([2048, 8192, 65000])), "oversized")
        elif kind == 8:
            f = bytearray(self.heartbeat())
            f[12] ^= 0xFF  # payload byte: CRC no longer matches
            self.send(bytes(f), "bad CRC heartbeat")
        elif kind == 9:
            self.send(b"\xfd" * rng.randrange(2, 40) + b"\xfe" * rng.randrange(2, 40), "start-byte run")
        elif kind == 10:
            hdr = bytes([0xFD, 9, 0x80, 0, 0, 1, 1, 0, 0, 0])  # unknown incompat flag
            self.send(hdr + bytes(9) + b"\x00\x00", "bad incompat flags")
        else:
            self.send(rng.randbytes(rng.randrange(300, 1500)), "random")


class Probe:
    """A UDP socket of the test process whose thread stamps the first arrival of each 4-byte seq."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOOPBACK, 0))
        self.sock.settimeout(0.1)
        self.port = self.sock.getsockname()[1]
        self.first: dict[int, float] = {}
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self):
        while not self._stop.is_set():
            try:
                data, _ = self.sock.recvfrom(64)
            except socket.timeout:
                continue
            self.first.setdefault(int.from_bytes(data[:4], "little"), time.monotonic())

    def stop(self):
        self._stop.set()
        self._t.join(2)
        self.sock.close()


def udp_counters() -> dict[str, int]:
    """The namespace's UDP counters (/proc/net/snmp): datagrams the kernel dropped, e.g. for a full
    receive buffer, never reached any process."""
    lines = [ln.split() for ln in open("/proc/net/snmp") if ln.startswith("Udp:")]
    return dict(zip(lines[0][1:], map(int, lines[1][1:])))


def stream(bridge_port: int, n: int, probe_port: int) -> dict:
    """The measured stream (run in a child process): n positions at RATE_HZ, each in its own datagram
    (every 7th as MAVLink 1), 3 adversarial datagrams after each, every 5th tick a valid position
    sharing a datagram with garbage (a bogus 255-byte header before it, or junk after it), heartbeats
    (own and a GCS's) every second; after each position a 4-byte probe straight to the test process
    (the harness's own latency, no bridge). Returns send times and counts."""
    fcu = FakeFcu(0, bridge_port, random.Random(4))
    gc.disable()
    sent, embedded = {}, {}
    period = 1.0 / RATE_HZ
    t0 = time.monotonic()
    k = 0
    for seq in range(1, n + 1):
        target = t0 + seq * period
        while (d := target - time.monotonic()) > 0:
            time.sleep(min(d, 0.002))
        if seq % 50 == 0:
            fcu.send(fcu.heartbeat(), "heartbeat")
            fcu.send(fcu.heartbeat(255, 190), "heartbeat from a GCS")
        v1 = seq % 7 == 0
        frame = fcu.position(float(seq), v1=v1)
        sent[seq] = time.monotonic()
        fcu.send(frame, "position v1" if v1 else "position v2")
        fcu.sock.sendto(seq.to_bytes(4, "little"), (LOOPBACK, probe_port))
        for _ in range(3):
            fcu.garbage(k)
            k += 1
        if seq % 10 == 0:
            e = seq // 10
            embedded[e] = time.monotonic()
            fcu.send(bogus_v2_header() + fcu.position(float(EMBEDDED + e)), "bogus 255-byte header + valid frame")
        elif seq % 10 == 5:
            e = seq // 10 + 100_000
            embedded[e] = time.monotonic()
            fcu.send(fcu.position(float(EMBEDDED + e)) + fcu.rng.randbytes(40), "valid frame + trailing junk")
    return {"sent": sent, "embedded": embedded, "kinds": fcu.sent_kinds, "garbage": k}


#: datagram kinds that carry exactly one CRC-valid frame of a known message
VALID_KINDS = ("heartbeat", "heartbeat from a GCS", "heartbeat from another component", "position v1", "position v2",
               "bogus 255-byte header + valid frame", "valid frame + trailing junk")


def last_link_counters(diag_reader, timeout_s: float) -> dict[str, str]:
    """The newest `<node>: fcu link` values of the bridge's /diagnostics, waiting for one that is
    published after this call (1 Hz)."""
    end = time.monotonic() + timeout_s
    diag_reader.take(N=1000)
    while time.monotonic() < end:
        for d in diag_reader.take(N=100):
            for st in d.status:
                if st.name.endswith("fcu link"):
                    return {kv.key: kv.value for kv in st.values}
        time.sleep(0.05)
    return {}


def wait_connected(state, proc, timeout_s=15.0):
    s, seen = wait_state(state, lambda s: s.connected, timeout_s)
    assert s is not None, f"no /mavros/state connected: true; seen {seen}\n{proc.text()[-3000:]}"
    return s


@pytest.fixture
def bridge_and_fcu(isolated_net, tmp_path):
    fcu = FakeFcu(0, 0, random.Random(4))  # bound first: the bridge's port is chosen after
    proc, bport = start_bridge(tmp_path, fcu.port)
    fcu.to = (LOOPBACK, bport)
    yield proc, fcu
    fcu.sock.close()
    stop_bridge(proc)


def test_no_valid_frame_lost_and_no_latency_spike_under_garbage(bridge_and_fcu):
    proc, fcu = bridge_and_fcu
    part = RosParticipant()
    state, ok = state_reader(part)
    assert ok, f"the bridge's /mavros/state writer never matched\n{proc.text()}"
    pose_r = part.subscriber("/mavros/local_position/pose", "geometry_msgs/msg/PoseStamped", POSE_QOS)
    assert wait_matched(pose_r, 15), proc.text()
    pose = Timestamped(part, pose_r)
    diag = part.subscriber("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", RELIABLE)

    # connect first (heartbeats only), then stream
    end = time.monotonic() + 15
    while time.monotonic() < end:
        fcu.send(fcu.heartbeat(), "heartbeat")
        if wait_state(state, lambda s: s.connected, 1.0)[0] is not None:
            break
    else:
        pytest.fail(f"bridge never reported connected\n{proc.text()}")
    time.sleep(0.5)

    # The stream comes from a child process, so that sending and the DDS reader thread do not share
    # one interpreter (and its GIL): the latencies are the bridge's plus the loopback's.
    udp0 = udp_counters()
    gc.disable()  # no collector pauses in this process while latencies are measured
    probe = Probe()
    child = subprocess.run([sys.executable, __file__, "stream", str(fcu.to[1]), str(int(STREAM_S * RATE_HZ)), str(probe.port)],
                           capture_output=True, text=True, timeout=STREAM_S + 30)
    assert child.returncode == 0, child.stdout + child.stderr
    report = json.loads(child.stdout.strip().splitlines()[-1])
    sent = {int(k_): v for k_, v in report["sent"].items()}  # seq -> send time (own datagram, v2 or v1)
    embedded = {int(k_): v for k_, v in report["embedded"].items()}  # valid frames sharing a datagram with garbage
    kinds = report["kinds"]
    k = report["garbage"]
    time.sleep(1.0)
    gc.enable()
    udp1 = udp_counters()
    link = last_link_counters(diag, 3.0)
    kernel_drops = {k: udp1[k] - udp0[k] for k in ("InErrors", "RcvbufErrors", "SndbufErrors") if udp1[k] != udp0[k]}
    pose.stop()
    probe.stop()
    got = pose.snapshot()
    assert proc.p.poll() is None, f"bridge died\n{proc.text()[-3000:]}"

    first: dict[float, float] = {}
    for t, s in got:
        first.setdefault(s.pose.position.x, t)
    poison = sorted(x for x in first if x < 0)
    main = {int(x): t for x, t in first.items() if 0 < x < EMBEDDED}
    emb = {int(x) - EMBEDDED: t for x, t in first.items() if x >= EMBEDDED}
    lost = sorted(set(sent) - set(main))
    lat = sorted(main[q] - sent[q] for q in sent if q in main)
    lost_status = pose_r.get_sample_lost_status()
    print(f"\nsent {len(sent)} positions + {len(embedded)} embedded at {RATE_HZ:.0f} Hz with {k} garbage datagrams "
          f"({', '.join(f'{k_}: {v}' for k_, v in sorted(kinds.items()))})")
    print(f"received {len(main)} / {len(sent)} (lost {len(lost)}: {lost[:20]}), embedded {len(emb)} / {len(embedded)}, "
          f"DDS sample_lost total {lost_status.total_count}, kernel UDP drops in this namespace {kernel_drops or 'none'}")
    if lat:
        p99 = lat[min(len(lat) - 1, int(0.99 * len(lat)))]
        print(f"latency MAVLink send -> DDS receive: p50 {statistics.median(lat) * 1e3:.2f} ms, "
              f"p99 {p99 * 1e3:.2f} ms, max {lat[-1] * 1e3:.2f} ms")
        bl = sorted(probe.first[q] - sent[q] for q in sent if q in probe.first)
        if bl:
            print(f"harness baseline (child -> this process, no bridge): p50 {statistics.median(bl) * 1e3:.2f} ms, "
                  f"p99 {bl[min(len(bl) - 1, int(0.99 * len(bl)))] * 1e3:.2f} ms, max {bl[-1] * 1e3:.2f} ms")
    assert not poison, f"positions from corrupt frames were published: {poison[:10]}"
    # Did the bridge's MAVLink side decode every valid frame? /diagnostics (fcu link) counts the
    # CRC-valid frames of known messages since start (unknown ids are bad bytes, mavlink_wire).
    valid = sum(v for k_, v in kinds.items() if k_ in VALID_KINDS) + sum(
        v for k_, v in fcu.sent_kinds.items() if k_ in VALID_KINDS)
    assert link, "no /diagnostics fcu link status from the bridge"
    rx = int(link["frames received"])
    print(f"bridge /diagnostics: frames received {rx}, valid frames sent {valid}, bad bytes {link.get('bad bytes')}")
    assert valid <= rx <= valid + 2, f"bridge decoded {rx} valid frames, {valid} were sent: {link}"
    # Every decoded position should reach DDS. Best-effort samples can still be lost in the DDS writer
    # (rustdds evicts beyond the writer's history depth before its event loop has sent them): with
    # depth 5 a ~100 ms stall of that thread lost 0-2 % here; the bridge's telemetry writers keep 50
    # (TELEMETRY_WRITER_DEPTH) and lost none in repeated runs. Reported, and tolerated up to
    # DDS_LOSS_MAX so that one VM stall does not fail the run; a gross DDS failure still fails.
    missing = sorted(set(embedded) - set(emb))
    dds_lost = len(lost) + len(missing)
    n_all = len(sent) + len(embedded)
    if dds_lost:
        print(f"DDS-side loss: {dds_lost} of {n_all} positions the bridge decoded never reached this best-effort "
              f"reader (kernel UDP drops {kernel_drops or 'none'}, Cyclone sample_lost {lost_status.total_count}): "
              f"{lost[:20]}, embedded {missing[:10]}")
    assert dds_lost <= DDS_LOSS_MAX * n_all, (
        f"{len(lost)} of {len(sent)} positions and {len(missing)} of {len(embedded)} sharing a datagram with garbage "
        f"never arrived (first {lost[:20]}, {missing[:10]}); Cyclone sample_lost {lost_status.total_count}; kernel UDP "
        f"drops (any socket in this namespace, /proc/net/snmp) {kernel_drops or 'none'}; bridge frames received {rx}"
        f" / valid sent {valid}\n{proc.text()[-3000:]}")
    # A spike counts against the bridge unless the harness itself stalled then: the probe the child sent
    # right after that position, straight to this process, was also late (this VM shows ~60 ms
    # scheduling hiccups with no bridge in the path; scripts/bench_bridge.py measures the same baseline).
    spikes = {q: main[q] - sent[q] for q in sent if q in main and main[q] - sent[q] >= MAX_LATENCY_S}
    base = {q: probe.first[q] - sent[q] for q in spikes if q in probe.first}
    bridge_spikes = {q: v for q, v in spikes.items() if base.get(q, 0.0) < MAX_LATENCY_S / 2}
    if spikes:
        print("latency >= 100 ms: " + ", ".join(f"#{q} {v * 1e3:.0f} ms (harness probe {base.get(q, float('nan')) * 1e3:.0f} ms)"
                                                for q, v in sorted(spikes.items())[:10]))
    # One such spike per run is tolerated: the bridge process itself is sometimes not scheduled for
    # up to ~80 ms on these VMs (a bare 1 ms sleep loop shows it, docs/results.md), which no probe in
    # this process can see. Garbage that stalled the decoder would delay every frame behind it.
    p99 = lat[min(len(lat) - 1, int(0.99 * len(lat)))]
    assert p99 < MAX_LATENCY_S, f"p99 latency {p99 * 1e3:.1f} ms"
    assert len(bridge_spikes) <= 1, (f"latency spikes >= {MAX_LATENCY_S * 1e3:.0f} ms through the bridge while the harness probe was "
                               f"on time: {[(q, round(v * 1e3), round(base.get(q, float('nan')) * 1e3)) for q, v in sorted(bridge_spikes.items())[:10]]}"
                               f" (p50 {statistics.median(lat) * 1e3:.2f} ms, max {lat[-1] * 1e3:.1f} ms)")


def test_garbage_alone_never_connects_and_the_bridge_survives_10000_datagrams(bridge_and_fcu):
    proc, fcu = bridge_and_fcu
    part = RosParticipant()
    state, ok = state_reader(part)
    assert ok, f"the bridge's /mavros/state writer never matched\n{proc.text()}"
    rng = random.Random(10)
    states = []
    # 10,000 random datagrams (plus the adversarial kinds and heartbeats from non-target ids) over ~5 s
    for i in range(10_000):
        r = rng.random()
        if r < 0.6:
            data = rng.randbytes(rng.randrange(0, 120))
        elif r < 0.8:
            data = bytes([rng.choice([0xFD, 0xFE])]) + rng.randbytes(rng.randrange(0, 300))
        elif r < 0.95:
            data = rng.randbytes(rng.randrange(120, 1500))
        else:
            data = rng.randbytes(rng.randrange(1500, 9000))
        fcu.send(data, "random")
        if i % 100 == 0:
            fcu.garbage(i // 100)
            fcu.send(fcu.heartbeat(255, 190), "heartbeat from a GCS")
            fcu.send(fcu.heartbeat(1, 42), "heartbeat from another component")
            states += state.take(N=32)
        if i % 20 == 0:
            time.sleep(0.01)
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        states += state.take(N=32)
        time.sleep(0.05)
    assert proc.p.poll() is None, f"bridge died after garbage\n{proc.text()[-3000:]}"
    assert states, "no /mavros/state at all (documented: once at start-up with connected: false)"
    assert not any(s.connected for s in states), f"garbage made the bridge report connected: {states[:3]}\n{proc.text()[-3000:]}"
    print(f"\n/mavros/state samples while only garbage came: {len(states)} (all connected: false); "
          f"sent {sum(fcu.sent_kinds.values())} datagrams")

    # still working: a real heartbeat connects it
    end = time.monotonic() + 10
    s = None
    while s is None and time.monotonic() < end:
        fcu.send(fcu.heartbeat(), "heartbeat")
        s, _ = wait_state(state, lambda s: s.connected, 1.0)
    assert s is not None, f"bridge no longer connects after the garbage\n{proc.text()[-3000:]}"
    assert s.armed and s.guided and s.mode == "GUIDED", s
    assert proc.p.poll() is None


if __name__ == "__main__":
    # `python test_bridge_garbage.py stream BRIDGE_PORT N`: the measured stream, as a child process
    if len(sys.argv) == 5 and sys.argv[1] == "stream":
        print(json.dumps(stream(int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]))))
