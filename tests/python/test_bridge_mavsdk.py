"""mavlink_bridge against MAVSDK acting as the autopilot (PyPI `mavsdk` 4.1: the native C++ library
through ctypes; since 4.0 there is no mavsdk_server and no gRPC port). MAVSDK runs in this process
with component type AUTOPILOT (system 1, component 1) on `udpin://127.0.0.1:<port>`, its server
plugins answering: ActionServer (arm/disarm, takeoff — it sends the COMMAND_ACKs),
TelemetryServer (LOCAL_POSITION_NED) and MavlinkDirectServer (decodes every incoming
SET_POSITION_TARGET_LOCAL_NED into JSON). A two-way UDP relay between the bridge and MAVSDK
decodes what passes (pymavlink), so the bridge's service replies are compared with the acks
MAVSDK really sent. DDS side: Cyclone DDS with ROS 2 names, as an rclpy MAVROS user would.
Everything on 127.0.0.1."""
from __future__ import annotations

import asyncio
import json
import math
import time

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk, log_subscribe, log_unsubscribe
from mavsdk.asyncio.plugins.action_server import ActionServerAsync
from mavsdk.asyncio.plugins.mavlink_direct_server import MavlinkDirectServerAsync
from mavsdk.asyncio.plugins.telemetry_server import TelemetryServerAsync
from mavsdk.plugins.action_server import ActionServerResult
from mavsdk.plugins.telemetry_server import PositionNed, PositionVelocityNed, VelocityNed
from pymavlink.dialects.v20 import ardupilotmega as mav2

from bridge_util import VEL_ONLY_MASK, Relay, free_udp_port, start_bridge, state_reader, stop_bridge, wait_state
from plumetrack_ros.dds import SENSOR, RosParticipant, wait_matched
from plumetrack_ros.msgdefs import from_json
from plumetrack_ros.params import ServiceClient

CMD_TIMEOUT_S = 10.0  # every call below is answered by MAVSDK at once; the bridge waits 5 s at most


@pytest.fixture
def mavsdk_log():
    lines: list[str] = []

    def keep(level, message, file, line):
        lines.append(f"[{level.name}] {message}")
        return True  # not on stdout

    log_subscribe(keep)
    yield lines
    log_unsubscribe()


@pytest.fixture
def rig(isolated_net, tmp_path, mavsdk_log):
    """MAVSDK autopilot <-> relay <-> bridge. Yields a dict of the pieces."""
    mport = free_udp_port()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    sdk.add_any_connection(f"udpin://127.0.0.1:{mport}")
    server = sdk.server_component()
    assert server is not None
    relay = Relay(mport)  # its sockets are bound before the bridge's port is chosen
    bport = free_udp_port()
    relay.bridge_addr = ("127.0.0.1", bport)
    proc, _ = start_bridge(tmp_path, relay.port, bind_port=bport)
    part = RosParticipant()
    state, ok = state_reader(part)
    assert ok, f"/mavros/state never matched\n{proc.text()}"
    try:
        yield {"sdk": sdk, "server": server, "relay": relay, "proc": proc, "part": part, "state": state,
               "log": mavsdk_log}
    finally:
        stop_bridge(proc)
        relay.close()
        sdk.destroy()


def diag(rig) -> str:
    return f"\n--- bridge ---\n{rig['proc'].text()[-3000:]}\n--- MAVSDK ---\n" + "\n".join(rig["log"][-30:])


async def blocking(fn, *args, timeout_s: float):
    return await asyncio.wait_for(asyncio.to_thread(fn, *args), timeout_s)


async def collect(agen, into: list):
    """Consumes a MAVSDK async subscription into a list (run as a task)."""
    async for item in agen:
        into.append(item)


async def until(pred, timeout_s: float, what: str):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        await asyncio.sleep(0.02)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


async def connected(rig, timeout_s=15.0):
    s, seen = await blocking(wait_state, rig["state"], lambda s: s.connected, timeout_s, timeout_s=timeout_s + 5)
    assert s is not None, f"/mavros/state never connected; saw {seen}" + diag(rig)
    return s


