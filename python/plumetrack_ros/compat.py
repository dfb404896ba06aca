"""The part of rclpy's API that plumetrack's tools use, over Eclipse Cyclone DDS with ROS 2 naming.

Where ROS 2 is sourced, ``plumetrack_ros.ros`` hands out rclpy itself and this module is not used.
Where it is not (rclpy is not on PyPI), this module stands in for it with the same names and
behaviour for that subset, and the same bytes on the wire as rclpy on ``rmw_cyclonedds_cpp``:
topics ``rt/<name>``, types ``pkg::msg::dds_::Name_``, XCDR1, services on ``rq/<name>Request`` and
``rr/<name>Reply`` with rmw_cyclonedds's 16-byte request header.

The subset: ``init``, ``ok``, ``shutdown``, ``create_node``, ``spin_once``, ``spin``,
``spin_until_future_complete``; ``Node`` with ``create_publisher``, ``create_subscription``,
``create_client``, ``create_timer``, ``get_clock``, ``get_logger``, ``get_name``,
``get_namespace``, ``get_fully_qualified_name``, ``count_publishers``, ``count_subscribers``,
``destroy_node`` (subscriptions with ``raw=True`` too; clients with ``call_async``, ``call``,
``service_is_ready``, ``wait_for_service``, ``remove_pending_request``); ``QoSProfile`` and its
policies; ``Future``; message and service classes from
``get_message`` / ``get_service`` (``rosidl_runtime_py.utilities`` in ROS 2). Callbacks run in
the thread that spins, as with rclpy's single-threaded executor.
"""
from __future__ import annotations

import enum
import logging
import time
from typing import Any, Callable

from cyclonedds._clayer import ddspy_take
from cyclonedds.core import InstanceState, Qos, SampleState, ViewState
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader, InvalidSample

from .dds import RosParticipant
from .dds import qos as dds_qos
from .msgdefs import msg_type


class ReliabilityPolicy(enum.Enum):
    RELIABLE = 1
    BEST_EFFORT = 2


class DurabilityPolicy(enum.Enum):
    TRANSIENT_LOCAL = 1
    VOLATILE = 2


class HistoryPolicy(enum.Enum):
    KEEP_LAST = 1
    KEEP_ALL = 2


class QoSProfile:
    """rclpy.qos.QoSProfile: history, depth, reliability, durability (the rest keep DDS defaults)."""

    def __init__(self, *, depth: int = 10, history: HistoryPolicy = HistoryPolicy.KEEP_LAST,
                 reliability: ReliabilityPolicy = ReliabilityPolicy.RELIABLE,
                 durability: DurabilityPolicy = DurabilityPolicy.VOLATILE):
        self.depth, self.history, self.reliability, self.durability = depth, history, reliability, durability

    def dds(self) -> Qos:
        return dds_qos(self.reliability == ReliabilityPolicy.RELIABLE, self.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                       self.depth if self.history == HistoryPolicy.KEEP_LAST else None)

    def __repr__(self) -> str:
        return f"QoSProfile(depth={self.depth}, reliability={self.reliability.name}, durability={self.durability.name})"


qos_profile_sensor_data = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
qos_profile_services_default = QoSProfile(depth=10)


def _qos(q: QoSProfile | int) -> QoSProfile:
    return QoSProfile(depth=q) if isinstance(q, int) else q


def get_message(type_name: str) -> type:
    """``get_message("plume_msgs/msg/MissionState")``, as rosidl_runtime_py.utilities."""
    return msg_type(type_name)


class _ServiceType:
    def __init__(self, type_name: str):
        self._type_name = type_name
        self.Request = msg_type(type_name + "_Request")
        self.Response = msg_type(type_name + "_Response")


def get_service(type_name: str) -> _ServiceType:
    """``get_service("std_srvs/srv/Trigger")``: ``.Request`` and ``.Response`` classes."""
    return _ServiceType(type_name)


def _type_name(cls) -> str:
    name = getattr(cls, "_type_name", None)
    if name is None:
        raise TypeError(f"{cls!r} is not a message or service class from get_message / get_service")
    return name


