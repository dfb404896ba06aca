"""A Cyclone-style ROS 2 parameter client, and the ``param`` command (like ``ros2 param``).

It speaks rmw_cyclonedds's request/reply mapping: every request and reply starts with a
16-byte header (the client's 64-bit id and a 64-bit sequence number), followed by the
rcl_interfaces request or response, on ``rq/<node>/<service>Request`` and
``rr/<node>/<service>Reply``.

    python -m plumetrack_ros.params list /drone1/talker
    python -m plumetrack_ros.params get /drone1/talker rate_hz
    python -m plumetrack_ros.params set /drone1/talker rate_hz 7.5
    python -m plumetrack_ros.params describe /drone1/talker rate_hz
    python -m plumetrack_ros.params dump /drone1/talker
"""
from __future__ import annotations

import argparse
import random
import sys
import time

import yaml
from cyclonedds.idl import make_idl_struct, types
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from .dds import SERVICES, RosParticipant, wait_matched
from .msgdefs import dds_type_name, field_annotations, from_json, msg_type, to_json

NOT_SET, BOOL, INTEGER, DOUBLE, STRING, BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY = range(10)


def _wrapper(half_type: str):
    ann = {"client_guid": types.uint64, "sequence_number": types.int64}
    ann.update(field_annotations(half_type))
    return make_idl_struct("Cyclone_" + half_type.replace("/", "_"), dds_type_name(half_type), ann)


def to_param_value(v) -> dict:
    m = {"type": NOT_SET, "bool_value": False, "integer_value": 0, "double_value": 0.0, "string_value": "",
         "byte_array_value": [], "bool_array_value": [], "integer_array_value": [], "double_array_value": [],
         "string_array_value": []}
    if isinstance(v, bool):
        m.update(type=BOOL, bool_value=v)
    elif isinstance(v, int):
        m.update(type=INTEGER, integer_value=v)
    elif isinstance(v, float):
        m.update(type=DOUBLE, double_value=v)
    elif isinstance(v, str):
        m.update(type=STRING, string_value=v)
    elif isinstance(v, list) and all(isinstance(x, bool) for x in v):
        m.update(type=BOOL_ARRAY, bool_array_value=v)
    elif isinstance(v, list) and all(isinstance(x, int) for x in v):
        m.update(type=INTEGER_ARRAY, integer_array_value=v)
    elif isinstance(v, list) and all(isinstance(x, (int, float)) for x in v):
        m.update(type=DOUBLE_ARRAY, double_array_value=[float(x) for x in v])
    elif isinstance(v, list) and all(isinstance(x, str) for x in v):
        m.update(type=STRING_ARRAY, string_array_value=v)
    else:
        raise ValueError(f"cannot send {v!r} as a parameter value")
    return m


def from_param_value(m: dict):
    return {
        NOT_SET: None, BOOL: m["bool_value"], INTEGER: m["integer_value"], DOUBLE: m["double_value"],
        STRING: m["string_value"], BYTE_ARRAY: list(m["byte_array_value"]), BOOL_ARRAY: list(m["bool_array_value"]),
        INTEGER_ARRAY: list(m["integer_array_value"]), DOUBLE_ARRAY: list(m["double_array_value"]),
        STRING_ARRAY: list(m["string_array_value"]),
    }.get(m["type"])


