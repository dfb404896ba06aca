"""A minimal ROS 2 participant on Cyclone DDS, named and encoded the way rmw does it."""
from __future__ import annotations

import os
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from .msgdefs import msg_type

XCDR1 = Policy.DataRepresentation(use_cdrv0_representation=True)


def qos(reliable: bool = True, transient_local: bool = False, depth: int | None = 10) -> Qos:
    """A Cyclone DDS QoS as rmw_cyclonedds makes it; ``depth=None`` keeps all."""
    return Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)) if reliable else Policy.Reliability.BestEffort,
        Policy.Durability.TransientLocal if transient_local else Policy.Durability.Volatile,
        Policy.History.KeepLast(depth) if depth is not None else Policy.History.KeepAll,
        XCDR1,
    )


SENSOR = qos(reliable=False, depth=5)
RELIABLE = qos()
LATCHED = qos(transient_local=True, depth=1)
SERVICES = qos()


class RosParticipant:
    """One DDS participant on ``ROS_DOMAIN_ID`` with ROS 2 topic naming."""

    def __init__(self, domain_id: int | None = None):
        self.dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")) if domain_id is None else domain_id)
        self._topics: dict[str, Topic] = {}

    def topic(self, dds_name: str, type_name: str, cls=None) -> Topic:
        if dds_name not in self._topics:
            self._topics[dds_name] = Topic(self.dp, dds_name, cls or msg_type(type_name), qos=RELIABLE)
        return self._topics[dds_name]

    def publisher(self, ros_name: str, type_name: str, q: Qos = RELIABLE) -> DataWriter:
        return DataWriter(self.dp, self.topic("rt" + ros_name, type_name), qos=q)

    def subscriber(self, ros_name: str, type_name: str, q: Qos = RELIABLE) -> DataReader:
        return DataReader(self.dp, self.topic("rt" + ros_name, type_name), qos=q)


def wait_matched(entity, timeout_s: float) -> bool:
    """Waits until a writer has a matched reader (or a reader a matched writer)."""
    get = getattr(entity, "get_matched_subscriptions", None) or entity.get_matched_publications
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if get():
            return True
        time.sleep(0.05)
    return False