class Time:
    """rclpy.time.Time: nanoseconds since the epoch, and its builtin_interfaces/Time."""

    def __init__(self, *, seconds: float = 0, nanoseconds: int = 0):
        self.nanoseconds = int(seconds * 1e9) + nanoseconds

    def to_msg(self):
        return get_message("builtin_interfaces/msg/Time")(sec=self.nanoseconds // 1_000_000_000, nanosec=self.nanoseconds % 1_000_000_000)


class Clock:
    def now(self) -> Time:
        return Time(nanoseconds=time.time_ns())


class Future:
    """rclpy.task.Future: done(), result(), add_done_callback()."""

    def __init__(self):
        self._done, self._result, self._callbacks = False, None, []

    def done(self) -> bool:
        return self._done

    def result(self):
        return self._result

    def set_result(self, value) -> None:
        self._result, self._done = value, True
        for cb in self._callbacks:
            cb(self)

    def add_done_callback(self, cb: Callable[["Future"], None]) -> None:
        if self._done:
            cb(self)
        else:
            self._callbacks.append(cb)


class Publisher:
    def __init__(self, writer: DataWriter, topic: str):
        self._writer, self.topic_name = writer, topic

    def publish(self, msg) -> None:
        self._writer.write(msg)

    def get_subscription_count(self) -> int:
        return len(self._writer.get_matched_subscriptions())


class Subscription:
    """With ``raw``, the callback gets the serialized message (4-byte encapsulation header, then
    the CDR payload), as rclpy's ``create_subscription(..., raw=True)`` hands it: for images, which
    the tools decode only as far as they need instead of into a list of ints."""

    def __init__(self, reader: DataReader, topic: str, callback: Callable, raw: bool = False):
        self._reader, self.topic_name, self._callback, self._raw = reader, topic, callback, raw

    def get_publisher_count(self) -> int:
        return len(self._reader.get_matched_publications())

    def _take(self) -> int:
        n = 0
        if self._raw:
            got = ddspy_take(self._reader._ref, SampleState.Any | ViewState.Any | InstanceState.Any, 64)
            for data, info in [] if isinstance(got, int) else got:
                if info.valid_data:
                    self._callback(bytes(data))
                    n += 1
            return n
        for s in self._reader.take(N=64):
            if not isinstance(s, InvalidSample):  # a writer went away: no data
                self._callback(s)
                n += 1
        return n


class Client:
    """A service client with rmw_cyclonedds's request/reply mapping. A request is sent again
    every ``ServiceClient.RESEND_S`` until its reply comes: DDS matching is not symmetric, and a
    reply sent before the service's reply writer matched our reader is lost (plume's nodes answer
    a resent request from their cache instead of acting on it twice)."""

    def __init__(self, node: "Node", srv_type: _ServiceType, name: str):
        from .params import ServiceClient  # the wire format lives there

        self.srv_type, self.srv_name = srv_type, name
        self._wire = ServiceClient(node._participant, name, srv_type._type_name)
        self._futures: dict[int, Future] = {}

    def service_is_ready(self) -> bool:
        return bool(self._wire.writer.get_matched_subscriptions() and self._wire.reader.get_matched_publications())

    def wait_for_service(self, timeout_sec: float | None = None) -> bool:
        end = time.monotonic() + (timeout_sec if timeout_sec is not None else float("inf"))
        while time.monotonic() < end:
            if self.service_is_ready():
                return True
            time.sleep(0.05)
        return self.service_is_ready()

    def call_async(self, request) -> Future:
        future = Future()
        self._futures[self._wire.send(request)] = future
        return future

    def remove_pending_request(self, future: Future) -> None:
        """Gives up on a call (rclpy's name): it is not sent again, and its reply is dropped."""
        for seq, f in list(self._futures.items()):
            if f is future:
                del self._futures[seq]
                self._wire.forget(seq)

    def call(self, request, timeout_sec: float | None = None):
        future = self.call_async(request)
        end = time.monotonic() + (timeout_sec if timeout_sec is not None else float("inf"))
        while not future.done() and time.monotonic() < end:
            self._poll()
            time.sleep(0.01)
        return future.result()

    def _poll(self) -> int:
        if not self._futures:
            return 0
        got = self._wire.poll()
        for seq, response in got.items():
            future = self._futures.pop(seq, None)
            if future is not None:
                future.set_result(response)
        return len(got)


class Timer:
    def __init__(self, period_s: float, callback: Callable[[], None]):
        self.timer_period_ns = int(period_s * 1e9)
        self._callback, self._next, self._cancelled = callback, time.monotonic() + period_s, False

    def cancel(self) -> None:
        self._cancelled = True

    def is_canceled(self) -> bool:
        return self._cancelled

    def _due(self, now: float) -> bool:
        if self._cancelled or now < self._next:
            return False
        self._next = max(self._next + self.timer_period_ns / 1e9, now)
        return True


def _expand(name: str, namespace: str, node_name: str) -> str:
    """rcl name expansion: ``/abs`` stays, ``~/x`` is private, anything else under the namespace."""
    ns = namespace.rstrip("/")
    if name.startswith("/"):
        return name
    if name == "~":
        return f"{ns}/{node_name}"
    if name.startswith("~/"):
        return f"{ns}/{node_name}/{name[2:]}"
    return f"{ns}/{name}"


class Node:
    """rclpy.node.Node, for the subset above. One DDS participant per node on ``ROS_DOMAIN_ID``."""

    def __init__(self, node_name: str, *, namespace: str | None = None):
        self._name = node_name
        ns = namespace or ""
        self._namespace = "/" + ns.strip("/") if ns.strip("/") else "/"
        self._participant = _Participant()
        self._subs: list[Subscription] = []
        self._clients: list[Client] = []
        self._timers: list[Timer] = []
        self._logger = logging.getLogger(node_name)

    def get_name(self) -> str:
        return self._name

    def get_namespace(self) -> str:
        return self._namespace

    def get_fully_qualified_name(self) -> str:
        return _expand("~", self._namespace, self._name)

    def resolve_topic_name(self, name: str) -> str:
        return _expand(name, self._namespace, self._name)

    def get_logger(self) -> logging.Logger:
        return self._logger

    def get_clock(self) -> Clock:
        return Clock()

    def create_publisher(self, msg_type: type, topic: str, qos_profile: QoSProfile | int) -> Publisher:
        name = self.resolve_topic_name(topic)
        q = _qos(qos_profile).dds()
        return Publisher(self._participant.publisher(name, _type_name(msg_type), q), name)

    def create_subscription(self, msg_type: type, topic: str, callback: Callable, qos_profile: QoSProfile | int, *,
                            raw: bool = False) -> Subscription:
        name = self.resolve_topic_name(topic)
        q = _qos(qos_profile).dds()
        sub = Subscription(self._participant.subscriber(name, _type_name(msg_type), q), name, callback, raw)
        self._subs.append(sub)
        return sub

    def create_client(self, srv_type: _ServiceType, srv_name: str) -> Client:
        c = Client(self, srv_type, self.resolve_topic_name(srv_name))
        self._clients.append(c)
        return c

    def create_timer(self, timer_period_sec: float, callback: Callable[[], None]) -> Timer:
        t = Timer(timer_period_sec, callback)
        self._timers.append(t)
        return t

    def count_publishers(self, topic: str) -> int:
        return self._participant.count(self.resolve_topic_name(topic), publishers=True)

    def count_subscribers(self, topic: str) -> int:
        return self._participant.count(self.resolve_topic_name(topic), publishers=False)

    def destroy_node(self) -> None:
        self._subs.clear()
        self._clients.clear()
        self._timers.clear()

    def _work(self) -> int:
        """Runs what is ready (messages, replies, due timers); returns how many callbacks ran."""
        n = sum(s._take() for s in self._subs) + sum(c._poll() for c in self._clients)
        now = time.monotonic()
        for t in self._timers:
            if t._due(now):
                t._callback()
                n += 1
        return n


class _Participant(RosParticipant):
    def __init__(self):
        from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription

        super().__init__()
        # The graph as discovery reports it, from the start (rclpy's graph cache).
        self._graph = {True: BuiltinDataReader(self.dp, BuiltinTopicDcpsPublication), False: BuiltinDataReader(self.dp, BuiltinTopicDcpsSubscription)}

    def count(self, ros_name: str, publishers: bool) -> int:
        """Endpoints of other participants on the topic that discovery reports alive now."""
        from cyclonedds.core import InstanceState

        own = self.dp.guid
        alive = set()
        for e in self._graph[publishers].read(N=4096):
            if isinstance(e, InvalidSample) or e.sample_info.instance_state != InstanceState.Alive:
                continue
            if e.topic_name == "rt" + ros_name and e.participant_key != own:
                alive.add(e.key)
        return len(alive)


_initialised = False


def init(args: list[str] | None = None) -> None:
    global _initialised
    _initialised = True


def ok() -> bool:
    return _initialised


def shutdown() -> None:
    global _initialised
    _initialised = False


def create_node(node_name: str, *, namespace: str | None = None) -> Node:
    return Node(node_name, namespace=namespace)


def spin_once(node: Node, *, timeout_sec: float | None = None) -> None:
    """Runs what is ready, or waits up to ``timeout_sec`` (None: until something is) for it."""
    end = time.monotonic() + (timeout_sec if timeout_sec is not None else float("inf"))
    while True:
        if node._work() or time.monotonic() >= end:
            return
        time.sleep(0.005)


def spin(node: Node) -> None:
    while ok():
        spin_once(node, timeout_sec=0.1)


def spin_until_future_complete(node: Node, future: Future, timeout_sec: float | None = None) -> None:
    end = time.monotonic() + (timeout_sec if timeout_sec is not None else float("inf"))
    while not future.done() and time.monotonic() < end:
        spin_once(node, timeout_sec=min(0.05, max(0.0, end - time.monotonic())))