def test_mavsdk_heartbeat_connects_and_telemetry_reaches_ros(rig):
    async def scenario():
        relay = rig["relay"]
        tel = TelemetryServerAsync(rig["server"])
        s = await connected(rig)
        hb = relay.find("down", "HEARTBEAT")[-1]
        assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
        # MAVSDK's autopilot HEARTBEAT: MAV_AUTOPILOT_GENERIC, no custom mode -> MAVROS's "MODE(0x%2X)"
        assert hb.autopilot == mav2.MAV_AUTOPILOT_GENERIC
        assert not s.armed and s.system_status == hb.system_status
        assert s.mode == f"MODE(0x{hb.base_mode:2X})", (s.mode, hb.base_mode)
        # the bridge's own 1 Hz heartbeat, as MAVROS's: 1/191, ONBOARD_CONTROLLER
        up = relay.find("up", "HEARTBEAT")
        assert up and all((m.get_srcSystem(), m.get_srcComponent(), m.type) == (1, 191, mav2.MAV_TYPE_ONBOARD_CONTROLLER)
                          for m in up), up
        assert any("component ID: 191" in line for line in rig["log"]), "MAVSDK never saw the companion" + diag(rig)

        # TelemetryServer: LOCAL_POSITION_NED (N 1, E 2, D -3; v N 0.1, E 0.2, D 0.3) -> ENU pose / velocity
        pose = rig["part"].subscriber("/mavros/local_position/pose", "geometry_msgs/msg/PoseStamped", SENSOR)
        vel = rig["part"].subscriber("/mavros/local_position/velocity_local", "geometry_msgs/msg/TwistStamped", SENSOR)
        assert await blocking(wait_matched, pose, 10, timeout_s=12) and await blocking(wait_matched, vel, 10, timeout_s=12)
        pv = PositionVelocityNed(PositionNed(1.0, 2.0, -3.0), VelocityNed(0.1, 0.2, 0.3))
        poses, vels = [], []
        end = time.monotonic() + 10
        while time.monotonic() < end and not (poses and vels):
            await tel.publish_position_velocity_ned(pv)
            await asyncio.sleep(0.1)
            poses += pose.take(N=16)
            vels += vel.take(N=16)
        assert relay.find("down", "LOCAL_POSITION_NED"), "MAVSDK sent no LOCAL_POSITION_NED" + diag(rig)
        assert poses and vels, "no /mavros/local_position/pose or velocity_local" + diag(rig)
        p = poses[-1].pose.position
        assert (p.x, p.y, p.z) == pytest.approx((2.0, 1.0, 3.0), abs=1e-5)
        assert poses[-1].header.frame_id == "map"
        v = vels[-1].twist.linear
        assert (v.x, v.y, v.z) == pytest.approx((0.2, 0.1, -0.3), abs=1e-5)

    asyncio.run(asyncio.wait_for(scenario(), 60))


