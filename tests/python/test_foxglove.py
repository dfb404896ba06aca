"""``plumetrack foxglove`` (python -m plumetrack_ros.foxglove_live) against a Foxglove WebSocket
protocol client written here with ``websockets``: the graph's topics are advertised with their
ROS 2 schemas, and the image and mission-state channels deliver CDR that decodes to what was
published on DDS. Runs inside the private network namespace (scripts/netns.sh)."""
from __future__ import annotations

import asyncio
import json
import socket
import struct
import sys
import threading

import pytest

from plumetrack_ros import foxglove_live, names
from plumetrack_ros.msgdefs import full_definition
from plumetrack_ros.serving import is_loopback
from plumetrack_ros.testing import Proc, free_tcp_port

websockets = pytest.importorskip("websockets")

W, H = 8, 6
#: A small rgb8 frame whose every byte is distinct from its neighbours (a shifted or cropped
#: payload does not compare equal).
PIXELS = bytes((7 * i + 3) % 256 for i in range(W * H * 3))
PHASE = "TRACKING"
RECV_TIMEOUT_S = 30.0


class Publisher:
    """Publishes supervisor/state once (latched, before the relay exists) and camera frames at
    10 Hz from a thread until stopped; ``sent`` counts the frames."""

    def __init__(self):
        from plumetrack_ros import ros

        self.ros = ros
        ros.rclpy.init()
        self.node = ros.rclpy.create_node("test_foxglove_pub")
        img_name, img_type = names.topic("CAMERA_IMAGE")
        st_name, st_type = names.topic("SUPERVISOR_STATE")
        self.image_pub = self.node.create_publisher(ros.get_message(img_type), img_name, ros.topic_qos("CAMERA_IMAGE"))
        self.state_pub = self.node.create_publisher(ros.get_message(st_type), st_name, ros.topic_qos("SUPERVISOR_STATE"))
        self.image = ros.from_dict(ros.get_message(img_type), {
            "header": {"stamp": {"sec": 12, "nanosec": 345}, "frame_id": "camera_optical_frame"},
            "height": H, "width": W, "encoding": "rgb8", "is_bigendian": 0, "step": W * 3, "data": PIXELS})
        state = ros.from_dict(ros.get_message(st_type), {
            "header": {"stamp": {"sec": 12, "nanosec": 0}, "frame_id": ""},
            "phase": 6, "phase_name": PHASE, "controller": "pid", "reason": "smoke acquired", "altitude_m": 4.5,
            "smoke_visible": True, "time_in_phase_s": 1.25, "upwind_heading_rad": 0.5})
        self.state_pub.publish(state)
        self.sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.image_pub.publish(self.image)
            self.sent += 1
            self.ros.rclpy.spin_once(self.node, timeout_sec=0.1)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.node.destroy_node()


async def _recv_json(ws, timeout_s: float) -> dict:
    while True:
        frame = await asyncio.wait_for(ws.recv(), timeout_s)
        if isinstance(frame, str):
            return json.loads(frame)


async def foxglove_client(port: int, want: dict[str, str]) -> tuple[dict, dict[str, dict], dict[str, list[tuple[int, bytes]]]]:
    """Connects as Foxglove does, reads serverInfo and the advertised channels, subscribes to the
    channels of the topics in ``want`` (topic -> subscription tag) and returns (serverInfo,
    channels by topic, [(receive time, payload)] per topic) once each has sent a message."""
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[foxglove_live.SUBPROTOCOL],
                                  max_size=None, open_timeout=RECV_TIMEOUT_S) as ws:
        assert ws.subprotocol == foxglove_live.SUBPROTOCOL
        info = await _recv_json(ws, RECV_TIMEOUT_S)
        assert info["op"] == "serverInfo", info
        channels: dict[str, dict] = {}
        expected = {names.topic(t)[0] for t in foxglove_live.RELAYED}
        while not expected <= set(channels):
            m = await _recv_json(ws, RECV_TIMEOUT_S)
            if m["op"] == "advertise":
                channels.update({c["topic"]: c for c in m["channels"]})
        sub_ids = {topic: i + 1 for i, topic in enumerate(want)}
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": sub_ids[topic], "channelId": channels[topic]["id"]} for topic in want]}))
        by_sub = {i: topic for topic, i in sub_ids.items()}
        got: dict[str, list[tuple[int, bytes]]] = {topic: [] for topic in want}
        while not all(got.values()):
            frame = await asyncio.wait_for(ws.recv(), RECV_TIMEOUT_S)
            if isinstance(frame, str):
                continue  # status, further advertise
            op, sub_id, t = struct.unpack_from("<BIQ", frame)
            assert op == 0x01, f"binary opcode {op} (expected Message Data)"
            assert sub_id in by_sub, f"message for subscription {sub_id}, not one of ours"
            got[by_sub[sub_id]].append((t, frame[13:]))
        return info, channels, got


