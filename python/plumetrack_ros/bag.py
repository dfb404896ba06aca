"""ROS 2 bags in MCAP, as ``ros2 bag record`` / ``play`` / ``info`` write and read them
(rosbag2's ``mcap`` storage: a directory with ``metadata.yaml`` and ``<name>_0.mcap``; channels
with message encoding ``cdr``, schemas ``ros2msg`` with the full definitions; readable by
``rosbags``, ``mcap-ros2-support``, Foxglove and ``ros2 bag``).

    python -m plumetrack_ros.bag record runs/b /smoke/mask /smoke/segment /mavros/state --duration 30
    python -m plumetrack_ros.bag play runs/b [--clock] [--rate 1.0] [--topics /smoke/segment ...]
    python -m plumetrack_ros.bag info runs/b
    python -m plumetrack_ros.bag filter runs/b runs/masks /smoke/mask /smoke/segment [--start 2 --duration 5]

``record`` writes zstd-compressed chunks (``--compression none`` for plain ones), finds each topic's type and QoS on the graph (DDS discovery) and subscribes with a QoS
that matches the publisher (reliable or best effort, transient local for latched topics); each
message is stored with its receive time (``log_time``, ns since the epoch) and its header stamp
as ``publish_time`` where it has one. It stops after ``--duration`` or on SIGINT/SIGTERM and
then writes ``metadata.yaml``. ``play`` republishes every message at its recorded time offset
(scaled by ``--rate``) with the recorded QoS; with ``--clock`` it also publishes
``/clock`` (rosgraph_msgs/Clock) at ``--clock-hz``, carrying the bag's time, for nodes with
``use_sim_time:=true``. Over Cyclone DDS with ROS 2 naming; run inside scripts/netns.sh here.
"""
from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

import yaml

from cyclonedds.sub import InvalidSample

from .dds import RosParticipant, qos
from .msgdefs import full_definition, msg_type, ros_type_name

#: rosbag2 metadata version written (Humble's); readers accept it and newer.
METADATA_VERSION = 5
#: Depth of the recorder's readers: a burst of this many samples per topic between two polls is kept.
READER_DEPTH = 100


def _qos_profile(reliable: bool, transient_local: bool) -> str:
    """offered_qos_profiles as rosbag2 writes it (YAML list), for tools that read it back."""
    return yaml.safe_dump([{
        "history": 3, "depth": 0, "reliability": 1 if reliable else 2, "durability": 1 if transient_local else 2,
        "deadline": {"sec": 2147483647, "nsec": 4294967295}, "lifespan": {"sec": 2147483647, "nsec": 4294967295},
        "liveliness": 1, "liveliness_lease_duration": {"sec": 2147483647, "nsec": 4294967295},
        "avoid_ros_namespace_conventions": False}], sort_keys=False)


def discover(part: RosParticipant, topics: list[str], timeout_s: float) -> dict[str, tuple[str, bool, bool]]:
    """topic → (ROS type, reliable, transient local) of the publishers seen within timeout_s."""
    from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
    from cyclonedds.core import Policy

    reader = BuiltinDataReader(part.dp, BuiltinTopicDcpsPublication)
    found: dict[str, tuple[str, bool, bool]] = {}
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and len(found) < len(topics):
        for pub in reader.take(N=256):
            if isinstance(pub, InvalidSample):
                continue
            name = "/" + pub.topic_name[3:] if pub.topic_name.startswith("rt/") else None
            if name not in topics or name in found:
                continue
            t = ros_type_name(pub.type_name)
            if t is None:
                continue
            q = pub.qos
            reliable = Policy.Reliability in q and isinstance(q[Policy.Reliability], Policy.Reliability.Reliable)
            latched = Policy.Durability in q and q[Policy.Durability] == Policy.Durability.TransientLocal
            found[name] = (t, reliable, latched)
        time.sleep(0.05)
    return found