def test_arming_and_takeoff_reach_mavsdk_action_server_and_its_acks_come_back(rig):
    async def scenario():
        relay, part, state = rig["relay"], rig["part"], rig["state"]
        action = ActionServerAsync(rig["server"])
        arms, takeoffs = [], []
        tasks = [asyncio.create_task(collect(action.subscribe_arm_disarm(), arms)),
                 asyncio.create_task(collect(action.subscribe_takeoff(), takeoffs))]
        arming = ServiceClient(part, "/mavros/cmd/arming", "mavros_msgs/srv/CommandBool")
        takeoff = ServiceClient(part, "/mavros/cmd/takeoff", "mavros_msgs/srv/CommandTOL")
        set_mode = ServiceClient(part, "/mavros/set_mode", "mavros_msgs/srv/SetMode")
        for c in (arming, takeoff, set_mode):
            # ServiceClient resends an unanswered request (same id) every second; the bridge answers a
            # resend from its cache and never sends the command twice (checked: one COMMAND_LONG per call)
            assert await blocking(wait_matched, c.writer, 10, timeout_s=12) and await blocking(wait_matched, c.reader, 10, timeout_s=12)
        await asyncio.sleep(1.0)  # the bridge's reply writers match our readers too
        await connected(rig)

        async def call(client, req, command):
            since = time.monotonic()
            try:
                r = await blocking(client.call, req, CMD_TIMEOUT_S, timeout_s=CMD_TIMEOUT_S + 5)
            except TimeoutError as e:
                sent = relay.find("up", "COMMAND_LONG", lambda m: m.command == command, since)
                acks = relay.find("down", "COMMAND_ACK", lambda m: m.command == command, since)
                raise AssertionError(f"{e}; COMMAND_LONG sent {sent}, acks {acks}" + diag(rig)) from e
            sent = relay.find("up", "COMMAND_LONG", lambda m: m.command == command, since)
            acks = relay.find("down", "COMMAND_ACK", lambda m: m.command == command, since)
            return r, sent, acks

        # 1. not armable: MAVSDK refuses (TEMPORARILY_REJECTED); the bridge says so
        await action.set_armable(False, False)
        r, sent, acks = await call(arming, {"value": True}, mav2.MAV_CMD_COMPONENT_ARM_DISARM)
        assert len(sent) == 1 and sent[0].param1 == 1.0 and (sent[0].target_system, sent[0].target_component) == (1, 1), sent
        assert acks, "MAVSDK sent no COMMAND_ACK" + diag(rig)
        assert r == {"success": False, "result": acks[0].result}, (r, acks[0])
        assert acks[0].result != mav2.MAV_RESULT_ACCEPTED
        await until(lambda: arms, 3, "ActionServer arm callback")
        assert arms[-1][0] == ActionServerResult.COMMAND_DENIED and arms[-1][1].arm

        # 2. armable: accepted, and MAVSDK's heartbeat then says armed -> /mavros/state armed
        await action.set_armable(True, True)
        arms.clear()
        r, sent, acks = await call(arming, {"value": True}, mav2.MAV_CMD_COMPONENT_ARM_DISARM)
        assert acks and acks[0].result == mav2.MAV_RESULT_ACCEPTED, acks
        assert r == {"success": True, "result": 0}, r
        await until(lambda: arms, 3, "ActionServer arm callback")
        assert arms[-1][0] == ActionServerResult.SUCCESS and arms[-1][1].arm and not arms[-1][1].force
        s, seen = await blocking(wait_state, state, lambda s: s.armed, 5, timeout_s=8)
        assert s is not None and s.connected, f"/mavros/state never armed: {seen}" + diag(rig)
        assert s.mode == "MODE(0x80)", s.mode  # base_mode SAFETY_ARMED only

        # 3. takeoff not allowed: MAVSDK answers with its refusal; the bridge passes it on
        await action.set_allow_takeoff(False)
        tol = {"min_pitch": 0.0, "yaw": 0.0, "latitude": 0.0, "longitude": 0.0, "altitude": 5.0}
        r, sent, acks = await call(takeoff, tol, mav2.MAV_CMD_NAV_TAKEOFF)
        assert len(sent) == 1 and sent[0].param7 == 5.0, sent
        assert acks and acks[0].result != mav2.MAV_RESULT_ACCEPTED, acks
        assert r == {"success": False, "result": acks[0].result}, (r, acks[0])
        await until(lambda: takeoffs, 3, "ActionServer takeoff callback")
        assert takeoffs[-1] == (ActionServerResult.COMMAND_DENIED, False), takeoffs

        # 4. takeoff allowed: accepted, p7 = altitude
        await action.set_allow_takeoff(True)
        takeoffs.clear()
        r, sent, acks = await call(takeoff, tol, mav2.MAV_CMD_NAV_TAKEOFF)
        assert len(sent) == 1 and sent[0].param7 == 5.0
        assert acks and acks[0].result == mav2.MAV_RESULT_ACCEPTED, acks
        assert r == {"success": True, "result": 0}, r
        await until(lambda: takeoffs, 3, "ActionServer takeoff callback")
        assert takeoffs[-1] == (ActionServerResult.SUCCESS, True), takeoffs

        # 5. set_mode by name: MAVSDK's autopilot is MAV_AUTOPILOT_GENERIC, which has no mode table
        #    (MAVROS: "Unsupported FCU"): refused, and no DO_SET_MODE goes out
        since = time.monotonic()
        r = await blocking(set_mode.call, {"base_mode": 0, "custom_mode": "GUIDED"}, CMD_TIMEOUT_S, timeout_s=CMD_TIMEOUT_S + 5)
        assert r == {"mode_sent": False}, r
        assert not relay.find("up", "COMMAND_LONG", lambda m: m.command == mav2.MAV_CMD_DO_SET_MODE, since)

        # 6. disarm
        await action.set_disarmable(True, True)
        arms.clear()
        r, sent, acks = await call(arming, {"value": False}, mav2.MAV_CMD_COMPONENT_ARM_DISARM)
        assert sent and sent[0].param1 == 0.0
        assert r == {"success": True, "result": 0} and acks and acks[0].result == 0, (r, acks)
        await until(lambda: arms and not arms[-1][1].arm, 3, "ActionServer disarm callback")
        s, seen = await blocking(wait_state, state, lambda s: not s.armed, 5, timeout_s=8)
        assert s is not None, f"/mavros/state still armed: {seen[-3:]}" + diag(rig)
        for t in tasks:
            t.cancel()

    asyncio.run(asyncio.wait_for(scenario(), 120))


