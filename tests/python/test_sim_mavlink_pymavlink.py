"""The simulator's MAVLink endpoint (examples/mavlink_sitl: vehicle + autopilot + UDP link, no DDS)
driven by pymavlink as a ground station would: ArduCopter flavour through mavutil (mode mapping,
SET_MODE acked with command 11, arm, takeoff, MAVROS-style velocity setpoints, GUID_TIMEOUT), and
PX4 flavour over a raw socket (MAVLink 1 until spoken to in MAVLink 2, OFFBOARD rules). Garbage
datagrams are mixed in and must not disturb anything. Everything stays on 127.0.0.1."""
import os
import random
import socket
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav2

from conftest import Proc, example_binary
from plumetrack_ros.testing import free_udp_port

GCS_SYSID, GCS_COMPID = 255, 190
VEL_ONLY_MASK = 0x5C7  # what MAVROS sends for setpoint_velocity / setpoint_raw velocity
PX4_LOITER = (3 << 24) | (4 << 16)
PX4_OFFBOARD = 6 << 16


def start_sitl(tmp_path, *args):
    port = free_udp_port()
    p = Proc([example_binary("mavlink_sitl"), "--port", str(port), *args], tmp_path=tmp_path, name="mavlink_sitl")
    assert p.wait_for("listening on", 10), p.text()
    return p, port


