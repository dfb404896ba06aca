"""Quiet logs under attack: malformed RTPS datagrams on the DDS discovery port make rustdds's
discovery log an ERROR line each. The node runtime lets one line per DDS module through every
10 s (plume_runtime::logging::DDS_LINE_EVERY), says how many it held back, and counts them in the
node's /diagnostics (`<node>: DDS log`), so a flood cannot fill a disk. The node keeps working."""
import re
import socket
import struct
import subprocess
import time

from conftest import Proc, binary
from plumetrack_ros.dds import RELIABLE, RosParticipant, wait_matched

MODULE = "rustdds::discovery::discovery"


def unicast_dds_ports(pid: int) -> list[int]:
    """The node's own DDS unicast ports (domain 0: 7410 + 2i for discovery, 7411 + 2i for user
    data), from the sockets it holds. The multicast ports 7400/7401 are shared by every participant,
    and a unicast datagram to a shared port reaches only one of them."""
    out = subprocess.run(["ss", "-ulnpH"], capture_output=True, text=True, check=True).stdout
    ports = [int(m.group(1)) for line in out.splitlines() if f"pid={pid}," in line
             for m in [re.search(r":(\d+) ", line)] if m]
    return sorted(p for p in ports if 7410 <= p < 7650)


def bad_spdp(k: int) -> bytes:
    """An RTPS message from a made-up participant: one DATA submessage to the SPDP reader whose
    parameter list is cut short (a PID_PARTICIPANT_GUID said to be 16 bytes long, 4 there)."""
    payload = b"\x00\x03\x00\x00" + struct.pack("<HH", 0x50, 16) + b"abcd"
    body = struct.pack("<HH", 0, 16) + bytes([0, 1, 0, 0xC7, 0, 1, 0, 0xC2]) + struct.pack("<iI", 0, k + 1) + payload
    prefix = struct.pack("<III", 0x0F0F0F0F, k, 7)
    return b"RTPS\x02\x04\x01\x0f" + prefix + bytes([0x15, 0x05]) + struct.pack("<H", len(body)) + body


def test_a_flood_of_bad_discovery_datagrams_logs_one_line_and_counts_the_rest(isolated_net, tmp_path):
    talker = Proc([binary("talker"), "--ros-args", "-p", "rate_hz:=10.0", "-p", "diagnostics.period_s:=1.0"], tmp_path=tmp_path, name="talker")
    try:
        part = RosParticipant()
        chatter = part.subscriber("/chatter", "std_msgs/msg/String", RELIABLE)
        diag = part.subscriber("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", RELIABLE)
        assert wait_matched(chatter, 15) and wait_matched(diag, 15), talker.text()
        ports = unicast_dds_ports(talker.p.pid)
        assert ports, "the talker holds no DDS unicast port"
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sent = 0
        # 2000 in 2 s: a flood the node reads all of (a faster one loses datagrams in the kernel)
        for k in range(2000):
            s.sendto(bad_spdp(k), ("127.0.0.1", ports[0]))
            sent += 1
            time.sleep(0.001)
        chatter.take(N=1000)
        held, heard = None, []
        end = time.monotonic() + 10.0
        while time.monotonic() < end and (held is None or len(heard) < 5):
            heard += chatter.take(N=100)
            for arr in diag.take(N=100):
                for st in arr.status:
                    if st.name == "talker: DDS log":
                        values = {kv.key: kv.value for kv in st.values}
                        held = int(values.get(f"{MODULE}: held back", "0"))
            time.sleep(0.05)
        assert len(heard) >= 5, f"the talker stopped publishing after the flood: {len(heard)} messages\n{talker.text()[-2000:]}"
        assert held is not None and held >= sent // 2, f"{sent} bad datagrams sent, /diagnostics counts {held} held back\n{talker.text()[-2000:]}"
    finally:
        assert talker.stop() in (0, -2), talker.text()
    errors = [ln for ln in talker.text().splitlines() if "[ERROR]" in ln]
    assert 1 <= len(errors) <= 2, f"{len(errors)} error lines for {sent} bad datagrams:\n" + "\n".join(errors[:5])
    assert all(MODULE in ln for ln in errors), errors
