"""The plume_sim node as a process: camera and ground-truth topics over DDS to a Cyclone DDS
subscriber, /clock in sim-time mode, its MAVLink endpoint flown by pymavlink, the run report at
the end of a run, the camera rate tuned live from a Cyclone peer, SIGINT seen while the
simulation is slower than real time, and bad parameters failing with one line."""
import json
import math
import os
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil

from conftest import ROOT, Proc, binary
from plumetrack_ros.dds import RELIABLE, SENSOR, RosParticipant, wait_matched
from plumetrack_ros.params import ParamClient
from plumetrack_ros.testing import free_udp_port

PARAMS = ["--params-file", str(ROOT / "params" / "sim.yaml")]


def take(reader, n: int, timeout_s: float):
    got = []
    end = time.monotonic() + timeout_s
    while len(got) < n and time.monotonic() < end:
        got.extend(reader.take(N=n - len(got)))
        time.sleep(0.02)
    return got


@pytest.fixture
def sim(isolated_net, tmp_path):
    port = free_udp_port()
    p = Proc([binary("plume_sim"), "--ros-args", *PARAMS, "--params-file", str(ROOT / "params" / "scenarios" / "UL.yaml"),
              "-p", f"mavlink.bind:=127.0.0.1:{port}", "-p", "clock.publish:=true", "-p", f"run.report_dir:={tmp_path / 'run'}"],
             tmp_path=tmp_path, name="plume_sim")
    # "started" comes before the MAVLink socket is bound; this line comes after it (a datagram sent
    # before the bind is lost, and the sim only talks to peers it has heard from)
    assert p.wait_for(f"on 127.0.0.1:{port}", 20), p.text()
    yield p, port, tmp_path
    assert p.stop() in (0, -2), p.text()
    assert "panicked" not in p.text()
    # stopped by SIGINT, it still writes the run report
    assert json.loads((tmp_path / "run" / "report.json").read_text())["scenario"] == "UL", p.text()


def test_camera_clock_and_ground_truth_over_dds(sim):
    proc, _, _ = sim
    dp = RosParticipant()
    image = dp.subscriber("/camera/image_raw", "sensor_msgs/msg/Image", SENSOR)
    info = dp.subscriber("/camera/camera_info", "sensor_msgs/msg/CameraInfo", SENSOR)
    clock = dp.subscriber("/clock", "rosgraph_msgs/msg/Clock", SENSOR)
    truth = dp.subscriber("/sim/ground_truth", "plume_msgs/msg/SimGroundTruth", RELIABLE)
    assert wait_matched(image, 10) and wait_matched(truth, 10), proc.text()
    frames = take(image, 3, 15)
    assert len(frames) == 3, proc.text()
    f = frames[-1]
    assert (f.width, f.height, f.encoding, f.step, len(f.data)) == (640, 480, "rgb8", 1920, 640 * 480 * 3)
    assert f.header.frame_id == "camera_optical_frame"
    infos = take(info, 1, 5)
    assert infos and infos[0].k[0] == 417.0 and infos[0].k[2] == 320.0 and infos[0].distortion_model == "plumb_bob"
    ticks = take(clock, 20, 5)
    assert len(ticks) >= 10
    t = [c.clock.sec + c.clock.nanosec * 1e-9 for c in ticks]
    assert all(b > a for a, b in zip(t, t[1:])), t
    # frames are stamped with simulated time, 30 Hz apart
    stamps = [x.header.stamp.sec + x.header.stamp.nanosec * 1e-9 for x in frames]
    assert all(0.02 < b - a < 0.2 for a, b in zip(stamps, stamps[1:])), stamps
    gt = take(truth, 2, 5)
    assert gt, proc.text()
    g = gt[-1]
    assert g.scenario == "UL" and g.flight_mode == "GUIDED" and g.armed
    assert abs(g.position.y - 40.0) < 1.0 and abs(g.position.z - 4.0) < 0.5
    assert g.puff_count == 500 and abs(g.wind.y - 4.5) < 1.0
    # flow ground truth: the wind's heading, and a direction in the image
    assert abs(g.flow_direction_enu_rad - math.atan2(g.wind.y, g.wind.x)) < 1e-6
    assert -math.pi <= g.flow_direction_image_rad <= math.pi


def test_pymavlink_flies_the_simulated_vehicle(sim):
    proc, port, _ = sim
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=191)
    m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
    assert hb is not None, proc.text()
    assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.custom_mode == 4
    start = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=5)
    # 1 m/s east (ENU x = NED y) for 3 s
    end = time.monotonic() + 3.0
    while time.monotonic() < end:
        m.mav.set_position_target_local_ned_send(0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, 0x5C7, 0, 0, 0, 0.0, 1.0, 0.0, 0, 0, 0, 0, 0)
        time.sleep(0.05)
    now = None
    drain_end = time.monotonic() + 0.5  # the newest position: read what has queued up
    while time.monotonic() < drain_end:
        msg = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.2)
        now = msg or now
    assert now is not None
    assert now.y - start.y > 1.5, (start, now)
    assert abs(now.x - start.x) < 0.5


