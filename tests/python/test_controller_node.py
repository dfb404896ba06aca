"""plume_controller end to end in the private network namespace: smoke/segment in over DDS (from
Cyclone DDS, as an rclpy peer would send it), controller/cmd_vel and controller/action out on
each segment (repeated at 20 Hz when none comes) with the PID law of params/plume_controller.yaml; smoke lost → slow forward; perception
silent → hover; malformed segments and masks ignored and counted in /diagnostics (the node
lives on); controller/select without a policy refuses drl and auto with the reason; with a policy
file (the steering fixture tests/fixtures/models/tiny_policy.onnx) it switches pid → drl → auto →
pid, each switch ramped and named in controller/action; a bad parameter is one line at start."""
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


def mask(encoding: str = "mono8", side: int = 320, smoke_x=None):
    """An empty mask, or one with smoke in columns `smoke_x` (a range)."""
    data = bytearray(side * side)
    if smoke_x is not None:
        for y in range(side):
            data[y * side + smoke_x.start:y * side + smoke_x.stop] = b"\xff" * len(smoke_x)
    return from_json("sensor_msgs/msg/Image", {
        "header": {"stamp": stamp(time.time()), "frame_id": "camera_optical_frame"}, "height": side, "width": side,
        "encoding": encoding, "is_bigendian": 0, "step": side, "data": bytes(data)})


def newest(reader, type_name: str, window_s: float):
    """Every message `reader` gets within `window_s`, as JSON."""
    out = []
    end = time.monotonic() + window_s
    while time.monotonic() < end:
        out += [to_json(type_name, s) for s in reader.take(N=64)]
        time.sleep(0.01)
    return out


NO_POLICY = "/nonexistent/ppo_policy.onnx"
TINY_POLICY = ROOT / "tests" / "fixtures" / "models" / "tiny_policy.onnx"


@pytest.fixture
def graph(isolated_net, tmp_path, request):
    extra = getattr(request, "param", ["-p", f"drl.model:={NO_POLICY}"])
    node = Proc([binary("plume_controller"), "--ros-args", "--params-file", str(ROOT / "params" / "plume_controller.yaml"), *extra],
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


def test_select_without_a_policy_keeps_pid_and_says_why(graph):
    _, part, _ = graph
    client = ServiceClient(part, "/controller/select", "plume_msgs/srv/SelectController")
    r = client.call({"controller": "pid"})
    assert r["success"] and r["active"] == "pid", r
    for name in ("drl", "auto"):
        r = client.call({"controller": name})
        assert not r["success"] and r["active"] == "pid" and "not available" in r["message"] and NO_POLICY in r["message"], r
    r = client.call({"controller": "mpc"})
    assert not r["success"] and "unknown controller 'mpc'" in r["message"], r


def fly(e, seconds: float, cx: float, smoke_x) -> list:
    """Segments (centroid cx) and masks (smoke in columns smoke_x) at 30 Hz for `seconds`; the
    controller/action messages meanwhile."""
    got = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        e["mask"].write(mask(smoke_x=smoke_x))
        e["seg"].write(segment(cx, 0.5))
        time.sleep(1 / 30)
        got += [to_json("plume_msgs/msg/ControllerAction", m) for m in e["action"].take(N=64)]
    return got


@pytest.mark.parametrize("graph", [["-p", f"drl.model:={TINY_POLICY}", "-p", "auto.window_s:=2.0", "-p", "auto.min_dwell_s:=2.0",
                                    "-p", "auto.lateral_window_s:=2.0"]], indirect=True)
def test_select_pid_drl_auto_pid_switches_bumplessly_over_dds(graph):
    node, part, e = graph
    assert node.wait_for("policy " + str(TINY_POLICY) + ": 2 masks of 16x16", 5), node.text()
    client = ServiceClient(part, "/controller/select", "plume_msgs/srv/SelectController")
    # the PID on a segment right of centre (eh 0.3: left -0.9); the masks show smoke on the left,
    # where the fixture policy steers (left +1.5): the two disagree by 2.4 m/s
    before = fly(e, 1.5, 0.8, range(0, 100))
    assert before and all(a["controller"] == "pid" and a["mode"] == "pid" and a["probabilities"] == [] for a in before), before[-1]
    assert abs(before[-1]["left_mps"] + 0.9) < 1e-5, before[-1]
    r = client.call({"controller": "drl"})
    assert r["success"] and r["active"] == "drl", r
    after = fly(e, 1.5, 0.8, range(0, 100))
    drl = [a for a in after if a["controller"] == "drl"]
    assert drl and drl[-1]["action"] == 3 and abs(drl[-1]["left_mps"] - 1.5) < 1e-5, drl[-1]
    assert len(drl[-1]["probabilities"]) == 7 and max(drl[-1]["probabilities"]) == drl[-1]["probabilities"][3], drl[-1]
    assert drl[-1]["inference_ms"] > 0 and drl[-1]["switch_reason"] == "operator selected drl", drl[-1]
    lefts = [before[-1]["left_mps"]] + [a["left_mps"] for a in after]
    biggest = max(abs(b - a) for a, b in zip(lefts, lefts[1:]))
    # the 2.4 m/s ramped over switch_blend_s (0.5 s) in commands at 20 Hz or faster
    assert biggest < 0.5, (biggest, lefts)
    rates = feed(e["seg"], lambda: segment(0.8, 0.5), 1.0, e["cmd"])
    assert len(rates) >= 18, f"{len(rates)} commands in 1 s: 20 Hz kept by the repeats between the policy's 10 Hz"
    # auto from the policy; the segments hold the plume in the centre (eh 0) while the masks show
    # smoke on the left, where the policy keeps steering: the drone moves sideways, the policy stays
    r = client.call({"controller": "auto"})
    assert r["success"] and r["active"] == "auto(drl)", r
    following = fly(e, 3.0, 0.5, range(0, 100))
    assert following and all(a["controller"] == "drl" for a in following), following[-1]
    # the masks' smoke centred too: the policy holds still ("none"), and once the lateral motion
    # has died down auto hands back to the PID
    actions = fly(e, 6.0, 0.5, range(110, 210))
    assert actions[-1]["controller"] == "pid" and actions[-1]["mode"] == "auto", actions[-1]
    assert actions[-1]["switch_reason"].startswith("auto: plume steady"), actions[-1]
    assert "lateral" in actions[-1]["switch_reason"], actions[-1]
    assert node.wait_for("auto(drl) -> auto(pid): auto: plume steady", 2), node.text()
    r = client.call({"controller": "pid"})
    assert r["success"] and r["active"] == "pid", r
    last = fly(e, 0.5, 0.8, range(0, 100))[-1]
    assert (last["controller"], last["mode"], last["switch_reason"]) == ("pid", "pid", "operator selected pid"), last


def test_bad_parameters_are_one_line(isolated_net):
    def run(*params):
        return subprocess.run([binary("plume_controller"), "--ros-args", *sum((["-p", p] for p in params), [])],
                              capture_output=True, text=True, timeout=30)

    r = run("controller:=drl", f"drl.model:={NO_POLICY}")
    assert r.returncode == 2 and "controller drl: no policy" in r.stderr and NO_POLICY in r.stderr, r.stderr
    r = run("controller:=ppo")
    assert r.returncode == 2 and "parameter 'controller'" in r.stderr and "expected pid, drl or auto" in r.stderr, r.stderr
    r = run("pid.kh:=1000.0")
    assert r.returncode == 2 and "pid.kh" in r.stderr, r.stderr
