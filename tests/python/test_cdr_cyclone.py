"""Byte-exact CDR check against Cyclone DDS: for every interface type, the Rust crate's
bytes (from ``plume_cdr samples``) must equal what Cyclone DDS serialises for the same
values with IDL classes built from the same .msg files, and must decode back to them."""
import json
import subprocess

import pytest

from plumetrack_ros.msgdefs import cdr_payload, from_json, msg_type, to_json

from conftest import binary

REQUIRED = [
    "std_msgs/msg/Header", "sensor_msgs/msg/Image", "geometry_msgs/msg/TwistStamped",
    "vision_msgs/msg/Detection2DArray", "mavros_msgs/msg/State", "plume_msgs/msg/SmokeSegment",
]


def samples():
    out = subprocess.run([binary("plume_cdr"), "samples", "0", "7"], check=True, capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines()]


SAMPLES = samples()


def test_all_required_types_are_covered():
    names = {s["type"] for s in SAMPLES}
    assert set(REQUIRED) <= names
    assert len(names) > 60


@pytest.mark.parametrize("s", SAMPLES, ids=lambda s: f"{s['type']}#{s['seed']}")
def test_bytes_match_cyclone(s):
    cls = msg_type(s["type"])
    assert cls.__idl_typename__ == s["dds_type"]
    ours = bytes.fromhex(s["cdr_hex"])
    theirs = cdr_payload(from_json(s["type"], s["value"]))
    assert theirs == ours
    back = cls.deserialize(b"\x00\x01\x00\x00" + ours)
    assert json.loads(json.dumps(to_json(s["type"], back), default=list)) == s["value"]


def test_hand_written_values_match():
    header = {"stamp": {"sec": 1700000000, "nanosec": 42}, "frame_id": "base_link"}
    image = {"header": header, "height": 2, "width": 3, "encoding": "rgb8", "is_bigendian": 0, "step": 9,
             "data": list(range(18))}
    for t, v in [("std_msgs/msg/Header", header), ("sensor_msgs/msg/Image", image)]:
        ours = subprocess.run([binary("plume_cdr"), "encode", t, json.dumps(v)], check=True, capture_output=True, text=True).stdout.strip()
        assert cdr_payload(from_json(t, v)).hex() == ours
