"""mavlink_bridge (the MAVROS stand-in) as a process between a fake flight controller
(tests/python/fake_fcu.py: pymavlink, ArduPilot and PX4 flavours) and Cyclone DDS with ROS 2
naming: /mavros/state, the set_mode / arming / takeoff / land services, velocity setpoints
(ENU -> NED, 20 Hz re-stream, watchdog, NaN/absurd rejection, limits), the companion heartbeat,
the connection timeout, a late joiner of the latched state, MAVLink 2 signing, a serial link over a
pty and the transparent GCS forward. Everything stays on 127.0.0.1 (and DDS in the private
loopback-only namespace)."""
from __future__ import annotations

import math
import os
import pty
import socket
import statistics
import threading
import time
import tty

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from conftest import Proc, binary
from fake_fcu import FakeFCU
from plumetrack_ros.dds import SENSOR, RosParticipant, qos, wait_matched
from plumetrack_ros.msgdefs import from_json
from plumetrack_ros.params import ParamClient, ServiceClient
from plumetrack_ros.testing import free_udp_port

VEL_ONLY_MASK = 0x5C7  # 1479
COMPANION = (1, 191)
STATE_ALL = qos(transient_local=True, depth=100)  # latched, but keeps every sample it is given


def stamp_now() -> dict:
    t = time.time()
    return {"sec": int(t), "nanosec": int((t % 1) * 1e9)}


def twist(x=0.0, y=0.0, z=0.0, wz=0.0) -> object:
    return from_json("geometry_msgs/msg/TwistStamped", {
        "header": {"stamp": stamp_now(), "frame_id": "map"},
        "twist": {"linear": {"x": x, "y": y, "z": z}, "angular": {"x": 0.0, "y": 0.0, "z": wz}}})


class Streamer:
    """Publishes a (changeable) ENU velocity on /mavros/setpoint_velocity/cmd_vel at a rate, in a thread."""

    def __init__(self, writer, hz: float = 10.0):
        self.writer, self.period = writer, 1.0 / hz
        self.value = (0.0, 0.0, 0.0, 0.0)
        self.last_t = None
        self._stop = threading.Event()
        self._th = threading.Thread(target=self._run, daemon=True)
        self._th.start()

    def _run(self):
        while not self._stop.is_set():
            self.writer.write(twist(*self.value))
            self.last_t = time.monotonic()
            self._stop.wait(self.period)

    def stop(self) -> float:
        """Stops; returns the time of the last setpoint published."""
        self._stop.set()
        self._th.join(2)
        return self.last_t


