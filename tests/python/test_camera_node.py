"""image_folder_camera as a process in the private network namespace: a folder of PNG files
(grey, RGB, RGBA) out as rgb8 camera/image_raw with camera/camera_info, to a Cyclone DDS peer; its
frame rate tuned live with set_parameters, the folder read-only."""
import time

import numpy as np
from PIL import Image

from conftest import Proc, binary
from plumetrack_ros.dds import SENSOR, RosParticipant, wait_matched
from plumetrack_ros.msgdefs import to_json
from plumetrack_ros.params import ParamClient


def count(reader, seconds: float) -> list:
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        out += reader.take(N=64)
        time.sleep(0.02)
    return out


def test_frames_out_as_rgb8_and_the_rate_tuned_live(isolated_net, tmp_path):
    folder = tmp_path / "frames"
    folder.mkdir()
    Image.fromarray(np.full((48, 64), 100, np.uint8), "L").save(folder / "a.png")
    Image.fromarray(np.full((48, 64, 3), (10, 20, 30), np.uint8), "RGB").save(folder / "b.png")
    Image.fromarray(np.full((48, 64, 4), (40, 50, 60, 7), np.uint8), "RGBA").save(folder / "c.png")
    p = Proc([binary("image_folder_camera"), "--ros-args", "-p", f"folder:={folder}", "-p", "rate_hz:=20.0"],
             env={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, tmp_path=tmp_path, name="camera")
    try:
        assert p.wait_for("3 frames from", 20), p.text()
        dp = RosParticipant()
        image = dp.subscriber("/camera/image_raw", "sensor_msgs/msg/Image", SENSOR)
        assert wait_matched(image, 10), p.text()
        imgs = [to_json("sensor_msgs/msg/Image", m) for m in count(image, 1.0)]
        assert 14 <= len(imgs) <= 26, f"{len(imgs)} images in 1 s at 20 Hz"
        firsts = {bytes(m["data"][:3]) for m in imgs}
        assert firsts == {bytes([100, 100, 100]), bytes([10, 20, 30]), bytes([40, 50, 60])}, firsts
        assert all(m["encoding"] == "rgb8" and (m["width"], m["height"], m["step"]) == (64, 48, 192) for m in imgs)
        params = ParamClient("/image_folder_camera", dp)
        assert params.set({"rate_hz": 4.0}) == [(True, "")]
        assert p.wait_for("now rate_hz=4", 5), p.text()
        time.sleep(0.5)
        image.take(N=256)
        n = len(count(image, 2.5))
        assert 7 <= n <= 13, f"{n} images in 2.5 s at 4 Hz"
        ok, why = params.set({"folder": "/tmp"})[0]
        assert not ok and "read-only" in why, why
    finally:
        assert p.stop() in (0, -2), p.text()