def twist(vx, vy, vz, wz) -> object:
    now = time.time()
    return from_json("geometry_msgs/msg/TwistStamped", {
        "header": {"stamp": {"sec": int(now), "nanosec": int((now % 1) * 1e9)}, "frame_id": "map"},
        "twist": {"linear": {"x": vx, "y": vy, "z": vz}, "angular": {"x": 0.0, "y": 0.0, "z": wz}}})


def test_mavsdk_decodes_the_bridges_velocity_setpoints(rig):
    async def scenario():
        direct = MavlinkDirectServerAsync(rig["server"])
        got: list = []
        task = asyncio.create_task(collect(direct.subscribe_message("SET_POSITION_TARGET_LOCAL_NED"), got))
        w = rig["part"].publisher("/mavros/setpoint_velocity/cmd_vel", "geometry_msgs/msg/TwistStamped", SENSOR)
        assert await blocking(wait_matched, w, 10, timeout_s=12), "the bridge has no cmd_vel reader" + diag(rig)
        await connected(rig)

        async def stream(enu, seconds=1.5):
            """Publishes at 20 Hz; returns the SET_POSITION_TARGET_LOCAL_NED fields MAVSDK decoded
            during the last half second, and the count over the whole run."""
            got.clear()
            t0 = time.monotonic()
            while time.monotonic() - t0 < seconds:
                w.write(twist(*enu))
                await asyncio.sleep(0.05)
            n = len(got)
            tail = [json.loads(m.fields_json) | {"_sys": m.system_id, "_comp": m.component_id} for m in got[-10:]]
            assert tail, f"MAVSDK decoded no SET_POSITION_TARGET_LOCAL_NED for {enu}" + diag(rig)
            return tail, n / seconds

        # ENU (east 0.5, north 1.0, up 0.3), yaw rate 0.2 rad/s CCW -> NED (1.0, 0.5, -0.3), yaw_rate -0.2
        tail, rate = await stream((0.5, 1.0, 0.3, 0.2))
        f = tail[-1]
        assert f["type_mask"] == VEL_ONLY_MASK == 1479 and f["coordinate_frame"] == mav2.MAV_FRAME_LOCAL_NED
        assert (f["_sys"], f["_comp"], f["target_system"], f["target_component"]) == (1, 191, 1, 1), f
        assert (f["vx"], f["vy"], f["vz"], f["yaw_rate"]) == pytest.approx((1.0, 0.5, -0.3, -0.2), abs=1e-6), f
        assert rate >= 10, f"only {rate:.1f} setpoints/s reached MAVSDK (stream_rate_hz 20)"
        print(f"\nsetpoints decoded by MAVSDK while publishing at 20 Hz: {rate:.1f}/s")

        # beyond the safety limits: horizontal norm 5 -> 2.5 (direction kept), vertical 5 -> 4, yaw rate 1 -> 0.3
        tail, _ = await stream((3.0, 4.0, 5.0, 1.0))
        f = tail[-1]
        assert math.hypot(f["vx"], f["vy"]) == pytest.approx(2.5, abs=1e-4), f
        assert f["vx"] / f["vy"] == pytest.approx(4.0 / 3.0, rel=1e-4), f
        assert (f["vz"], f["yaw_rate"]) == pytest.approx((-4.0, -0.3), abs=1e-5), f

        # NaN, and absurd values (> 50 m/s, > 20 rad/s): dropped, a zero-velocity setpoint is sent instead
        for bad in ((float("nan"), 0.0, 0.0, 0.0), (0.0, 60.0, 0.0, 0.0), (0.5, 0.0, 0.0, 25.0)):
            await stream((0.5, 1.0, 0.3, 0.2), seconds=0.5)  # something non-zero first
            tail, _ = await stream(bad, seconds=1.0)
            f = tail[-1]
            assert (f["vx"], f["vy"], f["vz"], f["yaw_rate"]) == (0.0, 0.0, 0.0, 0.0), (bad, f)
            assert f["type_mask"] == VEL_ONLY_MASK
        task.cancel()

    asyncio.run(asyncio.wait_for(scenario(), 60))


