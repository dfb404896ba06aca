"""Foxglove live view: the drone's graph topics served over the Foxglove WebSocket protocol.

    plumetrack foxglove [--ns /drone1] [--host 127.0.0.1] [--port 8765]
    python -m plumetrack_ros.foxglove_live --port 8765

then, in Foxglove, *Open connection* -> *Foxglove WebSocket* -> ``ws://127.0.0.1:8765``.

The server is the official ``foxglove-sdk`` one (``foxglove.start_server``); this module only
relays. It subscribes to the graph's topics (:data:`RELAYED`, with the QoS both ends use, via
:mod:`plumetrack_ros.ros`, so rclpy where ROS 2 is sourced, the Cyclone DDS stand-in otherwise)
as serialized messages (``raw=True``: nothing decoded, nothing re-encoded) and logs each on a
Foxglove channel of the same name, as the ROS 2 message itself: message encoding ``cdr`` (the
XCDR1 bytes with their 4-byte encapsulation header, exactly what is on the wire and in our MCAP
bags) and a ``ros2msg`` schema named ``pkg/msg/Name`` whose text
is the concatenated ``.msg`` definitions (:func:`plumetrack_ros.msgdefs.full_definition`, the
same text as the bag writer's). Foxglove decodes these natively with the original ROS types:
the Image panel shows ``sensor_msgs/msg/Image`` (camera rgb8, smoke mask mono8), the 3D panel
``geometry_msgs/msg/PoseStamped``, the Diagnostics panels ``diagnostic_msgs/msg/DiagnosticArray``,
Raw Messages / Plot every field of the ``plume_msgs`` types.

One channel is derived rather than relayed: ``<ns>/foxglove/tf``, a well-known
``foxglove.FrameTransforms`` (protobuf) carrying ``map -> base_link`` from the local position
pose, so the 3D panel has the vehicle's frame to follow.

Latched topics (transient local: ``supervisor/state``, ``/mavros/state``) behave as in ROS: the
newest message is kept and sent to each client when it subscribes, so a Foxglove user who
connects mid-flight sees the mission phase at once rather than at the next change.

The server binds to loopback by default; a non-loopback ``--host`` needs ``--allow-remote``
(the protocol has no authentication: anyone who reaches the port sees the camera). The SDK
speaks the subprotocol ``foxglove.sdk.v1`` (0.30: ``foxglove.websocket.v1`` alone is refused).
Stops on SIGINT/SIGTERM.
"""
from __future__ import annotations

import argparse
import collections
import signal
import sys
import threading
import time
from typing import Any, Callable

from . import names
from .msgdefs import full_definition
from .serving import check_bind

#: The graph's topics relayed to Foxglove, each on a channel of its full name.
RELAYED = ["CAMERA_IMAGE", "CAMERA_INFO", "SMOKE_MASK", "SMOKE_SEGMENT", "SMOKE_DETECTIONS", "SUPERVISOR_STATE",
           "CONTROLLER_ACTION", "MAVROS_STATE", "MAVROS_LOCAL_POSE", "MAVROS_LOCAL_VELOCITY", "DIAGNOSTICS",
           "SIM_GROUND_TRUTH", "SIM_PLUME_MAP"]
#: The derived transform channel's name, relative to the namespace.
TF_TOPIC = "foxglove/tf"
#: Child frame of the derived transform (the pose's frame_id, ``map``, is its parent).
BASE_FRAME = "base_link"
#: The WebSocket subprotocol foxglove-sdk 0.30 accepts (clients must offer it).
SUBPROTOCOL = "foxglove.sdk.v1"
#: Outgoing messages buffered per client (the SDK's default, 1024, is ~1 GB of camera frames).
DEFAULT_BACKLOG = 64


def latched(topic_id: str) -> bool:
    """Whether the graph's topic is latched (transient local), as ``names.QOS`` says."""
    return names.QOS[names.TOPICS[topic_id]["qos"]]["durability"] == "transient_local"


def ros2_schema(type_name: str):
    """The ``foxglove.Schema`` of a ROS 2 message type: ``ros2msg``, full definition text."""
    import foxglove

    return foxglove.Schema(name=type_name, encoding="ros2msg", data=full_definition(type_name).encode())


def deserialize(type_name: str, data: bytes):
    """A message from its CDR bytes (encapsulation header first), for the derived channels."""
    from . import ros

    cls = ros.get_message(type_name)
    if ros.BACKEND == "rclpy":
        from rclpy.serialization import deserialize_message  # type: ignore

        return deserialize_message(data, cls)
    return cls.deserialize(data)


def pose_transform(pose_stamped) -> Any:
    """``foxglove.FrameTransforms`` with ``<frame_id or map> -> base_link`` from a PoseStamped."""
    from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3

    h, p, q = pose_stamped.header, pose_stamped.pose.position, pose_stamped.pose.orientation
    return FrameTransforms(transforms=[FrameTransform(
        timestamp=Timestamp(int(h.stamp.sec), int(h.stamp.nanosec)),
        parent_frame_id=h.frame_id or "map", child_frame_id=BASE_FRAME,
        translation=Vector3(x=float(p.x), y=float(p.y), z=float(p.z)),
        rotation=Quaternion(x=float(q.x), y=float(q.y), z=float(q.z), w=float(q.w)))])


