"""plume_controller end to end in the private network namespace: smoke/segment in over DDS (from
Cyclone DDS, as an rclpy peer would send it), controller/cmd_vel and controller/action out on
each segment (repeated at 20 Hz when none comes) with the PID law of params/plume_controller.yaml; smoke lost → slow forward; perception
silent → hover; malformed segments and masks ignored and counted in /diagnostics (the node
lives on); controller/select answers, refusing drl; a bad parameter is one line at start."""
import subprocess
import time

import pytest

from conftest import ROOT, Proc, binary
from plumetrack_ros.dds import RELIABLE, SENSOR, RosParticipant, qos, wait_matched
from plumetrack_ros.msgdefs import from_json, to_json
from plumetrack_ros.params import ParamClient, ServiceClient

RELIABLE_LAST = qos(depth=1)
CYCLONE = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}


def stamp(t: float) -> dict:
    return {"sec": int(t), "nanosec": int((t % 1) * 1e9)}


def segment(cx: float, cy: float, valid: bool = True, **over):
    m = {"header": {"stamp": stamp(time.time()), "frame_id": "camera_optical_frame"}, "valid": valid,
         "area_px": 5000 if valid else 0, "area_fraction": 5000 / 307200 if valid else 0.0,
         "centroid_x": cx, "centroid_y": cy, "eh": cx - 0.5, "ev": 0.5 - cy, "confidence": 0.8,
         "image_width": 640, "image_height": 480}
    m.update(over)
    return from_json("plume_msgs/msg/SmokeSegment", m)


def mask(encoding: str = "mono8", side: int = 320):
    return from_json("sensor_msgs/msg/Image", {
        "header": {"stamp": stamp(time.time()), "frame_id": "camera_optical_frame"}, "height": side, "width": side,
        "encoding": encoding, "is_bigendian": 0, "step": side, "data": bytes(side * side)})


def newest(reader, type_name: str, window_s: float):
    """Every message `reader` gets within `window_s`, as JSON."""
    out = []
    end = time.monotonic() + window_s
    while time.monotonic() < end:
        out += [to_json(type_name, s) for s in reader.take(N=64)]
        time.sleep(0.01)
    return out


@pytest.fixture
def graph(isolated_net, tmp_path):
    node = Proc([binary("plume_controller"), "--ros-args", "--params-file", str(ROOT / "params" / "plume_controller.yaml")],
                env=CYCLONE, tmp_path=tmp_path, name="controller")
    try:
        assert node.wait_for("commands at 20 Hz", 20), node.text()
        part = RosParticipant()
        ends = {
            "seg": part.publisher("/smoke/segment", "plume_msgs/msg/SmokeSegment", SENSOR),
            "mask": part.publisher("/smoke/mask", "sensor_msgs/msg/Image", SENSOR),
            "cmd": part.subscriber("/controller/cmd_vel", "geometry_msgs/msg/TwistStamped", RELIABLE_LAST),
            "action": part.subscriber("/controller/action", "plume_msgs/msg/ControllerAction", RELIABLE),
            "diag": part.subscriber("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", RELIABLE),
        }
        for e in ends.values():
            assert wait_matched(e, 15), node.text()
        yield node, part, ends
    finally:
        rc = node.stop()
    assert rc in (0, -2), node.text()
    assert "panicked" not in node.text()


def feed(writer, make, seconds: float, reader=None, type_name: str = "geometry_msgs/msg/TwistStamped", hz: float = 30.0):
    """Writes `make()` at `hz` for `seconds`; returns what `reader` got meanwhile, as JSON."""
    got = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        writer.write(make())
        time.sleep(1.0 / hz)
        if reader is not None:
            got += [to_json(type_name, m) for m in reader.take(N=64)]
    return got


def inputs_status(arrays) -> dict:
    """The controller's "inputs" status, newest of the /diagnostics arrays given."""
    last = None
    for a in arrays:
        last = next((s for s in a["status"] if s["name"].endswith("inputs")), last)
    assert last is not None, "no /diagnostics from plume_controller"
    return {v["key"]: v["value"] for v in last["values"]}