def test_setpoint_stream_rate_as_documented(rig):
    """docs/nodes.md: "Each accepted setpoint is sent on arrival and the last one re-sent at
    safety.stream_rate_hz (20) while no newer one comes": slower input is filled up to 20/s, and
    input at 20 Hz goes out about once each (not twice)."""
    async def scenario():
        direct = MavlinkDirectServerAsync(rig["server"])
        got: list = []
        task = asyncio.create_task(collect(direct.subscribe_message("SET_POSITION_TARGET_LOCAL_NED"), got))
        w = rig["part"].publisher("/mavros/setpoint_velocity/cmd_vel", "geometry_msgs/msg/TwistStamped", SENSOR)
        assert await blocking(wait_matched, w, 10, timeout_s=12), "the bridge has no cmd_vel reader" + diag(rig)
        await connected(rig)
        rates = {}
        i = 0
        for hz in (5.0, 20.0):
            t_next = time.monotonic()
            settle = t_next + 1.0  # settle 1 s, then count for 4 s
            counting_since = None
            while True:
                now = time.monotonic()
                if counting_since is None and now >= settle:
                    got.clear()
                    counting_since = now
                if counting_since is not None and now - counting_since >= 4.0:
                    break
                i += 1
                w.write(twist(0.01 * (i % 200), 0.0, 0.0, 0.0))
                t_next += 1.0 / hz
                await asyncio.sleep(max(0.0, t_next - time.monotonic()))
            rates[hz] = len(got) / (time.monotonic() - counting_since)
        task.cancel()
        print(f"\nSET_POSITION_TARGET_LOCAL_NED/s at MAVSDK: cmd_vel 5 Hz -> {rates[5.0]:.1f}, 20 Hz -> {rates[20.0]:.1f}")
        problems = []
        if not 17.0 <= rates[5.0] <= 23.0:
            problems.append(f"5 Hz input: {rates[5.0]:.1f}/s out, expected about 20/s (stream_rate_hz 20)")
        if rates[20.0] > 26.0:
            problems.append(f"20 Hz input: {rates[20.0]:.1f}/s out, expected about 20/s (sent on arrival, re-sent only "
                            f"while no newer one comes)")
        assert not problems, "; ".join(problems)

    asyncio.run(asyncio.wait_for(scenario(), 60))
