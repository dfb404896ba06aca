"""mavlink_bridge in front of plume_sim (hovering in GUIDED, camera off): the gimbal command goes
out as DO_MOUNT_CONTROL (or GIMBAL_MANAGER_SET_PITCHYAW) and comes back on
mount_control/orientation; the rest of the telemetry topics carry what the simulator flies;
/diagnostics reports the heartbeat, the link and the setpoint guard (a NaN setpoint counted as
rejected). 127.0.0.1 only."""
import math
import time

import pytest

from bridge_util import free_udp_port, start_bridge, stop_bridge
from conftest import ROOT, Proc, binary
from plumetrack_ros.dds import RELIABLE, SENSOR, RosParticipant, wait_matched
from plumetrack_ros.msgdefs import from_json, to_json


HEADER = {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}


def take_until(reader, type_name, cond, timeout_s):
    end = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < end:
        for s in reader.take(N=64):
            last = to_json(type_name, s)
            if cond(last):
                return last
        time.sleep(0.02)
    raise AssertionError(f"timed out; last {type_name}: {last}")


@pytest.fixture
def sim_and_bridge(isolated_net, tmp_path, request):
    port = free_udp_port()
    sim = Proc([binary("plume_sim"), "--ros-args", "--params-file", str(ROOT / "params" / "sim.yaml"),
                "-p", f"mavlink.bind:=127.0.0.1:{port}", "-p", "render.enabled:=false"], tmp_path=tmp_path, name="plume_sim")
    assert sim.wait_for(f"on 127.0.0.1:{port}", 20), sim.text()  # MAVLink bound
    bridge, _ = start_bridge(tmp_path, port, *getattr(request, "param", ()))
    part = RosParticipant()
    yield part, bridge
    stop_bridge(bridge)
    assert sim.stop() in (0, -2), sim.text()


def pitch_of(q):
    """Pitch (rad) of a ZYX quaternion with no roll or yaw."""
    return math.asin(max(-1.0, min(1.0, 2 * (q["w"] * q["y"] - q["z"] * q["x"]))))


@pytest.mark.parametrize("sim_and_bridge", [(), ("mount.gimbal_manager:=true",)], ids=["do_mount_control", "gimbal_manager"], indirect=True)
def test_gimbal_command_and_orientation(sim_and_bridge):
    part, _ = sim_and_bridge
    orient = part.subscriber("/mavros/mount_control/orientation", "geometry_msgs/msg/QuaternionStamped", SENSOR)
    cmd = part.publisher("/mavros/mount_control/command", "mavros_msgs/msg/MountControl", RELIABLE)
    assert wait_matched(cmd, 15) and wait_matched(orient, 15)
    first = take_until(orient, "geometry_msgs/msg/QuaternionStamped", lambda m: True, 10)
    assert first["header"]["frame_id"] == "base_link"
    for pitch_deg in (-90.0, -30.0):
        cmd.write(from_json("mavros_msgs/msg/MountControl", {"header": HEADER, "mode": 2, "pitch": pitch_deg, "roll": 0.0, "yaw": 0.0,
                                                             "altitude": 0.0, "latitude": 0.0, "longitude": 0.0}))
        got = take_until(orient, "geometry_msgs/msg/QuaternionStamped",
                         lambda m: abs(math.degrees(pitch_of(m["quaternion"])) - pitch_deg) < 1.0, 10)
        assert abs(got["quaternion"]["x"]) < 1e-6 and abs(got["quaternion"]["z"]) < 1e-6


def test_telemetry_and_diagnostics(sim_and_bridge):
    part, bridge = sim_and_bridge
    imu = part.subscriber("/mavros/imu/data", "sensor_msgs/msg/Imu", SENSOR)
    glob = part.subscriber("/mavros/global_position/global", "sensor_msgs/msg/NavSatFix", SENSOR)
    rel = part.subscriber("/mavros/global_position/rel_alt", "std_msgs/msg/Float64", SENSOR)
    hdg = part.subscriber("/mavros/global_position/compass_hdg", "std_msgs/msg/Float64", SENSOR)
    ext = part.subscriber("/mavros/extended_state", "mavros_msgs/msg/ExtendedState", RELIABLE)
    batt = part.subscriber("/mavros/battery", "sensor_msgs/msg/BatteryState", SENSOR)
    diag = part.subscriber("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", RELIABLE)
    cmd = part.publisher("/mavros/setpoint_velocity/cmd_vel", "geometry_msgs/msg/TwistStamped", SENSOR)
    for e in (imu, glob, rel, hdg, ext, batt, diag, cmd):
        assert wait_matched(e, 15)
    # the sim starts 4 m up (start.position_m z), facing upwind: yaw -pi/2 ENU = heading 180 deg
    m = take_until(imu, "sensor_msgs/msg/Imu", lambda m: True, 10)
    assert m["header"]["frame_id"] == "base_link"
    q = m["orientation"]
    yaw = math.atan2(2 * (q["w"] * q["z"] + q["x"] * q["y"]), 1 - 2 * (q["y"] ** 2 + q["z"] ** 2))
    assert abs(abs(yaw + math.pi / 2)) < 0.05, yaw
    g = take_until(glob, "sensor_msgs/msg/NavSatFix", lambda m: True, 10)
    assert abs(g["latitude"] - 44.7275) < 0.01 and abs(g["longitude"] + 93.0975) < 0.01
    assert abs(take_until(rel, "std_msgs/msg/Float64", lambda m: True, 10)["data"] - 4.0) < 0.5
    assert abs(take_until(hdg, "std_msgs/msg/Float64", lambda m: True, 10)["data"] - 180.0) < 2.0
    assert take_until(ext, "mavros_msgs/msg/ExtendedState", lambda m: True, 10)["landed_state"] == 2  # IN_AIR
    b = take_until(batt, "sensor_msgs/msg/BatteryState", lambda m: True, 10)
    assert b["voltage"] > 0
    nan = from_json("geometry_msgs/msg/TwistStamped", {"header": {**HEADER, "frame_id": "map"}, "twist": {
        "linear": {"x": float("nan"), "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}})
    cmd.write(nan)

    def bridge_status(arr, suffix):
        return next((s for s in arr["status"] if s["name"].endswith(suffix) and "mavlink_bridge" in s["name"]), None)

    def ready(arr):
        s, h = bridge_status(arr, "setpoints"), bridge_status(arr, "heartbeat")
        return (s is not None and {v["key"]: v["value"] for v in s["values"]}.get("rejected non-finite") == "1"
                and int({v["key"]: v["value"] for v in h["values"]}["heartbeats"]) >= 3)

    arr = take_until(diag, "diagnostic_msgs/msg/DiagnosticArray", ready, 15)
    hb = bridge_status(arr, "heartbeat")
    assert hb["level"] == b"\x00" or hb["level"] in (0, "\x00"), hb
    values = {v["key"]: v["value"] for v in hb["values"]}
    assert 0.5 < float(values["heartbeat rate (Hz)"]) < 2.0, values
    assert values["mode"] == "GUIDED"
    link = {v["key"]: v["value"] for v in bridge_status(arr, "fcu link")["values"]}
    assert int(link["frames received"]) > 10 and link["bad bytes"] == "0"
    sp = bridge_status(arr, "setpoints")
    assert sp["level"] in (b"\x01", 1, "\x01"), sp  # WARN: a setpoint was rejected
    assert "zero velocity sent instead" in bridge.text()