class Relay:
    """The graph's topics on Foxglove channels of ``context`` (a ``foxglove.Context``).

    ``subscribe(node)`` creates the ROS subscriptions; their callbacks (run by whoever spins the
    node) log to the channels. The SDK calls ``listener``'s ``on_subscribe`` from its own
    thread; the resend of a latched topic's newest message to that client is queued and done by
    :meth:`flush`, in the spinning thread, so it never overtakes a newer message."""

    def __init__(self, context, ns: str = "", topic_ids: list[str] | None = None, clock: Callable[[], int] = time.time_ns):
        import foxglove
        from foxglove.channels import FrameTransformsChannel
        from foxglove.websocket import ServerListener

        self.ns, self.clock = ns, clock
        self.topic_ids = list(topic_ids or RELAYED)
        self.channels: dict[str, Any] = {}  # topic id -> foxglove.Channel
        self.types: dict[str, str] = {}
        for tid in self.topic_ids:
            name, type_name = names.topic(tid, ns)
            self.types[tid] = type_name
            self.channels[tid] = foxglove.Channel(name, schema=ros2_schema(type_name), message_encoding="cdr", context=context,
                                                  metadata={"ros_type": type_name, "qos": names.TOPICS[tid]["qos"]})
        self.tf = FrameTransformsChannel(names.resolve(TF_TOPIC, ns), context=context) if "MAVROS_LOCAL_POSE" in self.topic_ids else None
        self._by_channel = {ch.id(): tid for tid, ch in self.channels.items()}
        self.newest: dict[str, tuple[bytes, int]] = {}  # latched topic id -> (cdr, log time)
        self._resend: collections.deque = collections.deque()  # (client id, topic id)
        self.counts: dict[str, int] = {tid: 0 for tid in self.topic_ids}
        relay = self

        class Listener(ServerListener):  # the Protocol's defaults for everything else: the SDK calls them all
            def on_subscribe(self, client, channel) -> None:
                tid = relay._by_channel.get(channel.id)
                if tid is not None and tid in relay.newest:
                    relay._resend.append((client.id, tid))

        self.listener = Listener()

    def subscribe(self, node) -> None:
        from . import ros

        for tid in self.topic_ids:
            name, type_name = names.topic(tid, self.ns)
            node.create_subscription(ros.get_message(type_name), name, self._handler(tid), ros.topic_qos(tid), raw=True)

    def _handler(self, tid: str):
        ch, keep = self.channels[tid], latched(tid)
        tf = self.tf if tid == "MAVROS_LOCAL_POSE" else None

        def on(data: bytes) -> None:
            now = self.clock()
            self.counts[tid] += 1
            if keep:
                self.newest[tid] = (data, now)
            ch.log(data, log_time=now)
            if tf is not None and tf.has_sinks():
                tf.log(pose_transform(deserialize(self.types[tid], data)), log_time=now)
        return on

    def flush(self) -> int:
        """Sends latched topics' newest messages to the clients that subscribed since the last
        call; how many were sent."""
        n = 0
        while self._resend:
            client_id, tid = self._resend.popleft()
            data, t = self.newest[tid]
            self.channels[tid].log(data, log_time=t, sink_id=client_id)
            n += 1
        return n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="plumetrack foxglove", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ns", default="", type=names.namespace_arg, help="the drone's namespace (\"\" or /drone1)")
    ap.add_argument("--host", default="127.0.0.1", help="address to bind (loopback unless --allow-remote)")
    ap.add_argument("--port", type=int, default=8765, help="TCP port (0: any free one)")
    ap.add_argument("--allow-remote", action="store_true", help="allow a non-loopback --host (no authentication: anyone who reaches it sees the drone)")
    ap.add_argument("--backlog", type=int, default=DEFAULT_BACKLOG, help="outgoing messages buffered per client; the oldest is dropped")
    a = ap.parse_args(argv)
    refused = check_bind("foxglove", a.host, a.allow_remote, "the Foxglove protocol has no authentication, so anyone who "
                         "reaches the port sees the camera and the vehicle's state")
    if refused is not None:
        return refused

    import foxglove

    from . import ros

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    context = foxglove.Context()
    relay = Relay(context, a.ns)
    ros.rclpy.init()
    node = ros.rclpy.create_node("plumetrack_foxglove")
    relay.subscribe(node)
    try:
        server = foxglove.start_server(name=f"plumetrack{a.ns or ''}", host=a.host, port=a.port, context=context,
                                       server_listener=relay.listener, message_backlog_size=a.backlog)
    except Exception as e:  # the port is taken, the address is not ours
        print(f"foxglove: cannot serve on {a.host}:{a.port}: {e}", file=sys.stderr)
        node.destroy_node()
        return 1
    print(f"foxglove: serving {len(relay.channels) + (relay.tf is not None)} channels on ws://{a.host}:{server.port} "
          f"(subprotocol {SUBPROTOCOL})", flush=True)
    url = server.app_url()
    if url:
        print(f"foxglove: open {url}", flush=True)
    try:
        while not stop.is_set():
            ros.rclpy.spin_once(node, timeout_sec=0.05)
            relay.flush()
    finally:
        server.stop()
        node.destroy_node()
        ros.rclpy.shutdown()
    got = ", ".join(f"{names.topic(t, a.ns)[0]} {n}" for t, n in relay.counts.items() if n)
    print(f"foxglove: stopped; relayed {got or 'nothing'}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