class Rig:
    """One bridge process, its fake FCU and a Cyclone DDS participant speaking to it."""

    def __init__(self, tmp_path, name, fcu: FakeFCU | None, fcu_url: str, params: list[str]):
        self.fcu = fcu
        args = [binary("mavlink_bridge"), "--ros-args", "-p", f"fcu_url:={fcu_url}"]
        for p in params:
            args += ["-p", p]
        # Cyclone's request/reply mapping for the services, as a ROS 2 user on Cyclone DDS would have
        self.proc = Proc(args, env={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, tmp_path=tmp_path, name=name)
        self.dp = RosParticipant()
        self.state_reader = self.dp.subscriber("/mavros/state", "mavros_msgs/msg/State", STATE_ALL)
        self.states: list[tuple[float, object]] = []  # (receive time, State), all seen
        self.set_mode = ServiceClient(self.dp, "/mavros/set_mode", "mavros_msgs/srv/SetMode")
        self.arming = ServiceClient(self.dp, "/mavros/cmd/arming", "mavros_msgs/srv/CommandBool")
        self.takeoff = ServiceClient(self.dp, "/mavros/cmd/takeoff", "mavros_msgs/srv/CommandTOL")
        self.land = ServiceClient(self.dp, "/mavros/cmd/land", "mavros_msgs/srv/CommandTOL")
        self.cmd_vel = self.dp.publisher("/mavros/setpoint_velocity/cmd_vel", "geometry_msgs/msg/TwistStamped", SENSOR)
        end = time.monotonic() + 15
        while not self.state_reader.get_matched_publications():
            assert self.proc.p.poll() is None, f"the bridge exited ({self.proc.p.returncode})\n" + self.proc.text()
            assert time.monotonic() < end, "the bridge's /mavros/state writer never matched\n" + self.proc.text()
            time.sleep(0.05)

    def poll(self) -> None:
        now = time.monotonic()
        for s in self.state_reader.take(N=100):
            self.states.append((now, s))

    def state(self, cond, timeout_s: float, what: str):
        """The first new-or-latest state satisfying cond, waiting up to timeout_s."""
        end = time.monotonic() + timeout_s
        self.poll()
        checked = max(0, len(self.states) - 1)  # the latest one already seen, and everything newer
        while True:
            self.poll()
            for _, s in self.states[checked:]:
                if cond(s):
                    return s
            checked = len(self.states)
            if time.monotonic() >= end:
                break
            time.sleep(0.02)
        last = self.states[-1][1] if self.states else None
        raise AssertionError(f"timed out waiting for /mavros/state {what}; last: {last}\n--- bridge log ---\n{self.proc.text()[-3000:]}")

    def latest(self):
        self.poll()
        return self.states[-1][1] if self.states else None

    def connected(self, timeout_s: float = 10.0):
        return self.state(lambda s: s.connected, timeout_s, "connected")

    def mode(self, name: str, timeout_s: float = 3.0):
        return self.state(lambda s: s.connected and s.mode == name, timeout_s, f"mode {name}")

    def call_set_mode(self, custom_mode: str, base_mode: int = 0, timeout_s: float = 8.0) -> bool:
        return self.set_mode.call({"base_mode": base_mode, "custom_mode": custom_mode}, timeout_s)["mode_sent"]

    def call_arm(self, value: bool, timeout_s: float = 8.0) -> tuple[bool, int]:
        r = self.arming.call({"value": value}, timeout_s)
        return r["success"], r["result"]

    def call_tol(self, client, altitude: float = 0.0, timeout_s: float = 8.0) -> tuple[bool, int]:
        r = client.call({"min_pitch": 0.0, "yaw": 0.0, "latitude": 0.0, "longitude": 0.0, "altitude": altitude}, timeout_s)
        return r["success"], r["result"]

    def close(self) -> int:
        if self.fcu:
            self.fcu.stop()
        rc = self.proc.stop()
        return rc


@pytest.fixture
def make_rig(isolated_net, tmp_path):
    rigs: list[Rig] = []

    def make(flavour: str | None = "ardupilot", *params: str, fcu_kwargs: dict | None = None, fcu_url: str | None = None) -> Rig:
        bridge_port = free_udp_port()
        fcu = None
        if flavour is not None:
            fcu = FakeFCU(flavour, remote_port=bridge_port, **(fcu_kwargs or {})).start()
        url = fcu_url or f"udp://127.0.0.1:{bridge_port}@127.0.0.1:{fcu.port}"
        if not any(p.startswith("conn.timeout:=") for p in params):
            params = ("conn.timeout:=3.0", *params)  # 1 Hz heartbeats: a 1 s timeout would flap
        rig = Rig(tmp_path, f"mavlink_bridge{len(rigs)}", fcu, url, list(params))
        rigs.append(rig)
        return rig

    yield make
    for r in rigs:
        rc = r.close()
        text = r.proc.text()
        assert "panicked" not in text, text
        assert rc in (0, -2), f"bridge exit status {rc}\n{text}"


def heartbeats_from_bridge(fcu: FakeFCU, since: float = 0.0):
    return [r for r in fcu.messages("HEARTBEAT", since) if r.src == COMPANION]


# ------------------------------------------------------------------------------------------------
# state, modes and commands, per flavour


def test_ardupilot_state_set_mode_arm_takeoff_land(make_rig):
    rig = make_rig("ardupilot")
    fcu = rig.fcu
    s = rig.connected()
    assert s.mode == "STABILIZE" and not s.armed and not s.guided, s
    assert s.system_status == mav.MAV_STATE_STANDBY

    # The bridge speaks MAVLink 2 to an FCU it heard speaking 2 (mavlink_version auto).
    assert fcu.wait(lambda: len(heartbeats_from_bridge(fcu)) >= 1, 3), "no companion heartbeat"
    t_conn = time.monotonic()
    assert fcu.wait(lambda: any(r.t > t_conn for r in heartbeats_from_bridge(fcu)), 2.5)
    assert all(r.version == 2 for r in heartbeats_from_bridge(fcu, t_conn)), "bridge still in MAVLink 1 after hearing 2"

    assert rig.call_set_mode("GUIDED") is True
    cmd = [r.msg for r in fcu.commands if r.msg.command == mav.MAV_CMD_DO_SET_MODE][-1]
    assert int(cmd.param1) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and int(cmd.param2) == 4, cmd
    assert (cmd.target_system, cmd.target_component) == (1, 1)
    s = rig.mode("GUIDED")
    assert s.guided and not s.armed

    # refused by the FCU (no mission for AUTO): mode_sent false, mode unchanged
    assert rig.call_set_mode("AUTO") is False
    assert fcu.mode == "GUIDED"
    # a number works as well as a name
    assert rig.call_set_mode("5") is True
    rig.mode("LOITER")
    assert rig.call_set_mode("GUIDED") is True
    rig.mode("GUIDED")

    # takeoff while disarmed: the FCU's FAILED comes back as result 4
    assert rig.call_tol(rig.takeoff, 5.0) == (False, mav.MAV_RESULT_FAILED)
    assert rig.call_arm(True) == (True, mav.MAV_RESULT_ACCEPTED)
    arm = [r for r in fcu.commands if r.msg.command == mav.MAV_CMD_COMPONENT_ARM_DISARM][-1]
    assert arm.msg.param1 == 1.0 and arm.src == COMPANION
    s = rig.state(lambda s: s.armed, 3, "armed")
    assert s.mode == "GUIDED" and s.system_status == mav.MAV_STATE_ACTIVE
    assert rig.call_tol(rig.takeoff, 5.0) == (True, mav.MAV_RESULT_ACCEPTED)
    tk = [r.msg for r in fcu.commands if r.msg.command == mav.MAV_CMD_NAV_TAKEOFF][-1]
    assert tk.param7 == 5.0, tk
    assert rig.call_tol(rig.land) == (True, mav.MAV_RESULT_ACCEPTED)
    rig.mode("LAND")

    # docs/nodes.md: one disconnected state at start-up (as MAVROS), then one per heartbeat, the
    # first connected one already naming the mode (this reader keeps every sample it is given)
    first = rig.states[0][1]
    assert not first.connected and first.mode == "", f"first /mavros/state: {first}"
    first_connected = next(x for _, x in rig.states if x.connected)
    assert first_connected.mode == "STABILIZE", f"first connected /mavros/state: {first_connected}"


def test_px4_state_offboard_needs_a_stream_arm_takeoff(make_rig):
    rig = make_rig("px4")
    fcu = rig.fcu
    s = rig.connected()
    assert s.mode == "AUTO.LOITER" and s.guided and not s.armed, s

    # PX4 starts in MAVLink 1 and the bridge (auto) answers in 1: neither side switches.
    time.sleep(1.2)
    hbs = heartbeats_from_bridge(fcu)
    assert hbs, "no companion heartbeat"
    assert {r.version for r in hbs} == {1}, [r.version for r in hbs]
    assert not fcu.v2

    # OFFBOARD without a setpoint stream: the FCU refuses, mode_sent false
    assert rig.call_set_mode("OFFBOARD") is False
    cmd = [r.msg for r in fcu.commands if r.msg.command == mav.MAV_CMD_DO_SET_MODE][-1]
    assert (int(cmd.param2), int(cmd.param3)) == (6, 0), cmd
    assert fcu.mode == "AUTO.LOITER"
    # takeoff while disarmed: PX4's TEMPORARILY_REJECTED comes back as result 1
    assert rig.call_tol(rig.takeoff, 5.0) == (False, mav.MAV_RESULT_TEMPORARILY_REJECTED)

    assert wait_matched(rig.cmd_vel, 5)
    st = Streamer(rig.cmd_vel, 10.0)
    st.value = (0.0, 0.0, 1.0, 0.0)  # up 1 m/s
    try:
        time.sleep(0.8)
        assert rig.call_set_mode("OFFBOARD") is True
        s = rig.mode("OFFBOARD")
        assert s.guided
        assert rig.call_arm(True) == (True, mav.MAV_RESULT_ACCEPTED)
        rig.state(lambda s: s.armed and s.mode == "OFFBOARD", 3, "armed in OFFBOARD")
        time.sleep(0.5)
        assert fcu.pos[2] < -0.1, f"not climbing in OFFBOARD: {fcu.pos}"
    finally:
        t_last = st.stop()
    # stream stops: the bridge's watchdog zero, then silence; 1 s later PX4 leaves OFFBOARD
    s = rig.mode("AUTO.LOITER", 4)
    assert time.monotonic() - t_last > 0.9
    zeros = [sp for sp in fcu.setpoints_since(t_last) if sp.is_zero]
    assert len(zeros) == 1, f"{len(zeros)} zero setpoints after the stream stopped"
    assert s.armed
    assert rig.call_tol(rig.takeoff, 5.0) == (True, mav.MAV_RESULT_ACCEPTED)
    rig.mode("AUTO.TAKEOFF")


def test_px4_handover_needs_the_supervisors_hold_stream(make_rig, tmp_path):
    """mission_supervisor started and waiting for the handover, on a PX4: without its hold stream
    (hold_stream_while_waiting off) the FCU refuses OFFBOARD (TEMPORARILY_REJECTED); with it,
    OFFBOARD is accepted, and what reached the FCU before the switch was zero velocity only, with
    no watchdog trip in the bridge."""
    from plumetrack_ros.msgdefs import to_json

    rig = make_rig("px4")
    fcu = rig.fcu
    assert rig.connected().mode == "AUTO.LOITER"
    # every state kept: on the fake FCU's ground TRACKING lasts one step before the minimum-height FAILSAFE
    phases = rig.dp.subscriber("/supervisor/state", "plume_msgs/msg/MissionState", STATE_ALL)

    def supervisor(stream: bool) -> Proc:
        return Proc([binary("mission_supervisor"), "--ros-args", "-p", "autostart:=true", "-p", f"hold_stream_while_waiting:={str(stream).lower()}"],
                    env={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, tmp_path=tmp_path, name=f"mission_supervisor_{stream}")

    def phase_reached(name: str, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if any(to_json("plume_msgs/msg/MissionState", m)["phase_name"] == name for m in phases.take(N=64)):
                return True
            time.sleep(0.05)
        return False

    quiet = supervisor(False)
    assert quiet.wait_for("setpoints at", 30), quiet.text()
    assert phase_reached("WAIT_FOR_GUIDED", 15), quiet.text()
    time.sleep(1.5)
    assert not fcu.setpoints_since(0.0), "no stream asked for, none sent"
    assert rig.call_set_mode("OFFBOARD") is False, "PX4 refuses OFFBOARD without a setpoint stream"
    assert fcu.mode == "AUTO.LOITER"
    assert quiet.stop() in (0, -2), quiet.text()

    streaming = supervisor(True)
    assert streaming.wait_for("setpoints at", 30), streaming.text()
    t0 = time.monotonic()
    time.sleep(1.5)
    before = fcu.setpoints_since(t0)
    assert len(before) >= 20, f"{len(before)} setpoints in 1.5 s: the hold stream runs at 20 Hz"
    assert all(sp.is_zero for sp in before), "the hold stream is zero velocity"
    assert rig.call_set_mode("OFFBOARD") is True, "OFFBOARD with the hold stream running"
    rig.mode("OFFBOARD")
    assert phase_reached("TRACKING", 5), streaming.text()
    log = rig.proc.text()
    assert "watchdog:" not in log and "no setpoint for" not in log, "the hold stream is not a fault: " + log[-2000:]
    assert streaming.stop() in (0, -2), streaming.text()


def test_px4_speaks_mavlink2_when_the_bridge_does(make_rig):
    rig = make_rig("px4", "mavlink_version:=2")
    fcu = rig.fcu
    rig.connected()
    assert fcu.wait(lambda: fcu.v2, 3), "the fake PX4 never heard MAVLink 2"
    hbs = heartbeats_from_bridge(fcu)
    assert hbs and {r.version for r in hbs} == {2}
    t = time.monotonic()
    time.sleep(1.2)
    s = rig.latest()
    assert s.connected and s.mode == "AUTO.LOITER"
    # after the switch the FCU's frames are MAVLink 2 and still understood
    assert rig.call_arm(True) == (True, mav.MAV_RESULT_ACCEPTED)
    assert all(buf[0] == 0xFD for ts, buf in fcu.sent if ts > t)


def test_ack_timeout_pending_refusal_and_resent_request(make_rig):
    rig = make_rig("ardupilot", "cmd.command_ack_timeout:=1.5")
    fcu = rig.fcu
    rig.connected()
    other = ServiceClient(rig.dp, "/mavros/cmd/arming", "mavros_msgs/srv/CommandBool")
    assert wait_matched(other.writer, 5) and wait_matched(other.reader, 5)
    time.sleep(0.5)
    fcu.silent_commands.add(mav.MAV_CMD_COMPONENT_ARM_DISARM)  # the FCU never acks arming
    first = {}
    th = threading.Thread(target=lambda: first.update(r=rig.call_arm(True)), daemon=True)
    t0 = time.monotonic()
    th.start()
    assert fcu.wait(lambda: any(c.msg.command == 400 for c in fcu.commands), 1.0), "arming never reached the FCU"
    # a second arming call while the first is pending: refused, TEMPORARILY_REJECTED
    r = other.call({"value": True}, 3.0)
    assert (r["success"], r["result"]) == (False, mav.MAV_RESULT_TEMPORARILY_REJECTED), r
    th.join(5)
    dt = time.monotonic() - t0
    # the first times out as MAVROS does (success false, result 0) after cmd.command_ack_timeout;
    # its client resent the same request after 1 s, which must not reach the FCU again
    assert first.get("r") == (False, 0), first
    assert 1.3 <= dt <= 2.5, f"answered after {dt:.2f} s (ack timeout 1.5 s)"
    sent = [c for c in fcu.commands if c.msg.command == 400]
    assert len(sent) == 1, f"{len(sent)} COMMAND_LONG 400 reached the FCU (one call, one refused, one resend)"


# ------------------------------------------------------------------------------------------------
# setpoints


def guided_rig(make_rig) -> Rig:
    """A bridge on a fake ArduCopter in GUIDED, its cmd_vel writer matched."""
    rig = make_rig("ardupilot")
    rig.connected()
    rig.fcu.set_mode_local("GUIDED")
    rig.mode("GUIDED")
    assert wait_matched(rig.cmd_vel, 5)
    return rig


def test_setpoints_enu_to_ned_restreamed_at_20hz_then_watchdog(make_rig):
    rig = guided_rig(make_rig)
    fcu = rig.fcu
    value = (0.5, 1.0, 0.3, 0.2)  # ENU east 0.5, north 1.0, up 0.3, yaw left 0.2 rad/s
    windows = {}
    for hz in (20.0, 10.0):  # the controllers' rate, and slower: the FCU sees the 20 Hz stream either way
        st = Streamer(rig.cmd_vel, hz)
        st.value = value
        try:
            time.sleep(0.5)
            t0 = time.monotonic()
            time.sleep(1.5)
            windows[hz] = [sp for sp in fcu.setpoints_since(t0) if sp.t < t0 + 1.5]
        finally:
            t_last = st.stop()
    assert all(windows.values()), "no SET_POSITION_TARGET_LOCAL_NED reached the FCU\n" + rig.proc.text()[-2000:]
    for sp in windows[20.0] + windows[10.0]:
        assert sp.type_mask == VEL_ONLY_MASK and sp.coordinate_frame == mav.MAV_FRAME_LOCAL_NED, sp
        assert (sp.target_system, sp.target_component) == (1, 1) and sp.src == COMPANION, sp
        assert sp.vx == pytest.approx(1.0, abs=1e-5) and sp.vy == pytest.approx(0.5, abs=1e-5), sp
        assert sp.vz == pytest.approx(-0.3, abs=1e-5) and sp.yaw_rate == pytest.approx(-0.2, abs=1e-5), sp
    # watchdog: ~0.5 s after the last setpoint one zero, then nothing
    assert fcu.wait(lambda: any(sp.is_zero for sp in fcu.setpoints_since(t_last)), 1.5), "no watchdog zero"
    time.sleep(1.5)
    after = fcu.setpoints_since(t_last)
    zi = next(i for i, sp in enumerate(after) if sp.is_zero)
    dt = after[zi].t - t_last
    assert 0.35 <= dt <= 0.8, f"watchdog zero {dt:.2f} s after the last setpoint (timeout 0.5 s)"
    assert all(not sp.is_zero for sp in after[:zi]), "zeros before the watchdog tripped"
    assert after[zi + 1:] == [], f"{len(after) - zi - 1} setpoints after the watchdog zero"

    # a new setpoint resumes streaming (and the watchdog trips again)
    t1 = time.monotonic()
    rig.cmd_vel.write(twist(0.0, 0.0, 0.0, 0.1))
    assert fcu.wait(lambda: len(fcu.setpoints_since(t1)) >= 5, 1.5), "streaming did not resume"
    assert fcu.setpoints_since(t1)[0].yaw_rate == pytest.approx(-0.1, abs=1e-5)

    # rate last, so that the checks above run whatever it is
    stats = {}
    for hz, w in windows.items():
        gaps = [b.t - a.t for a, b in zip(w, w[1:])]
        stats[hz] = f"published at {hz:.0f} Hz: {len(w) / 1.5:.1f} Hz at the FCU, gaps min {min(gaps) * 1e3:.0f} / " \
                    f"median {statistics.median(gaps) * 1e3:.0f} / max {max(gaps) * 1e3:.0f} ms"
    for hz, w in windows.items():
        gaps = sorted(b.t - a.t for a, b in zip(w, w[1:]))
        # A process on these VMs is sometimes not scheduled for up to ~80 ms (a bare 1 ms sleep
        # loop sees it too), so single gaps are bounded loosely and the bulk of them tightly: the
        # bridge re-sends a setpoint 1.5 periods (75 ms) after it when no newer one came, so gaps
        # of a 10 Hz producer are 75 / 25 ms by design; 90 % must stay under two periods.
        assert gaps[int(0.9 * len(gaps))] < 0.100, f"more than a tenth of the gaps over 100 ms; {stats}"
        assert gaps[-1] < 0.250, f"a gap of more than five 20 Hz periods in the stream; {stats}"
        assert 16.0 <= len(w) / 1.5 <= 24.0, f"expected ~20 Hz at the FCU (each setpoint on arrival, the last re-sent " \
                                               f"at 20 Hz only while no newer one comes); {stats}"


def test_setpoint_safety_nan_absurd_and_limits(make_rig):
    rig = guided_rig(make_rig)
    fcu = rig.fcu
    st = Streamer(rig.cmd_vel, 10.0)
    try:
        st.value = (1.0, 0.0, 0.0, 0.0)
        assert fcu.wait(lambda: fcu.setpoints and fcu.setpoints[-1].vy == pytest.approx(1.0), 2), "no setpoint"

        # NaN: never forwarded, a zero instead (and the zero replaces the old setpoint)
        t_nan = time.monotonic()
        st.value = (float("nan"), 0.0, 0.0, 0.0)
        time.sleep(0.7)
        sps = fcu.setpoints_since(t_nan)
        assert all(all(math.isfinite(v) for v in (s.vx, s.vy, s.vz, s.yaw_rate)) for s in sps)
        zi = next((i for i, s in enumerate(sps) if s.is_zero), None)
        assert zi is not None, f"no zero setpoint after NaN: {sps[-3:]}"
        assert sps[zi].t - t_nan < 0.3
        assert all(s.is_zero for s in sps[zi:]), "the old setpoint is still streamed after a NaN"

        # over the limits: clamped (horizontal norm 2.5 keeping direction, vertical 4, yaw rate 0.3)
        t_fast = time.monotonic()
        st.value = (3.0, 4.0, -6.0, 1.0)
        time.sleep(0.5)
        sp = fcu.setpoints_since(t_fast)[-1]
        assert (sp.vx, sp.vy, sp.vz, sp.yaw_rate) == pytest.approx((2.0, 1.5, 4.0, -0.3), abs=1e-4), sp

        # absurd speed: rejected, zero sent
        t_abs = time.monotonic()
        st.value = (60.0, 0.0, 0.0, 0.0)
        time.sleep(0.5)
        sps = fcu.setpoints_since(t_abs)
        assert sps and sps[-1].is_zero, f"60 m/s not rejected: {sps[-1:]}"

        # a big but not absurd yaw rate is clamped; an absurd one (> 20 rad/s) rejected, zero sent
        t_yaw = time.monotonic()
        st.value = (0.0, 1.0, 0.0, 15.0)
        time.sleep(0.4)
        sp = fcu.setpoints_since(t_yaw)[-1]
        assert (sp.vx, sp.vy, sp.vz, sp.yaw_rate) == pytest.approx((1.0, 0.0, 0.0, -0.3), abs=1e-4), sp
        t_yaw = time.monotonic()
        st.value = (0.0, 1.0, 0.0, 25.0)
        time.sleep(0.4)
        sps = fcu.setpoints_since(t_yaw)
        assert sps and sps[-1].is_zero, f"25 rad/s yaw rate not rejected as absurd (> 20 rad/s): {sps[-1:]}"
    finally:
        st.stop()


def test_safety_limits_lowered_live_and_never_raised_past_start_up(make_rig):
    rig = guided_rig(make_rig)
    fcu = rig.fcu
    params = ParamClient("/mavlink_bridge", rig.dp)
    st = Streamer(rig.cmd_vel, 10.0)
    try:
        st.value = (3.0, 0.0, 0.0, 0.0)
        assert fcu.wait(lambda: fcu.setpoints and fcu.setpoints[-1].vy == pytest.approx(2.5), 2), "not clamped to 2.5 m/s"
        assert params.set({"safety.max_horizontal_mps": 1.0}) == [(True, "")]
        assert rig.proc.wait_for("now safety.max_horizontal_mps=1", 5), rig.proc.text()
        t_low = time.monotonic()
        time.sleep(0.4)
        sp = fcu.setpoints_since(t_low)[-1]
        assert (sp.vx, sp.vy) == pytest.approx((0.0, 1.0), abs=1e-4), sp
        # Back up to the start-up 2.5 is allowed; above it is refused, naming the range.
        assert params.set({"safety.max_horizontal_mps": 2.5}) == [(True, "")]
        ok, why = params.set({"safety.max_horizontal_mps": 3.0})[0]
        assert not ok and "safety.max_horizontal_mps" in why and "2.5" in why, why
        assert params.get(["safety.max_horizontal_mps"]) == [2.5]
        ok, why = params.set({"fcu_url": "udp://127.0.0.1:1@127.0.0.1:2"})[0]
        assert not ok and "read-only" in why, why
    finally:
        st.stop()


# ------------------------------------------------------------------------------------------------
# link


def test_companion_heartbeat_1hz(make_rig):
    rig = make_rig("ardupilot")
    fcu = rig.fcu
    rig.connected()
    t0 = time.monotonic()
    time.sleep(3.5)
    hbs = heartbeats_from_bridge(fcu, t0)
    assert 3 <= len(hbs) <= 4, [r.t - t0 for r in hbs]
    for r in hbs:
        assert r.msg.type == mav.MAV_TYPE_ONBOARD_CONTROLLER and r.msg.autopilot == mav.MAV_AUTOPILOT_INVALID, r.msg
    gaps = [b.t - a.t for a, b in zip(hbs, hbs[1:])]
    assert all(0.8 <= g <= 1.2 for g in gaps), gaps


def test_connection_timeout_and_calls_fail_fast_when_disconnected(make_rig):
    rig = make_rig("ardupilot", "conn.timeout:=1.0", "cmd.command_ack_timeout:=3.0", fcu_kwargs={"heartbeat_hz": 5.0})
    fcu = rig.fcu
    rig.connected()
    assert rig.call_set_mode("GUIDED") is True  # the services are matched and warm
    fcu.stop()
    hb_times = [ts for ts, buf in fcu.sent if buf[0] == 0xFD and buf[7:10] == b"\x00\x00\x00"]
    t_last_hb = hb_times[-1]
    n_before = len(rig.states)
    s = rig.state(lambda s: not s.connected, 3.0, "connected: false")
    t_false = next(t for t, x in rig.states[n_before:] if x is s)
    assert 0.8 <= t_false - t_last_hb <= 1.8, f"connected false {t_false - t_last_hb:.2f} s after the last heartbeat (conn.timeout 1.0)"
    time.sleep(1.5)
    rig.poll()
    later = [x for t, x in rig.states if t > t_false]
    assert later == [], f"{len(later)} more states after connected false (expected it once)"

    failed = (False, mav.MAV_RESULT_FAILED)  # docs/nodes.md: "fails at once (result 4, FAILED)"
    for name, call, expect in (("arming", lambda: rig.call_arm(True), failed),
                               ("takeoff", lambda: rig.call_tol(rig.takeoff, 5.0), failed),
                               ("set_mode", lambda: rig.call_set_mode("LOITER"), False)):
        t = time.monotonic()
        got = call()
        dt = time.monotonic() - t
        assert got == expect, f"{name} while disconnected: {got}"
        assert dt < 0.5, f"{name} took {dt:.2f} s while disconnected (should fail at once, ack timeout 3 s)"


def test_late_joiner_of_the_latched_state(make_rig):
    rig = make_rig("ardupilot", "conn.timeout:=10.0", fcu_kwargs={"heartbeat_hz": 10.0})
    fcu = rig.fcu
    rig.connected()
    for i in range(24):  # ~24 heartbeats of alternating modes -> that many states
        fcu.set_mode_local("LOITER" if i % 2 else "GUIDED")
        time.sleep(0.1)
    fcu.set_mode_local("POSHOLD")
    rig.mode("POSHOLD")
    time.sleep(0.25)
    fcu.heartbeat_enabled = False
    time.sleep(0.5)
    rig.poll()
    early = [x for _, x in rig.states]
    assert len(early) >= 15, f"only {len(early)} states published"
    newest = early[-1]
    assert newest.mode == "POSHOLD"
    key = lambda x: (x.header.stamp.sec, x.header.stamp.nanosec, x.mode)

    late = RosParticipant()
    # the documented QoS (keep last 1), a typical rclpy depth (10), and one that keeps all it is given
    readers = {f"keep_last_{d}": late.subscriber("/mavros/state", "mavros_msgs/msg/State", qos(transient_local=True, depth=d))
               for d in (1, 10, 100)}
    got = {k: [] for k in readers}
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        for k, r in readers.items():
            got[k].extend(r.take(N=100))
        time.sleep(0.005)
    report = {k: [(x.connected, x.mode, x.header.stamp.sec, x.header.stamp.nanosec) for x in v] for k, v in got.items()}
    summary = "; ".join(f"{k}: {len(v)} sample(s), first {report[k][0] if v else None}, last {report[k][-1] if v else None}"
                        for k, v in got.items())
    summary += f"; newest published: {(newest.connected, newest.mode, newest.header.stamp.sec, newest.header.stamp.nanosec)}"
    for k, v in got.items():
        assert v, f"late reader ({k}) got nothing: the latched state is not delivered to a late joiner; {summary}"
        assert key(v[-1]) == key(newest), f"late reader ({k}) did not end on the newest state; {summary}"
    # The writer keeps the last 1 (mavros/state's QoS): a late reader is sent that one alone, whatever
    # its own depth, although the writer still held older states no reader had acknowledged
    # (vendor/rustdds: a durable keep-last writer's late joiner gets only its last N samples).
    for k, v in got.items():
        assert len(v) == 1, f"late reader ({k}) got {len(v)} states, not the newest alone; {summary}; all: {report[k]}"


def test_signing(make_rig, tmp_path):
    key = bytes(range(1, 33))
    key_file = tmp_path / "signing.key"
    key_file.write_text(key.hex() + "\n")
    fcu_port = free_udp_port()
    bridge_port = free_udp_port()
    url = f"udp://127.0.0.1:{bridge_port}@127.0.0.1:{fcu_port}"

    # an unsigned FCU: its frames are dropped, the state never says connected
    plain = FakeFCU("ardupilot", port=fcu_port, remote_port=bridge_port).start()
    rig = make_rig(None, f"signing.key_file:={key_file}", fcu_url=url)
    try:
        assert plain.wait(lambda: len(heartbeats_from_bridge(plain)) >= 2, 4), "no companion heartbeat"
        time.sleep(1.0)
        rig.poll()
        assert not any(x.connected for _, x in rig.states), "an unsigned FCU was accepted"
        hbs = heartbeats_from_bridge(plain)
        assert all(r.signed for r in hbs), "bridge frames are not signed"
        # and the signatures verify with the key
        check = mav.MAVLink(None)
        check.signing.secret_key = key
        for r in hbs:
            m = check.parse_buffer(r.raw)
            assert m and m[0].get_type() == "HEARTBEAT" and m[0]._signed, "bad signature on a bridge frame"
    finally:
        plain.stop()

    # a signing FCU (which accepts only validly signed frames): connected, commands work
    signed = FakeFCU("ardupilot", port=fcu_port, remote_port=bridge_port, signing_key=key).start()
    rig.fcu = signed
    rig.connected(5)
    assert rig.call_arm(True) == (True, mav.MAV_RESULT_ACCEPTED)
    assert signed.armed
    assert signed.wait(lambda: heartbeats_from_bridge(signed), 2.5), "no (validly signed) companion heartbeat reached the signing FCU"
    assert signed.rejected == 0, f"{signed.rejected} bridge frames failed the signature check"


@pytest.fixture
def pty_pair():
    """A pty in raw mode: the bridge gets the slave's path, the fake FCU drives the master. Closed
    after the bridge has stopped (request this fixture before make_rig)."""
    master, slave = pty.openpty()
    tty.setraw(slave)
    yield master, slave
    os.close(master)
    os.close(slave)


def test_serial_link_over_a_pty(pty_pair, make_rig):
    master, slave = pty_pair
    fcu = FakeFCU("ardupilot", serial_fd=master).start()
    rig = make_rig(None, fcu_url=f"serial://{os.ttyname(slave)}:115200")
    rig.fcu = fcu  # stopped by the fixture, before the pty closes
    s = rig.connected()
    assert s.mode == "STABILIZE"
    assert fcu.wait(lambda: len(heartbeats_from_bridge(fcu)) >= 1, 3), "no companion heartbeat over serial"
    fcu.set_mode_local("GUIDED")
    rig.mode("GUIDED")
    assert rig.call_arm(True) == (True, mav.MAV_RESULT_ACCEPTED)
    assert fcu.armed
    rig.state(lambda s: s.armed, 3, "armed")


def test_a_serial_device_that_goes_away_is_opened_again(make_rig, tmp_path):
    """The flight controller's USB cable pulled and plugged back: the device (a pty here, under a
    stable name as /dev/serial/by-id/ gives) vanishes and comes back under the same name, with a
    new device behind it. The bridge reports the link lost and opens the name again by itself."""
    name = tmp_path / "ttyFCU"
    ptys = []

    def plug_in(mode):
        master, slave = pty.openpty()
        tty.setraw(slave)
        ptys.append((master, slave))
        name.symlink_to(os.ttyname(slave))
        fcu = FakeFCU("ardupilot", serial_fd=master).start()
        fcu.set_mode_local(mode)
        return fcu

    fcu = plug_in("STABILIZE")
    rig = make_rig(None, fcu_url=f"serial://{name}:115200")
    rig.fcu = fcu
    try:
        assert rig.connected().mode == "STABILIZE"
        fcu.stop()
        master, slave = ptys.pop()
        os.close(master)
        os.close(slave)
        name.unlink()
        assert rig.proc.wait_for(f"serial device {name} lost", 5), rig.proc.text()[-2000:]
        rig.state(lambda s: not s.connected, 5, "connected = false after conn.timeout (3 s)")
        time.sleep(1.5)  # gone across at least one attempt to open it again
        rig.fcu = fcu = plug_in("GUIDED")
        assert rig.proc.wait_for(f"serial device {name} open again", 3), rig.proc.text()[-2000:]
        rig.state(lambda s: s.connected and s.mode == "GUIDED", 5, "connected to the device plugged back in")
        assert rig.call_arm(True) == (True, mav.MAV_RESULT_ACCEPTED)
        assert fcu.armed
    finally:
        fcu.stop()
        for master, slave in ptys:
            os.close(master)
            os.close(slave)


def test_gcs_forward(make_rig):
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(0.05)
    gcs_port = gcs.getsockname()[1]
    bridge_gcs_port = free_udp_port()
    rig = make_rig("ardupilot", f"gcs_url:=udp://127.0.0.1:{bridge_gcs_port}@127.0.0.1:{gcs_port}")
    fcu = rig.fcu
    rig.connected()
    def gcs_wait(cond, timeout_s, what):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            try:
                data, _ = gcs.recvfrom(65535)
            except socket.timeout:
                continue
            for m in mav.MAVLink(None).parse_buffer(data) or []:
                if m.get_type() != "BAD_DATA" and cond(m):
                    return m, data
        raise AssertionError(f"GCS: timed out waiting for {what}\n{rig.proc.text()[-2000:]}")

    try:
        hb, data = gcs_wait(lambda m: m.get_type() == "HEARTBEAT" and (m.get_srcSystem(), m.get_srcComponent()) == (1, 1), 4,
                            "the FCU's heartbeat")
        assert hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert bytes(hb.get_msgbuf()) in {buf for _, buf in fcu.sent}, "the FCU's heartbeat was changed on the way"

        enc = mav.MAVLink(None, srcSystem=255, srcComponent=190)
        frame = enc.command_long_encode(1, 1, mav.MAV_CMD_USER_1, 0, 1, 2, 3, 4, 5, 6, 7).pack(enc)
        gcs.sendto(frame, ("127.0.0.1", bridge_gcs_port))
        assert fcu.wait(lambda: any(r.src == (255, 190) and r.msg.command == mav.MAV_CMD_USER_1 for r in fcu.commands), 3), \
            "the GCS's COMMAND_LONG did not reach the FCU"
        got = next(r for r in fcu.commands if r.src == (255, 190))
        assert got.raw == frame, "the GCS's frame was changed on the way"
        ack, _ = gcs_wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == mav.MAV_CMD_USER_1, 3, "the FCU's COMMAND_ACK")
        assert ack.result == mav.MAV_RESULT_UNSUPPORTED
    finally:
        gcs.close()
