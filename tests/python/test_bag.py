"""plumetrack_ros.bag against a real node in the private network namespace: a rosbag2 MCAP bag
recorded from the talker (/chatter reliable, /rosout latched) is read back by the rosbags and
mcap-ros2-support packages with the same values, its schemas are our full definitions; playing
it republishes the same messages with the recorded spacing, and /clock with the bag's time."""
import subprocess
import sys
import time

import yaml
from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader

from conftest import ROOT, Proc, binary
from plumetrack_ros.dds import RELIABLE, RosParticipant, qos, wait_matched
from plumetrack_ros.msgdefs import full_definition, to_json

BAG = [sys.executable, "-m", "plumetrack_ros.bag"]
ENV = {"PYTHONPATH": str(ROOT / "scripts")}


def bag(*args, timeout=60):
    import os
    return subprocess.run([*BAG, *map(str, args)], capture_output=True, text=True, timeout=timeout, env={**os.environ, **ENV})


def test_record_read_back_and_play(isolated_net, tmp_path):
    talker = Proc([binary("talker"), "--ros-args", "-p", "rate_hz:=20.0"], tmp_path=tmp_path, name="talker")
    try:
        r = bag("record", tmp_path / "b", "/chatter", "/rosout", "--duration", "2.5")
    finally:
        talker.stop()
    assert r.returncode == 0, r.stderr + r.stdout
    assert "/chatter [std_msgs/msg/String] reliable" in r.stdout and "/rosout [rcl_interfaces/msg/Log] reliable latched" in r.stdout
    meta = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert 40 <= counts["/chatter"] <= 55 and counts["/rosout"] >= 1, counts
    assert meta["message_count"] == sum(counts.values())

    with AnyReader([tmp_path / "b"]) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == counts
        assert {c.topic: c.msgtype for c in reader.connections} == {"/chatter": "std_msgs/msg/String", "/rosout": "rcl_interfaces/msg/Log"}
        chatter = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages() if c.topic == "/chatter"]
        times = [t for c, t, _ in reader.messages() if c.topic == "/chatter"]
    assert len(chatter) == counts["/chatter"] and all(d.startswith("hello") for d in chatter), chatter[:3]
    decoded = [m for m in read_ros2_messages(str(tmp_path / "b" / "b_0.mcap"))]
    assert [m.ros_msg.data for m in decoded if m.channel.topic == "/chatter"] == chatter
    schemas = {m.channel.topic: m.schema for m in decoded}
    assert schemas["/rosout"].encoding == "ros2msg" and schemas["/rosout"].data.decode() == full_definition("rcl_interfaces/msg/Log")
    assert all(m.channel.message_encoding == "cdr" for m in decoded)

    part = RosParticipant()
    sub = part.subscriber("/chatter", "std_msgs/msg/String", RELIABLE)
    clock = part.subscriber("/clock", "rosgraph_msgs/msg/Clock", qos(reliable=False, depth=50))
    player = subprocess.Popen([*BAG, "play", str(tmp_path / "b"), "--clock", "--delay", "2.0"], env={**__import__("os").environ, **ENV},
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert wait_matched(sub, 10) and wait_matched(clock, 10)
    got, clocks = [], []
    end = time.monotonic() + 15
    while time.monotonic() < end and len(got) < len(chatter):
        got += [(time.monotonic(), to_json("std_msgs/msg/String", s)["data"]) for s in sub.take(N=64)]
        clocks += [to_json("rosgraph_msgs/msg/Clock", c)["clock"] for c in clock.take(N=64)]
        time.sleep(0.005)
    out, _ = player.communicate(timeout=20)
    assert player.returncode == 0, out
    assert [d for _, d in got] == chatter
    gaps = sorted(b[0] - a[0] for a, b in zip(got, got[1:]))
    rec = sorted((b - a) / 1e9 for a, b in zip(times, times[1:]))
    assert abs(gaps[len(gaps) // 2] - rec[len(rec) // 2]) < 0.02, (gaps[len(gaps) // 2], rec[len(rec) // 2])
    ns = [c["sec"] * 10**9 + c["nanosec"] for c in clocks]
    assert len(ns) > 50 and ns == sorted(ns), ns[:5]
    first, span = meta["starting_time"]["nanoseconds_since_epoch"], meta["duration"]["nanoseconds"]
    assert ns[0] >= first and ns[-1] <= first + span + 50_000_000, (ns[0] - first, ns[-1] - first - span)


def test_record_without_a_publisher_says_which(isolated_net, tmp_path):
    r = bag("record", tmp_path / "b", "/nobody/here", "--discovery", "1.0")
    assert r.returncode == 1 and "no publisher of /nobody/here" in r.stderr, r.stderr
