"""The full definitions our types hand out (MCAP ``ros2msg`` schema text) are read by the
mcap-ros2-support decoder, which then decodes our CDR bytes to our values."""
import json
import subprocess

import pytest
from mcap_ros2._dynamic import generate_dynamic

from conftest import binary

TYPES = [
    "std_msgs/msg/Header", "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo", "geometry_msgs/msg/TwistStamped",
    "vision_msgs/msg/Detection2DArray", "mavros_msgs/msg/State", "diagnostic_msgs/msg/DiagnosticArray",
    "plume_msgs/msg/SmokeSegment", "plume_msgs/msg/MissionState", "plume_msgs/msg/TrackingMetrics", "plume_msgs/msg/SimGroundTruth",
]


def run(*args):
    return subprocess.run([binary("plume_cdr"), *args], check=True, capture_output=True, text=True).stdout


def plain(v):
    if hasattr(v, "__slots__"):
        return {k: plain(getattr(v, k)) for k in v.__slots__}
    if isinstance(v, (list, tuple, bytes)):
        return [plain(x) for x in v]
    return v


@pytest.mark.parametrize("type_name", TYPES)
def test_schema_decodes_our_bytes(type_name):
    schema_name = type_name.replace("/msg/", "/")
    decoders = generate_dynamic(schema_name, run("definition", type_name))
    sample = next(json.loads(line) for line in run("samples", "3").splitlines() if json.loads(line)["type"] == type_name)
    decoded = decoders[schema_name](b"\x00\x01\x00\x00" + bytes.fromhex(sample["cdr_hex"]))
    assert plain(decoded) == sample["value"]