def garbage(sock, port, rng):
    """Random bytes, a lone MAVLink 2 start byte, a truncated frame and a frame with a bad CRC."""
    enc = mav2.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
    hb = enc.heartbeat_encode(mav2.MAV_TYPE_GCS, mav2.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(enc)
    bad = bytearray(hb)
    bad[-1] ^= 0xFF
    for d in (bytes(rng.randrange(256) for _ in range(80)), b"\xfd", hb[:-5], bytes(bad)):
        sock.sendto(d, ("127.0.0.1", port))


def wait_ack(m, command, timeout_s=3.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        a = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if a is not None and a.command == command:
            return a.result
    raise AssertionError(f"no COMMAND_ACK for {command}")


def latest(m, type_):
    """The newest message of a type, after reading everything queued on the socket."""
    while m.recv_match(blocking=False) is not None:
        pass
    return m.messages.get(type_)


def wait_msg(m, type_, cond, timeout_s, what):
    end = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < end:
        msg = m.recv_match(type=type_, blocking=True, timeout=0.2)
        if msg is not None:
            last = msg
            if cond(msg):
                return msg
    raise AssertionError(f"timed out waiting for {what}; last {type_}: {last}")


@pytest.fixture
def ardupilot(tmp_path, monkeypatch):
    # ArduPilot speaks MAVLink 2; make pymavlink start in 2 as well (its auto-switch would too, but
    # only after the first frame, and it leaks into os.environ for later tests).
    monkeypatch.setenv("MAVLINK20", "1")
    p, port = start_sitl(tmp_path, "--flavour", "ardupilot", "--guided-timeout", "1.5", "--start", "0,0,0,1.5708")
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=GCS_SYSID, source_component=GCS_COMPID)
    yield p, port, m
    m.close()
    p.stop()
    assert "panicked" not in p.text(), p.text()


def test_ardupilot_guided_flight(ardupilot):
    p, port, m = ardupilot
    junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rng = random.Random(1)
    # The simulator answers whoever speaks: say hello until a heartbeat comes back.
    hb = None
    for _ in range(20):
        m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = m.wait_heartbeat(timeout=0.5)
        if hb is not None:
            break
    assert hb is not None, p.text()
    assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.type == mavutil.mavlink.MAV_TYPE_QUADROTOR
    assert m.flightmode == "STABILIZE"
    garbage(junk, port, rng)

    # GUIDED via the SET_MODE message: ArduPilot acks it with command = 11 (the message id).
    guided = m.mode_mapping()["GUIDED"]
    assert guided == 4
    m.mav.set_mode_send(m.target_system, mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, guided)
    assert wait_ack(m, 11) == mavutil.mavlink.MAV_RESULT_ACCEPTED
    wait_msg(m, "HEARTBEAT", lambda h: h.custom_mode == 4, 3, "GUIDED heartbeat")
    # pymavlink's set_mode uses DO_SET_MODE (176)
    m.set_mode("LOITER")
    assert wait_ack(m, mavutil.mavlink.MAV_CMD_DO_SET_MODE) == mavutil.mavlink.MAV_RESULT_ACCEPTED
    m.set_mode("AUTO")  # not simulated: refused
    assert wait_ack(m, mavutil.mavlink.MAV_CMD_DO_SET_MODE) == mavutil.mavlink.MAV_RESULT_FAILED
    m.set_mode("GUIDED")
    assert wait_ack(m, mavutil.mavlink.MAV_CMD_DO_SET_MODE) == mavutil.mavlink.MAV_RESULT_ACCEPTED

    m.arducopter_arm()
    assert wait_ack(m, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM) == mavutil.mavlink.MAV_RESULT_ACCEPTED
    m.motors_armed_wait()
    garbage(junk, port, rng)
    m.mav.command_long_send(m.target_system, m.target_component, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 5.0)
    assert wait_ack(m, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF) == mavutil.mavlink.MAV_RESULT_ACCEPTED
    wait_msg(m, "STATUSTEXT", lambda t: t.text.startswith("SIM: takeoff complete"), 12, "takeoff complete")
    start = wait_msg(m, "LOCAL_POSITION_NED", lambda l: abs(l.z + 5.0) < 0.2, 3, "5 m up")
    g = wait_msg(m, "GLOBAL_POSITION_INT", lambda g: True, 2, "GLOBAL_POSITION_INT")
    assert abs(g.relative_alt - 5000) < 250 and abs(g.alt - 295_000) < 250
    assert g.hdg < 100 or g.hdg > 35_900  # started facing north

    # MAVROS-style velocity setpoints, east 1 m/s at 20 Hz for 2.5 s, garbage in between.
    t_end = time.monotonic() + 2.5
    n = 0
    while time.monotonic() < t_end:
        m.mav.set_position_target_local_ned_send(0, m.target_system, m.target_component, mavutil.mavlink.MAV_FRAME_LOCAL_NED,
                                                 VEL_ONLY_MASK, 0, 0, 0, 0.0, 1.0, 0.0, 0, 0, 0, 0, 0)
        n += 1
        if n % 5 == 0:
            garbage(junk, port, rng)
        latest(m, "HEARTBEAT")
        time.sleep(0.05)
    moving = latest(m, "LOCAL_POSITION_NED")
    assert abs(moving.vy - 1.0) < 0.1 and abs(moving.vx) < 0.1, moving
    assert moving.y - start.y > 1.0
    assert abs(moving.z + 5.0) < 0.2

    # Stop streaming: GUID_TIMEOUT (1.5 s here) later the velocity is zeroed.
    wait_msg(m, "STATUSTEXT", lambda t: "guided velocity timeout" in t.text, 4, "guided timeout text")
    wait_msg(m, "LOCAL_POSITION_NED", lambda l: abs(l.vy) < 0.05, 4, "stopped")
    junk.close()


def px4_recv(sock, timeout_s):
    """[(first byte of the datagram, [messages])] received within timeout_s."""
    dec = mav2.MAVLink(None)
    dec.robust_parsing = True
    got = []
    end = time.monotonic() + timeout_s
    sock.settimeout(0.05)
    while time.monotonic() < end:
        try:
            data, _ = sock.recvfrom(4096)
        except socket.timeout:
            continue
        msgs = dec.parse_buffer(data) or []
        got.append((data[0], [x for x in msgs if x.get_type() != "BAD_DATA"]))
    return got


def px4_drain(sock):
    """Read everything queued; the newest message of each type."""
    dec = mav2.MAVLink(None)
    dec.robust_parsing = True
    newest = {}
    sock.setblocking(False)
    try:
        while True:
            data, _ = sock.recvfrom(4096)
            for x in dec.parse_buffer(data) or []:
                newest[x.get_type()] = x
    except BlockingIOError:
        pass
    return newest


def px4_wait(sock, timeout_s, what, cond):
    dec = mav2.MAVLink(None)
    dec.robust_parsing = True
    end = time.monotonic() + timeout_s
    sock.settimeout(0.05)
    while time.monotonic() < end:
        try:
            data, _ = sock.recvfrom(4096)
        except socket.timeout:
            continue
        for x in dec.parse_buffer(data) or []:
            if cond(data[0], x):
                return x
    raise AssertionError(f"timed out waiting for {what}")


def test_px4_mavlink1_until_spoken_to_in_2_and_offboard_rules(tmp_path):
    p, port = start_sitl(tmp_path, "--flavour", "px4")
    try:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        to = ("127.0.0.1", port)
        enc = mav2.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        rng = random.Random(2)

        def send(msg, v1):
            s.sendto(msg.pack(enc, force_mavlink1=v1), to)

        def cmd(command, params, v1):
            send(enc.command_long_encode(1, 1, command, 0, *params), v1)

        def setpoint_up(v1=False):
            send(enc.set_position_target_local_ned_encode(0, 1, 1, mav2.MAV_FRAME_LOCAL_NED, VEL_ONLY_MASK,
                                                          0, 0, 0, 0, 0, -1.0, 0, 0, 0, 0, 0), v1)

        # Spoken to in MAVLink 1: everything comes back in MAVLink 1.
        send(enc.heartbeat_encode(mav2.MAV_TYPE_GCS, mav2.MAV_AUTOPILOT_INVALID, 0, 0, 0), True)
        got = px4_recv(s, 1.5)
        assert got, p.text()
        assert {b for b, _ in got} == {0xFE}, "MAVLink 1 only"
        hbs = [x for _, ms in got for x in ms if x.get_type() == "HEARTBEAT"]
        assert hbs and hbs[-1].autopilot == mav2.MAV_AUTOPILOT_PX4 and hbs[-1].custom_mode == PX4_LOITER
        garbage(s, port, rng)

        # OFFBOARD without a setpoint stream: refused.
        cmd(mav2.MAV_CMD_DO_SET_MODE, [mav2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0, 0, 0, 0, 0], True)
        ack = px4_wait(s, 2, "DO_SET_MODE ack", lambda b, x: x.get_type() == "COMMAND_ACK" and x.command == 176)
        assert ack.result == mav2.MAV_RESULT_TEMPORARILY_REJECTED
        cmd(mav2.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0], True)
        ack = px4_wait(s, 2, "arm ack", lambda b, x: x.get_type() == "COMMAND_ACK" and x.command == 400)
        assert ack.result == mav2.MAV_RESULT_ACCEPTED

        # Spoken to in MAVLink 2: it switches for good.
        send(enc.heartbeat_encode(mav2.MAV_TYPE_GCS, mav2.MAV_AUTOPILOT_INVALID, 0, 0, 0), False)
        px4_wait(s, 2, "a MAVLink 2 frame", lambda b, x: b == 0xFD)
        assert {b for b, _ in px4_recv(s, 0.5)} == {0xFD}

        # A setpoint stream at 20 Hz, then OFFBOARD via SET_MODE (PX4 acks it as 176).
        for i in range(20):
            setpoint_up()
            if i % 5 == 0:
                garbage(s, port, rng)
            time.sleep(0.05)
        send(enc.set_mode_encode(1, mav2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_OFFBOARD), False)
        ack = px4_wait(s, 2, "SET_MODE ack", lambda b, x: x.get_type() == "COMMAND_ACK" and x.command == 176)
        assert ack.result == mav2.MAV_RESULT_ACCEPTED
        newest = {}
        for _ in range(40):
            setpoint_up()
            newest.update(px4_drain(s))
            time.sleep(0.05)
        newest.update(px4_drain(s))
        lp = newest["LOCAL_POSITION_NED"]
        assert lp.z < -1.0 and abs(lp.vz + 1.0) < 0.15, lp  # climbing at 1 m/s in OFFBOARD, from the ground
        hb = newest["HEARTBEAT"]
        assert hb.custom_mode == PX4_OFFBOARD and hb.base_mode & mav2.MAV_MODE_FLAG_SAFETY_ARMED

        # Stream stops: after COM_OF_LOSS_T (1 s) it leaves OFFBOARD and holds.
        t0 = time.monotonic()
        px4_wait(s, 3, "AUTO.LOITER heartbeat", lambda b, x: x.get_type() == "HEARTBEAT" and x.custom_mode == PX4_LOITER)
        assert time.monotonic() - t0 > 0.5
        px4_wait(s, 4, "holding", lambda b, x: x.get_type() == "LOCAL_POSITION_NED" and abs(x.vz) < 0.05)
        s.close()
    finally:
        p.stop()
    assert "panicked" not in p.text(), p.text()