class ServiceClient:
    """One Cyclone-mapping client of service ``name`` (absolute) of type ``pkg/srv/Name``."""

    def __init__(self, part: RosParticipant, name: str, srv_type: str):
        self.srv_type = srv_type
        self.req_cls = _wrapper(srv_type + "_Request")
        self.resp_cls = _wrapper(srv_type + "_Response")
        self.writer = DataWriter(part.dp, Topic(part.dp, f"rq{name}Request", self.req_cls, qos=SERVICES), qos=SERVICES)
        self.reader = DataReader(part.dp, Topic(part.dp, f"rr{name}Reply", self.resp_cls, qos=SERVICES), qos=SERVICES)
        self.guid = random.getrandbits(63)
        self.seq = 0
        self.name = name
        self._pending: dict[int, tuple[object, float]] = {}  # sequence number → (sample, next resend)

    #: Matching is not symmetric: our writer and reader can match the service before its reply
    #: writer has matched our reader, and a reply sent then is lost (volatile). So the same
    #: request (same sequence number) is sent again at this period until a reply arrives. The
    #: parameter requests are idempotent, and only the first reply is taken.
    RESEND_S = 1.0

    def request_sample(self, request) -> tuple[int, object]:
        """The next sequence number and the request sample carrying ``request`` (a message of
        the request type) under this client's header."""
        self.seq += 1
        fields = {k: getattr(request, k) for k in request.__annotations__}
        return self.seq, self.req_cls(client_guid=self.guid, sequence_number=self.seq, **fields)

    def response_of(self, reply):
        """The response message inside a reply sample."""
        cls = msg_type(self.srv_type + "_Response")
        return cls(**{k: getattr(reply, k) for k in cls.__annotations__})

    def send(self, request) -> int:
        """Sends ``request`` (a request message) and returns its sequence number; :meth:`poll`
        sends it again every ``RESEND_S`` until its reply comes."""
        seq, sample = self.request_sample(request)
        self.writer.write(sample)
        self._pending[seq] = (sample, time.monotonic() + self.RESEND_S)
        return seq

    def poll(self) -> dict[int, object]:
        """The replies that came to requests sent with :meth:`send` (sequence number → response
        message); the others that are due are sent again."""
        got = {}
        for r in self.reader.take(N=16):
            if r.client_guid == self.guid and r.sequence_number in self._pending:
                del self._pending[r.sequence_number]
                got[r.sequence_number] = self.response_of(r)
        now = time.monotonic()
        for seq, (sample, resend_at) in self._pending.items():
            if now >= resend_at:
                self.writer.write(sample)
                self._pending[seq] = (sample, now + self.RESEND_S)
        return got

    def forget(self, seq: int) -> None:
        """Stops resending request ``seq`` (its caller gave up on it): a late reply is ignored."""
        self._pending.pop(seq, None)

    def call(self, request: dict, timeout_s: float = 10.0) -> dict:
        if not (wait_matched(self.writer, timeout_s) and wait_matched(self.reader, timeout_s)):
            raise TimeoutError(f"service {self.name} not available")
        seq = self.send(from_json(self.srv_type + "_Request", request))
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            got = self.poll()
            if seq in got:
                return to_json(self.srv_type + "_Response", got[seq])
            time.sleep(0.01)
        self.forget(seq)
        raise TimeoutError(f"no reply from {self.name} within {timeout_s} s")


class ParamClient:
    """The six parameter services of one node."""

    SERVICES = {
        "list": ("list_parameters", "rcl_interfaces/srv/ListParameters"),
        "get": ("get_parameters", "rcl_interfaces/srv/GetParameters"),
        "set": ("set_parameters", "rcl_interfaces/srv/SetParameters"),
        "describe": ("describe_parameters", "rcl_interfaces/srv/DescribeParameters"),
    }

    def __init__(self, node: str, part: RosParticipant | None = None):
        self.part = part or RosParticipant()
        self.node = node if node.startswith("/") else "/" + node
        self._clients: dict[str, ServiceClient] = {}

    def _client(self, key: str) -> ServiceClient:
        if key not in self._clients:
            short, ty = self.SERVICES[key]
            self._clients[key] = ServiceClient(self.part, f"{self.node}/{short}", ty)
        return self._clients[key]

    def list(self) -> list[str]:
        return self._client("list").call({"prefixes": [], "depth": 0})["result"]["names"]

    def get(self, names: list[str]) -> list:
        return [from_param_value(v) for v in self._client("get").call({"names": names})["values"]]

    def set(self, values: dict) -> list[tuple[bool, str]]:
        params = [{"name": k, "value": to_param_value(v)} for k, v in values.items()]
        return [(r["successful"], r["reason"]) for r in self._client("set").call({"parameters": params})["results"]]

    def describe(self, names: list[str]) -> list[dict]:
        return self._client("describe").call({"names": names})["descriptors"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="params", description="ROS 2 parameters of a node, over Cyclone DDS")
    ap.add_argument("verb", choices=["list", "get", "set", "describe", "dump"])
    ap.add_argument("node")
    ap.add_argument("name", nargs="?")
    ap.add_argument("value", nargs="?", help="YAML-typed, as with ros2 param set")
    ap.add_argument("--timeout", type=float, default=10.0)
    a = ap.parse_args(argv)
    c = ParamClient(a.node)
    try:
        if a.verb == "list":
            for n in c.list():
                print(f"  {n}")
        elif a.verb == "dump":
            names = c.list()
            values = dict(zip(names, c.get(names)))
            print(yaml.safe_dump({a.node: {"ros__parameters": values}}, sort_keys=True), end="")
        elif a.name is None:
            ap.error(f"{a.verb} needs a parameter name")
        elif a.verb == "get":
            v = c.get([a.name])[0]
            if v is None:
                print(f"Parameter not set: {a.name}")
                return 1
            print(f"Parameter value is: {v}")
        elif a.verb == "describe":
            d = c.describe([a.name])[0]
            print(yaml.safe_dump(d, sort_keys=False), end="")
        elif a.verb == "set":
            if a.value is None:
                ap.error("set needs a value")
            ok, reason = c.set({a.name: yaml.safe_load(a.value)})[0]
            if not ok:
                print(f"Setting parameter failed: {reason}")
                return 1
            print("Set parameter successful")
    except TimeoutError as e:
        print(f"params: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