def test_foxglove_live_image_and_state(isolated_net, tmp_path):
    port = free_tcp_port()
    pub = Publisher()
    proc = None
    try:
        proc = Proc([sys.executable, "-m", "plumetrack_ros.foxglove_live", "--port", port], tmp_path=tmp_path, name="foxglove")
        assert proc.wait_for("foxglove: serving", 60), proc.text()
        img_topic, img_type = names.topic("CAMERA_IMAGE")
        st_topic, st_type = names.topic("SUPERVISOR_STATE")
        info, channels, got = asyncio.run(asyncio.wait_for(foxglove_client(port, [img_topic, st_topic]), 120))
        # a client connecting later still gets the state, published once before the relay
        # existed: the relay keeps latched topics' newest message for new subscribers
        _, _, late = asyncio.run(asyncio.wait_for(foxglove_client(port, [st_topic]), 120))
    finally:
        pub.close()
        rc = proc.stop() if proc else None
    assert rc == 0, proc.text()
    assert "relayed" in proc.text() and img_topic in proc.text().splitlines()[-1]

    assert info["name"] == "plumetrack"
    # every relayed topic is advertised as ROS 2 CDR with the full ros2msg definition
    for tid in foxglove_live.RELAYED:
        name, type_name = names.topic(tid)
        c = channels[name]
        assert (c["encoding"], c["schemaEncoding"], c["schemaName"]) == ("cdr", "ros2msg", type_name), c
        assert c["schema"] == full_definition(type_name)
    assert channels["/foxglove/tf"]["schemaName"] == "foxglove.FrameTransforms"
    assert "MSG: std_msgs/Header" in channels[img_topic]["schema"]

    t, data = got[img_topic][0]
    assert t > 0
    assert data[:4] == b"\x00\x01\x00\x00"  # CDR little endian encapsulation, as Foxglove expects
    img = foxglove_live.deserialize(img_type, data)
    assert (img.width, img.height, img.encoding, img.step) == (W, H, "rgb8", W * 3)
    assert bytes(img.data) == PIXELS
    assert (img.header.stamp.sec, img.header.stamp.nanosec, img.header.frame_id) == (12, 345, "camera_optical_frame")

    for frames in (got[st_topic], late[st_topic]):
        state = foxglove_live.deserialize(st_type, frames[0][1])
        assert state.phase_name == PHASE
        assert (state.phase, state.controller, state.reason, state.smoke_visible) == (6, "pid", "smoke acquired", True)
        assert state.time_in_phase_s == pytest.approx(1.25)
    assert late[st_topic][0][0] == got[st_topic][0][0], "the late client's state is not the one message published"


def test_foxglove_refuses_non_loopback_without_flag(isolated_net, tmp_path):
    port = free_tcp_port()
    proc = Proc([sys.executable, "-m", "plumetrack_ros.foxglove_live", "--host", "0.0.0.0", "--port", port],
                tmp_path=tmp_path, name="foxglove_remote")
    try:
        rc = proc.p.wait(60)
    finally:
        proc.stop()
    assert rc == 2, proc.text()
    assert "--allow-remote" in proc.text() and "serving" not in proc.text()
    with socket.socket() as s:
        assert s.connect_ex(("127.0.0.1", port)) != 0, "something listens on the port"


def test_foxglove_remote_with_flag_warns_and_serves(isolated_net, tmp_path):
    port = free_tcp_port()
    proc = Proc([sys.executable, "-m", "plumetrack_ros.foxglove_live", "--host", "0.0.0.0", "--allow-remote", "--port", port],
                tmp_path=tmp_path, name="foxglove_remote")
    try:
        assert proc.wait_for("foxglove: serving", 60), proc.text()
        assert "WARNING" in proc.text()
        with socket.create_connection(("127.0.0.1", port), timeout=10):
            pass
    finally:
        assert proc.stop() == 0, proc.text()


@pytest.mark.parametrize("host,loop", [("127.0.0.1", True), ("127.3.2.1", True), ("::1", True), ("[::1]", True),
                                       ("localhost", True), ("0.0.0.0", False), ("::", False), ("192.168.1.5", False),
                                       ("drone-gcs.local", False)])
def test_is_loopback(host, loop):
    assert is_loopback(host) is loop


def test_latched_topics_follow_the_graph_qos():
    assert foxglove_live.latched("SUPERVISOR_STATE") and foxglove_live.latched("MAVROS_STATE")
    assert not foxglove_live.latched("CAMERA_IMAGE")


def test_relay_channels_under_a_namespace():
    import foxglove

    relay = foxglove_live.Relay(foxglove.Context(), "/drone1")
    for tid in foxglove_live.RELAYED:
        assert relay.channels[tid].topic() == names.topic(tid, "/drone1")[0]
        assert relay.channels[tid].schema().encoding == "ros2msg"
    assert relay.channels["CAMERA_IMAGE"].topic() == "/drone1/camera/image_raw"
    assert relay.tf.topic() == "/drone1/foxglove/tf"
    assert relay.flush() == 0


def test_pose_transform_of_a_pose():
    from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3

    from plumetrack_ros import ros

    name, type_name = names.topic("MAVROS_LOCAL_POSE")
    pose = ros.from_dict(ros.get_message(type_name), {"header": {"stamp": {"sec": 3, "nanosec": 4}, "frame_id": "map"},
                                                      "pose": {"position": {"x": 1.0, "y": 2.0, "z": 3.0},
                                                               "orientation": {"x": 0.0, "y": 0.0, "z": 0.6, "w": 0.8}}})
    want = FrameTransforms(transforms=[FrameTransform(timestamp=Timestamp(3, 4), parent_frame_id="map", child_frame_id="base_link",
                                                      translation=Vector3(x=1.0, y=2.0, z=3.0),
                                                      rotation=Quaternion(x=0.0, y=0.0, z=0.6, w=0.8))])
    assert foxglove_live.pose_transform(pose).encode() == want.encode()
    swapped = FrameTransforms(transforms=[FrameTransform(timestamp=Timestamp(3, 4), parent_frame_id="map", child_frame_id="base_link",
                                                         translation=Vector3(x=2.0, y=1.0, z=3.0),
                                                         rotation=Quaternion(x=0.0, y=0.0, z=0.6, w=0.8))])
    assert foxglove_live.pose_transform(pose).encode() != swapped.encode(), "the encoding tells coordinates apart"