def test_tracks_loses_and_hovers_over_dds(graph):
    node, _, e = graph
    # Smoke right of centre and high: right (negative left) −3·0.2, up 5·0.1, forward 1.
    cmds = feed(e["seg"], lambda: segment(0.7, 0.4), 1.5, e["cmd"])
    assert cmds, node.text()
    c = cmds[-1]
    assert c["header"]["frame_id"] == "base_link"
    lin = c["twist"]["linear"]
    assert abs(lin["x"] - 1.0) < 1e-6 and abs(lin["y"] + 0.6) < 1e-5 and abs(lin["z"] - 0.5) < 1e-5, c
    actions = newest(e["action"], "plume_msgs/msg/ControllerAction", 0.1)
    assert actions and actions[-1]["controller"] == "pid" and actions[-1]["action"] == 255, actions
    assert actions[-1]["smoke_visible"] is True
    # A command per segment: fed at 30 Hz, the actions' stamps about 33 ms apart (not the
    # 20 Hz timer's 50 ms, which only repeats when no segment comes).
    ts = [a["header"]["stamp"]["sec"] + a["header"]["stamp"]["nanosec"] * 1e-9 for a in actions]
    gaps = sorted(b - a for a, b in zip(ts, ts[1:]))
    assert len(gaps) >= 8 and 0.025 < gaps[len(gaps) // 2] < 0.045, gaps

    # Smoke lost: slow forward on the last lateral/vertical command.
    lost = feed(e["seg"], lambda: segment(0.0, 0.0, valid=False), 0.8, e["cmd"])
    lin = lost[-1]["twist"]["linear"]
    assert abs(lin["x"] - 0.5) < 1e-6 and abs(lin["y"] + 0.6) < 1e-5 and abs(lin["z"] - 0.5) < 1e-5, lost[-1]
    assert newest(e["action"], "plume_msgs/msg/ControllerAction", 0.2)[-1]["smoke_visible"] is False

    # Perception goes quiet: hover once the newest segment is older than 0.5 s.
    time.sleep(0.8)
    quiet = newest(e["cmd"], "geometry_msgs/msg/TwistStamped", 0.3)
    assert quiet and quiet[-1]["twist"]["linear"] == {"x": 0.0, "y": 0.0, "z": 0.0}, quiet[-1]
    assert node.wait_for("no input", 2), node.text()


def test_malformed_input_is_ignored_with_diagnostics(graph):
    node, _, e = graph
    feed(e["seg"], lambda: segment(0.5, 0.5), 0.5)
    e["seg"].write(segment(float("nan"), 0.5))
    e["seg"].write(segment(0.9, 0.5, eh=0.0))
    e["mask"].write(mask("rgb8"))
    e["mask"].write(mask(side=64))
    e["mask"].write(mask())
    e["diag"].take(N=64)
    kv = inputs_status(feed(e["seg"], lambda: segment(0.5, 0.5), 2.2, e["diag"], "diagnostic_msgs/msg/DiagnosticArray"))
    assert int(kv["malformed segments"]) == 2 and int(kv["malformed masks"]) == 2, kv
    assert int(kv["masks received"]) == 3 and kv["status"] == "tracking", kv
    assert "smoke/" in kv["last error"], kv
    cmd = feed(e["seg"], lambda: segment(0.5, 0.5), 0.3, e["cmd"])[-1]["twist"]["linear"]
    assert cmd == {"x": 1.0, "y": 0.0, "z": 0.0}, cmd
    assert "input ignored: smoke/segment: centroid_x NaN" in node.text(), node.text()


def test_gains_are_tuned_live_and_the_controller_choice_is_read_only(graph):
    node, part, e = graph
    params = ParamClient("/plume_controller", part)
    assert params.set({"pid.kh": 6.0}) == [(True, "")]
    assert params.get(["pid.kh"]) == [6.0]
    assert node.wait_for("now pid.kh=6", 5), node.text()
    cmd = feed(e["seg"], lambda: segment(0.7, 0.5), 0.5, e["cmd"])[-1]["twist"]["linear"]
    assert abs(cmd["y"] + 6.0 * 0.2) < 1e-5, cmd
    ok, why = params.set({"controller": "drl"})[0]
    assert not ok and "read-only" in why, why
    ok, why = params.set({"pid.kh": 1000.0})[0]
    assert not ok and "pid.kh" in why, why
    assert params.get(["pid.kh"]) == [6.0]


def test_select_keeps_pid_and_refuses_drl(graph):
    _, part, _ = graph
    client = ServiceClient(part, "/controller/select", "plume_msgs/srv/SelectController")
    r = client.call({"controller": "pid"})
    assert r["success"] and r["active"] == "pid", r
    r = client.call({"controller": "drl"})
    assert not r["success"] and r["active"] == "pid" and "not available" in r["message"], r


def test_bad_parameters_are_one_line(isolated_net):
    def run(*params):
        return subprocess.run([binary("plume_controller"), "--ros-args", *sum((["-p", p] for p in params), [])],
                              capture_output=True, text=True, timeout=30)

    r = run("controller:=drl")
    assert r.returncode == 2 and "parameter 'controller'" in r.stderr and "not available" in r.stderr, r.stderr
    r = run("pid.kh:=1000.0")
    assert r.returncode == 2 and "pid.kh" in r.stderr, r.stderr
