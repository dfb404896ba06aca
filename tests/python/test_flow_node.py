"""smoke_flow as a process in the private network namespace, fed by a Cyclone DDS peer: top-down
mono8 frames of a textured smoke patch drifting over a still textured ground, its detection box,
camera_info, rel_alt and compass_hdg in; smoke/flow out with the image direction, the ground speed
and the ENU direction the smoke travels; a live parameter change; a frame in an unsupported
encoding counted in /diagnostics."""
import math
import time

import numpy as np
from PIL import Image as PILImage

from conftest import Proc, binary
from plumetrack_ros.dds import RELIABLE, SENSOR, RosParticipant, wait_matched
from plumetrack_ros.msgdefs import PRIMITIVES, from_json, msg_type, parse_fields, to_json
from plumetrack_ros.params import ParamClient

W, H = 320, 240
SMOKE_PX_PER_FRAME = 2.0  # up the image: 4-6 px between the frames of a pair
FX = 400.0
HEIGHT_M = 40.0
HEADING_DEG = 90.0  # facing east: the image's top is east


def texture(rng, h: int, w: int, cell: int) -> np.ndarray:
    """Smooth value noise in 0-255: random lattices, bicubically enlarged, two octaves."""
    out = np.zeros((h, w))
    for c, amp in ((cell, 1.0), (cell // 2, 0.5)):
        small = rng.random((h // c + 2, w // c + 2))
        big = PILImage.fromarray((small * 255).astype(np.uint8)).resize(((w // c + 2) * c, (h // c + 2) * c), PILImage.BICUBIC)
        out += amp * np.asarray(big, float)[:h, :w]
    return 255 * (out - out.min()) / (out.max() - out.min())


class Scene:
    def __init__(self, seed: int = 3):
        rng = np.random.default_rng(seed)
        self.ground = texture(rng, H, W, 16)
        self.smoke = 100 + 0.6 * texture(rng, H + 200, W, 24)
        self.yy, self.xx = np.mgrid[0:H, 0:W]

    def centre(self, k: int) -> tuple[float, float]:
        return 160.0, 170.0 - SMOKE_PX_PER_FRAME * k

    def frame(self, k: int) -> bytes:
        cx, cy = self.centre(k)
        e = ((self.xx - cx) / 80.0) ** 2 + ((self.yy - cy) / 50.0) ** 2
        alpha = np.clip(3.0 * (1.0 - e), 0.0, 1.0)  # an opaque core, a thin edge
        shift = int(round(SMOKE_PX_PER_FRAME * k))
        smoke = self.smoke[shift:shift + H]
        return np.clip((1 - alpha) * self.ground + alpha * smoke, 0, 255).astype(np.uint8).tobytes()


def build(type_name: str, partial: dict):
    """A message from the fields given, every other field at its default (as rclpy's classes)."""
    return from_json(type_name, filled(type_name, partial))


def filled(type_name: str, partial: dict) -> dict:
    out = to_json(type_name, msg_type(type_name)())
    for f in parse_fields(type_name):
        if f.name in partial:
            v = partial[f.name]
            if f.base not in PRIMITIVES:
                v = [filled(f.base, x) for x in v] if f.array else filled(f.base, v)
            out[f.name] = v
    return out


def header(t: float) -> dict:
    return {"stamp": {"sec": int(t), "nanosec": int((t % 1) * 1e9)}, "frame_id": "camera_optical_frame"}


def test_smoke_flow_out_with_ground_speed_and_enu_direction(isolated_net, tmp_path):
    p = Proc([binary("smoke_flow"), "--ros-args", "--params-file", "params/smoke_flow.yaml"],
             env={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, tmp_path=tmp_path, name="smoke_flow")
    try:
        assert p.wait_for("pairs 0.100 s apart", 20), p.text()
        dp = RosParticipant()
        image = dp.publisher("/camera/image_raw", "sensor_msgs/msg/Image", SENSOR)
        info = dp.publisher("/camera/camera_info", "sensor_msgs/msg/CameraInfo", SENSOR)
        dets = dp.publisher("/smoke/detections", "vision_msgs/msg/Detection2DArray", SENSOR)
        alt = dp.publisher("/mavros/global_position/rel_alt", "std_msgs/msg/Float64", SENSOR)
        hdg = dp.publisher("/mavros/global_position/compass_hdg", "std_msgs/msg/Float64", SENSOR)
        flow = dp.subscriber("/smoke/flow", "plume_msgs/msg/SmokeFlow", RELIABLE)
        diag = dp.subscriber("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", RELIABLE)
        assert wait_matched(flow, 10) and wait_matched(image, 10) and wait_matched(dets, 10), p.text()
        sc = Scene()
        got = []
        stamps = {}  # frame stamp (µs) -> frame index

        def fly(frames: range, encoding: str = "mono8"):
            for k in frames:
                t = time.time()
                stamps[round(t * 1e6)] = k
                cx, cy = sc.centre(k)
                info.write(build("sensor_msgs/msg/CameraInfo", {"header": header(t), "width": W, "height": H, "distortion_model": "plumb_bob",
                                                                    "k": [FX, 0.0, W / 2, 0.0, FX, H / 2, 0.0, 0.0, 1.0]}))
                alt.write(from_json("std_msgs/msg/Float64", {"data": HEIGHT_M}))
                hdg.write(from_json("std_msgs/msg/Float64", {"data": HEADING_DEG}))
                dets.write(build("vision_msgs/msg/Detection2DArray", {"header": header(t), "detections": [{
                    "header": header(t), "results": [{"hypothesis": {"class_id": "0", "score": 0.9}}],
                    "bbox": {"center": {"position": {"x": cx, "y": cy}, "theta": 0.0}, "size_x": 160.0, "size_y": 100.0}}]}))
                image.write(from_json("sensor_msgs/msg/Image", {"header": header(t), "height": H, "width": W, "encoding": encoding,
                                                               "is_bigendian": 0, "step": W, "data": list(sc.frame(k))}))
                got.extend(to_json("plume_msgs/msg/SmokeFlow", m) for m in flow.take(N=32))
                time.sleep(1 / 30)

        fly(range(0, 45))
        time.sleep(0.3)
        got.extend(to_json("plume_msgs/msg/SmokeFlow", m) for m in flow.take(N=32))
        assert len(got) >= 8, f"{len(got)} estimates from 45 frames (pairs 0.1 s apart)\n{p.text()}"
        speed_px_s = SMOKE_PX_PER_FRAME * 30
        by_stamp = sorted(stamps.items())
        for m in got:
            # the pair's frames, found by their stamps: the smoke moved SMOKE_PX_PER_FRAME per frame between them
            t2 = m["header"]["stamp"]["sec"] * 1e6 + m["header"]["stamp"]["nanosec"] / 1e3
            k2 = min(by_stamp, key=lambda s: abs(s[0] - t2))[1]
            k1 = min(by_stamp, key=lambda s: abs(s[0] - (t2 - m["dt_s"] * 1e6)))[1]
            frames_apart = k2 - k1
            measured_px = m["speed_px_s"] * m["dt_s"]
            assert abs(math.degrees(m["direction_image_rad"]) - 90.0) < 5.0, m
            assert m["direction_enu_rad"] is not None and abs(math.degrees(m["direction_enu_rad"])) < 5.0, m
            assert abs(measured_px - frames_apart * SMOKE_PX_PER_FRAME) < 0.15 * frames_apart * SMOKE_PX_PER_FRAME + 0.2, m
            assert abs(m["speed_mps"] - m["speed_px_s"] * HEIGHT_M / FX) < 1e-3 * speed_px_s, m
            assert m["background_count"] > 0 and m["sample_count"] >= 8 and m["coherence"] > 0.8, m

        # a box score under min_box_score (set live) is not used: no estimates
        params = ParamClient("/smoke_flow", dp)
        assert params.set({"min_box_score": 0.95}) == [(True, "")]
        time.sleep(0.3)
        flow.take(N=64)
        got.clear()
        fly(range(45, 55))
        time.sleep(0.3)
        got.extend(to_json("plume_msgs/msg/SmokeFlow", m) for m in flow.take(N=32))
        assert got == [], got

        # a frame in an encoding the node does not take is counted, and the node goes on
        fly(range(55, 56), encoding="yuv422")
        end, bad = time.monotonic() + 5, None
        while time.monotonic() < end and bad != "1":
            for arr in diag.take(N=32):
                for s in to_json("diagnostic_msgs/msg/DiagnosticArray", arr)["status"]:
                    if s["name"] == "smoke_flow: flow":
                        bad = {v["key"]: v["value"] for v in s["values"]}.get("bad images")
            time.sleep(0.1)
        assert bad == "1", p.text()
    finally:
        assert p.stop() in (0, -2), p.text()