def record(out: Path, topics: list[str], duration_s: float, discovery_s: float, compression: str = "zstd") -> int:
    from mcap.writer import CompressionType, Writer

    if out.exists() and any(out.iterdir()):
        print(f"bag: {out} exists and is not empty", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    part = RosParticipant()
    found = discover(part, topics, discovery_s)
    missing = [t for t in topics if t not in found]
    if missing:
        print(f"bag: no publisher of {', '.join(missing)} within {discovery_s:.0f} s", file=sys.stderr)
        return 1
    mcap_path = out / f"{out.name}_0.mcap"
    f = open(mcap_path, "wb")
    w = Writer(f, compression=CompressionType.ZSTD if compression == "zstd" else CompressionType.NONE)
    w.start(profile="ros2", library="plumetrack_ros.bag")
    chans = {}
    for name in topics:
        t, reliable, latched = found[name]
        schema = w.register_schema(name=t, encoding="ros2msg", data=full_definition(t).encode())
        cid = w.register_channel(topic=name, message_encoding="cdr", schema_id=schema,
                                 metadata={"offered_qos_profiles": _qos_profile(reliable, latched)})
        reader = part.subscriber(name, t, qos(reliable=reliable, transient_local=latched, depth=READER_DEPTH))
        chans[name] = (cid, reader, t)
        print(f"bag: recording {name} [{t}]{' reliable' if reliable else ''}{' latched' if latched else ''}", flush=True)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    counts = {n: 0 for n in topics}
    first = last = None
    seq = 0
    end = time.monotonic() + duration_s if duration_s > 0 else float("inf")
    while not stop and time.monotonic() < end:
        for name, (cid, reader, _) in chans.items():
            for s in reader.take(N=READER_DEPTH):
                if isinstance(s, InvalidSample):
                    continue  # a publisher went away: an instance-state change, no data
                now = time.time_ns()
                header = getattr(s, "header", None)
                stamp = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec if header is not None else now
                seq += 1
                w.add_message(channel_id=cid, log_time=now, publish_time=stamp, data=s.serialize(use_version_2=False), sequence=seq)
                counts[name] += 1
                first = now if first is None else first
                last = now
        time.sleep(0.002)
    w.finish()
    f.close()
    write_metadata(out, mcap_path.name, {n: (found[n], counts[n]) for n in topics}, first, last)
    total = sum(counts.values())
    print(f"bag: {total} messages in {out} ({', '.join(f'{n} {c}' for n, c in counts.items())})")
    return 0


def write_metadata(out: Path, mcap_name: str, topics: dict[str, tuple[tuple[str, bool, bool], int]], first: int | None, last: int | None) -> None:
    """rosbag2's metadata.yaml for one MCAP file; topics: name → ((type, reliable, latched), count)."""
    total = sum(c for _, c in topics.values())
    span = (last - first) if total else 0
    start = first if total else 0
    meta = {"rosbag2_bagfile_information": {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": span},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [{
            "topic_metadata": {"name": n, "type": t, "serialization_format": "cdr", "offered_qos_profiles": _qos_profile(rel, lat)},
            "message_count": c} for n, ((t, rel, lat), c) in topics.items()],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [mcap_name],
        "files": [{"path": mcap_name, "starting_time": {"nanoseconds_since_epoch": start}, "duration": {"nanoseconds": span}, "message_count": total}],
    }}
    (out / "metadata.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))


def filter_bag(src: Path, out: Path, topics: list[str], start_s: float, duration_s: float) -> int:
    """A new bag with `topics` of `src` only, from `start_s` into it, `duration_s` long (0: to the end)."""
    from mcap.writer import CompressionType, Writer

    msgs = read(src, topics)
    if not msgs:
        print(f"bag: none of {', '.join(topics)} in {src}", file=sys.stderr)
        return 1
    t0 = msgs[0][2] + int(start_s * 1e9)
    t1 = t0 + int(duration_s * 1e9) if duration_s > 0 else None
    msgs = [m for m in msgs if m[2] >= t0 and (t1 is None or m[2] <= t1)]
    out.mkdir(parents=True, exist_ok=False)
    mcap_path = out / f"{out.name}_0.mcap"
    with open(mcap_path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="plumetrack_ros.bag")
        info: dict[str, tuple[tuple[str, bool, bool], int]] = {}
        chans = {}
        for topic, t, log_ns, data, (reliable, latched) in msgs:
            if topic not in chans:
                schema = w.register_schema(name=t, encoding="ros2msg", data=full_definition(t).encode())
                chans[topic] = w.register_channel(topic=topic, message_encoding="cdr", schema_id=schema,
                                                  metadata={"offered_qos_profiles": _qos_profile(reliable, latched)})
                info[topic] = ((t, reliable, latched), 0)
            w.add_message(channel_id=chans[topic], log_time=log_ns, publish_time=log_ns, data=data, sequence=sum(c for _, c in info.values()) + 1)
            info[topic] = (info[topic][0], info[topic][1] + 1)
        w.finish()
    write_metadata(out, mcap_path.name, {t: info[t] for t in topics if t in info}, msgs[0][2] if msgs else None, msgs[-1][2] if msgs else None)
    print(f"bag: {len(msgs)} messages of {src} in {out}")
    return 0


def read(bag: Path, topics: list[str] | None = None):
    """(topic, ROS type, log_time ns, CDR bytes with encapsulation header, qos (reliable, latched))
    of every message of the bag, in log-time order."""
    from mcap.reader import make_reader

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    if meta["storage_identifier"] != "mcap":
        raise ValueError(f"{bag}: storage {meta['storage_identifier']!r}, not mcap")
    out = []
    for rel in meta["relative_file_paths"]:
        with open(bag / Path(rel).name, "rb") as f:
            for schema, channel, message in make_reader(f).iter_messages(topics=topics, log_time_order=True):
                q = yaml.safe_load(channel.metadata.get("offered_qos_profiles", "") or "[]") or [{}]
                out.append((channel.topic, schema.name, message.log_time, message.data,
                            (q[0].get("reliability", 1) == 1, q[0].get("durability", 2) == 1)))
    out.sort(key=lambda m: m[2])
    return out


def play(bag: Path, rate: float, clock: bool, clock_hz: float, topics: list[str] | None, start_delay_s: float) -> int:
    from .msgdefs import from_json

    msgs = read(bag, topics)
    if not msgs:
        print(f"bag: nothing to play in {bag}", file=sys.stderr)
        return 1
    part = RosParticipant()
    writers = {}
    for topic, t, _, _, (reliable, latched) in msgs:
        if topic not in writers:
            writers[topic] = (part.publisher(topic, t, qos(reliable=reliable, transient_local=latched, depth=READER_DEPTH)), msg_type(t))
    clock_w = part.publisher("/clock", "rosgraph_msgs/msg/Clock", qos(reliable=False, depth=1)) if clock else None
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    t0 = msgs[0][2]
    time.sleep(start_delay_s)
    start = time.monotonic()
    next_clock = 0.0

    def publish_clock(bag_ns: int) -> None:
        clock_w.write(from_json("rosgraph_msgs/msg/Clock", {"clock": {"sec": bag_ns // 1_000_000_000, "nanosec": bag_ns % 1_000_000_000}}))

    for topic, _, log_ns, data, _ in msgs:
        due = (log_ns - t0) / 1e9 / rate
        while not stop:
            now = time.monotonic() - start
            if clock_w is not None and now >= next_clock:
                publish_clock(t0 + int(now * rate * 1e9))
                next_clock += 1.0 / clock_hz
            if now >= due:
                break
            time.sleep(min(due - now, 1.0 / clock_hz if clock_w is not None else 0.01, 0.01))
        if stop:
            break
        if clock_w is not None:
            # The bag time now, never behind this message's log time (and never going back).
            publish_clock(max(log_ns, t0 + int((time.monotonic() - start) * rate * 1e9)))
        w, cls = writers[topic]
        w.write(cls.deserialize(data))
    print(f"bag: played {len(msgs)} messages from {bag}")
    return 0


def info(bag: Path) -> int:
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    print(f"Files: {', '.join(meta['relative_file_paths'])}\nStorage id: {meta['storage_identifier']}\n"
          f"Duration: {meta['duration']['nanoseconds'] / 1e9:.3f}s\nMessages: {meta['message_count']}")
    for t in meta["topics_with_message_count"]:
        m = t["topic_metadata"]
        print(f"Topic: {m['name']} | Type: {m['type']} | Count: {t['message_count']} | Serialization Format: {m['serialization_format']}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bag", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="verb", required=True)
    r = sub.add_parser("record")
    r.add_argument("out", type=Path)
    r.add_argument("topics", nargs="+")
    r.add_argument("--duration", type=float, default=0.0, help="seconds (0: until SIGINT/SIGTERM)")
    r.add_argument("--discovery", type=float, default=20.0, help="seconds to wait for every topic's publisher")
    r.add_argument("--compression", choices=["zstd", "none"], default="zstd", help="MCAP chunk compression (rosbag2's default preset: zstd)")
    p = sub.add_parser("play")
    p.add_argument("bag", type=Path)
    p.add_argument("--rate", type=float, default=1.0)
    p.add_argument("--clock", action="store_true", help="publish /clock with the bag's time")
    p.add_argument("--clock-hz", type=float, default=100.0)
    p.add_argument("--topics", nargs="*")
    p.add_argument("--delay", type=float, default=1.0, help="seconds to wait after creating the publishers (discovery)")
    fl = sub.add_parser("filter", help="copy some topics (and a time window) of a bag into a new one")
    fl.add_argument("bag", type=Path)
    fl.add_argument("out", type=Path)
    fl.add_argument("topics", nargs="+")
    fl.add_argument("--start", type=float, default=0.0, help="seconds into the bag")
    fl.add_argument("--duration", type=float, default=0.0, help="seconds (0: to the end)")
    i = sub.add_parser("info")
    i.add_argument("bag", type=Path)
    a = ap.parse_args(argv)
    if a.verb == "record":
        return record(a.out, a.topics, a.duration, a.discovery, a.compression)
    if a.verb == "play":
        if a.rate <= 0:
            ap.error("--rate must be > 0")
        return play(a.bag, a.rate, a.clock, a.clock_hz, a.topics or None, a.delay)
    if a.verb == "filter":
        return filter_bag(a.bag, a.out, a.topics, a.start, a.duration)
    return info(a.bag)


if __name__ == "__main__":
    sys.exit(main())
