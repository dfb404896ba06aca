"""smoke_perception end to end in the private network namespace: with the tiny YOLOv8-layout
fixture models (tests/fixtures/models), camera frames in over DDS, smoke/segment and the 320x320
smoke/mask out in segment mode, smoke/detections after the mode is switched at run time, stale
frames dropped, a bad image rejected and counted (the node lives on), and start-up errors
(missing or non-YOLO model, unknown mode) as one line; with the shipped model (models/, through
params/smoke_perception.yaml) and a square export of it standing for a user's own model of
another input size, held-out camera frames (tests/fixtures/frames) segmented and detected."""
import subprocess
import time

import numpy as np
import pytest

from conftest import ROOT, Proc, binary, read_png_rgb
from plumetrack_ros.dds import RELIABLE, SENSOR, RosParticipant, wait_matched
from plumetrack_ros.msgdefs import from_json, to_json
from plumetrack_ros.params import ParamClient

MODELS = ROOT / "tests" / "fixtures" / "models"


def image(stamp_s: float, step_pad: int = 0, encoding: str = "rgb8"):
    w, h = 640, 480
    y, x = np.mgrid[0:h, 0:w]
    rgb = np.stack([(x * 3 + y * 2) % 256, (255 * y) // (h - 1), np.where((x > 200) & (x < 420), 250, 40)], -1).astype(np.uint8)
    rows = np.concatenate([rgb.reshape(h, w * 3), np.zeros((h, step_pad), np.uint8)], 1) if step_pad > 0 else rgb.reshape(h, w * 3)
    data = rows.tobytes()
    if step_pad < 0:
        data = data[:step_pad]  # a truncated frame
    return from_json("sensor_msgs/msg/Image", {
        "header": {"stamp": {"sec": int(stamp_s), "nanosec": int((stamp_s % 1) * 1e9)}, "frame_id": "camera_optical_frame"},
        "height": h, "width": w, "encoding": encoding, "is_bigendian": 0, "step": w * 3 + max(step_pad, 0), "data": list(data)})


def frame(path, stamp_s: float):
    """A camera frame of the held-out set as sensor_msgs/Image rgb8."""
    rgb = read_png_rgb(path)
    h, w, _ = rgb.shape
    return from_json("sensor_msgs/msg/Image", {
        "header": {"stamp": {"sec": int(stamp_s), "nanosec": int((stamp_s % 1) * 1e9)}, "frame_id": "camera_optical_frame"},
        "height": h, "width": w, "encoding": "rgb8", "is_bigendian": 0, "step": w * 3, "data": rgb.tobytes()})


def drain(reader, type_name, timeout_s, cond=lambda m: True):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        for s in reader.take(N=32):
            m = to_json(type_name, s)
            if cond(m):
                return m
        time.sleep(0.02)
    return None


def send_until(cam, img, reader, type_name, cond, tries=20):
    """Publishes `img`, stamped now, every 0.5 s until `reader` gets a message meeting `cond`."""
    for _ in range(tries):
        t = time.time()
        img.header.stamp.sec, img.header.stamp.nanosec = int(t), int((t % 1) * 1e9)
        cam.write(img)
        m = drain(reader, type_name, 0.5, cond)
        if m is not None:
            return m
    return None


@pytest.fixture
def node(isolated_net, tmp_path):
    p = Proc([binary("smoke_perception"), "--ros-args", "-p", "mode:=segment",
              "-p", f"segment.model:={MODELS / 'tiny_seg.onnx'}", "-p", f"detect.model:={MODELS / 'tiny_det.onnx'}",
              "-p", "segment.min_area_px:=50", "-p", "detect.confidence:=0.05", "-p", "segment.confidence:=0.05"], env={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, tmp_path=tmp_path, name="perception")
    try:
        assert p.wait_for("mode Segment", 20), p.text()
        yield p
    finally:
        rc = p.stop()
    assert rc in (0, -2), p.text()
    assert "panicked" not in p.text()


def pipeline_status(diag):
    """The pipeline status of the newest /diagnostics message within the next 1.5 s."""
    last = None
    end = time.monotonic() + 1.5
    while time.monotonic() < end:
        for a in diag.take(N=64):
            a = to_json("diagnostic_msgs/msg/DiagnosticArray", a)
            last = next((s for s in a["status"] if s["name"].endswith("pipeline")), last)
        time.sleep(0.05)
    assert last is not None, "no /diagnostics from smoke_perception"
    return {v["key"]: v["value"] for v in last["values"]}


def test_segment_then_detect_stale_and_bad_frames(node):
    part = RosParticipant()
    cam = part.publisher("/camera/image_raw", "sensor_msgs/msg/Image", SENSOR)
    seg = part.subscriber("/smoke/segment", "plume_msgs/msg/SmokeSegment", SENSOR)
    mask = part.subscriber("/smoke/mask", "sensor_msgs/msg/Image", SENSOR)
    det = part.subscriber("/smoke/detections", "vision_msgs/msg/Detection2DArray", SENSOR)
    diag = part.subscriber("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", RELIABLE)
    for e in (cam, seg, mask, det, diag):
        assert wait_matched(e, 15)

    def feed(n, **kw):
        for _ in range(n):
            cam.write(image(time.time(), **kw))
            time.sleep(0.1)

    feed(5)
    s = drain(seg, "plume_msgs/msg/SmokeSegment", 5)
    assert s is not None, node.text()
    assert (s["image_width"], s["image_height"]) == (640, 480)
    if s["valid"]:
        assert 0.0 <= s["centroid_x"] <= 1.0 and abs(s["eh"] - (s["centroid_x"] - 0.5)) < 1e-6
        assert s["area_px"] >= 50
    m = drain(mask, "sensor_msgs/msg/Image", 5)
    assert m is not None and (m["width"], m["height"], m["encoding"]) == (320, 320, "mono8")
    assert set(m["data"]) <= {0, 255}

    # the supervisor switches to detection at run time
    assert ParamClient("/smoke_perception", part).set({"mode": "detect"}) == [(True, "")]
    assert node.wait_for("mode now Detect", 5), node.text()
    feed(5)
    d = drain(det, "vision_msgs/msg/Detection2DArray", 5, lambda a: len(a["detections"]) > 0)
    assert d is not None, node.text()
    b = d["detections"][0]["bbox"]
    assert 0 <= b["center"]["position"]["x"] <= 640 and b["size_x"] > 0
    assert d["header"]["frame_id"] == "camera_optical_frame"

    # a frame stamped 2 s ago is dropped; a truncated one is rejected and counted
    before = pipeline_status(diag)
    cam.write(image(time.time() - 2.0))
    time.sleep(0.3)
    cam.write(image(time.time(), step_pad=-7))
    time.sleep(1.5)
    after = pipeline_status(diag)
    assert int(after["frames stale"]) == int(before["frames stale"]) + 1, after
    assert int(after["bad images"]) >= int(before["bad images"]) + 1, after
    assert "bytes" in after["last error"], after
    assert float(after["inference p50 (ms)"]) > 0
    assert ParamClient("/smoke_perception", part).set({"mode": "sideways"})[0][0] is False
    assert node.p.poll() is None


def test_start_up_errors_are_one_line(isolated_net):
    def run(*params):
        return subprocess.run([binary("smoke_perception"), "--ros-args", *sum((["-p", p] for p in params), [])],
                              capture_output=True, text=True, timeout=30)

    r = run("mode:=segment", "segment.model:=/nonexistent/seg.onnx")
    assert r.returncode != 0 and "segment.model" in r.stderr and "/nonexistent/seg.onnx" in r.stderr, r.stderr
    r = run("mode:=segment", f"segment.model:={MODELS / 'not_yolo.onnx'}")
    assert r.returncode != 0 and "not a YOLOv8" in r.stderr, r.stderr
    r = run("mode:=segment", f"segment.model:={MODELS / 'tiny_det.onnx'}")
    assert r.returncode != 0 and "segmentation export" in r.stderr, r.stderr
    r = run("mode:=sideways")
    assert r.returncode == 2 and "parameter 'mode'" in r.stderr, r.stderr


def test_shipped_model_and_a_user_model_of_another_size(isolated_net, tmp_path):
    """params/smoke_perception.yaml's shipped model (320x256) for detection; for segmentation the
    square 320x320 export of the same weights, as a user would point segment.model at their own."""
    frames = ROOT / "tests" / "fixtures" / "frames"
    p = Proc([binary("smoke_perception"), "--ros-args", "--params-file", str(ROOT / "params" / "smoke_perception.yaml"),
              "-p", "mode:=segment", "-p", f"segment.model:={ROOT / 'models' / 'smoke_seg_320.onnx'}"],
             env={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, tmp_path=tmp_path, name="perception")
    try:
        assert p.wait_for("mode Segment", 30), p.text()
        assert "input 320x320" in p.text() and "input 320x256" in p.text(), p.text()
        part = RosParticipant()
        cam = part.publisher("/camera/image_raw", "sensor_msgs/msg/Image", SENSOR)
        seg = part.subscriber("/smoke/segment", "plume_msgs/msg/SmokeSegment", SENSOR)
        det = part.subscriber("/smoke/detections", "vision_msgs/msg/Detection2DArray", SENSOR)
        for e in (cam, seg, det):
            assert wait_matched(e, 15)
        s = send_until(cam, frame(frames / "inside.png", 0.0), seg, "plume_msgs/msg/SmokeSegment", lambda m: m["valid"])
        assert s is not None, p.text()
        assert s["area_fraction"] > 0.02 and 0.0 <= s["centroid_x"] <= 1.0 and 0.0 <= s["centroid_y"] <= 1.0, s
        assert s["confidence"] >= 0.25

        # thresholds are live: no segment is big enough any more, then again; the model is not
        params = ParamClient("/smoke_perception", part)
        assert params.set({"segment.min_area_px": 100_000_000}) == [(True, "")]
        s = send_until(cam, frame(frames / "inside.png", 0.0), seg, "plume_msgs/msg/SmokeSegment", lambda m: not m["valid"])
        assert s is not None, "segment.min_area_px set at run time did not apply\n" + p.text()
        ok, why = params.set({"segment.model": "other.onnx"})[0]
        assert not ok and "read-only" in why, why
        assert params.set({"segment.min_area_px": 200}) == [(True, "")]
        s = send_until(cam, frame(frames / "inside.png", 0.0), seg, "plume_msgs/msg/SmokeSegment", lambda m: m["valid"])
        assert s is not None, p.text()

        assert params.set({"mode": "detect"}) == [(True, "")]
        assert p.wait_for("mode now Detect", 5), p.text()
        d = send_until(cam, frame(frames / "top_down.png", 0.0), det, "vision_msgs/msg/Detection2DArray", lambda a: len(a["detections"]) > 0)
        assert d is not None, p.text()
        best = max(d["detections"], key=lambda x: x["results"][0]["hypothesis"]["score"])
        assert best["results"][0]["hypothesis"]["score"] >= 0.4 and best["bbox"]["size_x"] > 20, best
    finally:
        assert p.stop() in (0, -2), p.text()
    assert "panicked" not in p.text()