def test_run_ends_and_writes_the_report(isolated_net, tmp_path):
    port = free_udp_port()
    out = tmp_path / "run"
    r = subprocess.run([binary("plume_sim"), "--ros-args", *PARAMS, "-p", f"mavlink.bind:=127.0.0.1:{port}", "-p", "clock.publish:=true",
                        "-p", "real_time_factor:=0.0", "-p", "run.duration_s:=6.0", "-p", f"run.report_dir:={out}",
                        "-p", "run.controller:=none", "-p", "render.enabled:=false"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "run finished at t = 6.0 s: duration reached" in r.stdout + r.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["scenario"] == "S" and report["controller"] == "none"
    assert report["samples"] >= 25
    # hovering on the plume's axis 40 m downwind: mostly inside
    assert report["metrics"]["t_r_pct"] > 50
    lines = (out / "timeseries.csv").read_text().splitlines()
    assert lines[0].startswith("t_s,x_m,y_m,z_m") and len(lines) == report["samples"] + 1
    assert (out / "observer.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    view = json.loads((out / "observer.json").read_text())
    assert view["method"] == "column" and abs(view["optical_depth"] - 1.0) < 1e-9 and view["contour_m"] and view["mean_line_m"]
    comparison = report["observer_comparison"]
    assert [c["method"] for c in comparison] == ["column", "column", "column", "photo"]
    assert [c["optical_depth"] for c in comparison[:3]] == pytest.approx([0.4, 1.0, 2.0])
    assert comparison[3]["samples"] >= 5 and 60 < comparison[3]["otsu_threshold_grey_mean"] < 200, comparison[3]
    assert (out / "photo.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and view["photo"]["contour_m"]
    # the figure: scripts/plot_eval.py draws the trajectory over that view, with axes and a legend
    p = subprocess.run([sys.executable, str(ROOT / "scripts" / "plot_eval.py"), "run", str(out)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert (out / "topdown.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_camera_rate_is_tuned_live_and_the_world_is_read_only(isolated_net, tmp_path):
    port = free_udp_port()
    p = Proc([binary("plume_sim"), "--ros-args", *PARAMS, "-p", f"mavlink.bind:=127.0.0.1:{port}", "-p", "camera.width:=160",
              "-p", "camera.height:=120", "-p", "camera.fx_px:=104.25", "-p", "camera.fy_px:=104.25"],
             env={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, tmp_path=tmp_path, name="plume_sim")
    try:
        assert p.wait_for(f"on 127.0.0.1:{port}", 20), p.text()
        dp = RosParticipant()
        info = dp.subscriber("/camera/camera_info", "sensor_msgs/msg/CameraInfo", SENSOR)
        assert wait_matched(info, 10), p.text()
        params = ParamClient("/plume_sim", dp)
        assert params.set({"camera.rate_hz": 5.0}) == [(True, "")]
        assert p.wait_for("camera.rate_hz now 5", 5), p.text()
        time.sleep(0.5)
        info.take(N=256)
        start = time.monotonic()
        n = 0
        while time.monotonic() - start < 3.0:
            n += len(info.take(N=64))
            time.sleep(0.02)
        assert 12 <= n <= 18, f"{n} camera_info in 3 s at 5 Hz\n{p.text()[-2000:]}"
        ok, why = params.set({"physics_rate_hz": 50.0})[0]
        assert not ok and "read-only" in why, why
    finally:
        assert p.stop() in (0, -2), p.text()


def test_a_simulation_slower_than_real_time_still_stops_on_sigint(isolated_net, tmp_path):
    """1000 physics steps per simulated second at 100 times real time: no machine keeps up, so
    the step timer is always behind; the loop must still see SIGINT (it once stepped on forever)."""
    port = free_udp_port()
    p = Proc([binary("plume_sim"), "--ros-args", *PARAMS, "-p", f"mavlink.bind:=127.0.0.1:{port}", "-p", "physics_rate_hz:=1000.0",
              "-p", "real_time_factor:=100.0"], tmp_path=tmp_path, name="plume_sim")
    assert p.wait_for(f"on 127.0.0.1:{port}", 20), p.text()
    assert p.wait_for("behind real time", 20), "not overloaded: the test proves nothing\n" + p.text()
    p.p.send_signal(2)
    p.p.wait(timeout=5)
    assert p.p.returncode in (0, -2) and "stopping at" in p.text(), p.text()[-2000:]


def test_bad_parameters_fail_with_one_line(isolated_net):
    r = subprocess.run([binary("plume_sim"), "--ros-args", *PARAMS, "-p", "mavlink.bind:=0.0.0.0:14555"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].endswith(
        "-p: parameter 'mavlink.bind': the simulator only talks on loopback (127.0.0.1), got 0.0.0.0:14555"), r.stderr
    bad = ROOT / "params" / "scenarios" / "S.yaml"
    r = subprocess.run([binary("plume_sim"), "--ros-args", "--params-file", str(bad), "-p", "wind.sine_x:=[1.0]"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "wind.sine_x must be triples" in r.stderr, r.stderr
    r = subprocess.run([binary("plume_sim"), "--ros-args", *PARAMS, "-p", "use_sim_time:=true"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "it is the clock source: set clock.publish:=true" in r.stderr, r.stderr
