"""Multi-process DDS interop between the Rust runtime (ros2-client/RustDDS) and Cyclone DDS:
topics both ways, and the parameter services called by a Cyclone-style client."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, Proc, binary

PY = [sys.executable, "-m"]
ENV = {"PYTHONPATH": str(ROOT / "scripts")}


def py(*args, timeout=30):
    return subprocess.run(PY + list(args), capture_output=True, text=True, timeout=timeout, env={**os.environ, **ENV})


def test_rust_talker_to_cyclone_subscriber(isolated_net, tmp_path):
    talker = Proc([binary("talker"), "--ros-args", "-r", "__ns:=/drone1", "-p", "rate_hz:=20.0"], tmp_path=tmp_path, name="talker")
    try:
        r = py("plumetrack_ros.topic", "echo", "/drone1/chatter", "std_msgs/msg/String", "--count", "3", "--timeout", "20")
        assert r.returncode == 0, r.stderr + talker.text()
        msgs = [json.loads(line)["data"] for line in r.stdout.splitlines()]
        assert len(msgs) == 3 and all(m.startswith("hello ") for m in msgs), msgs
    finally:
        assert talker.stop() in (0, -2), talker.text()
    assert "panicked" not in talker.text()


def test_cyclone_publisher_to_rust_listener(isolated_net, tmp_path):
    listener = Proc([binary("listener"), "--ros-args", "-p", "max_count:=3"], tmp_path=tmp_path, name="listener")
    assert listener.wait_for("started", 10), listener.text()
    pub = subprocess.Popen(PY + ["plumetrack_ros.topic", "pub", "/chatter", "std_msgs/msg/String", '{"data": "from cyclone"}',
                                 "--rate", "10", "--count", "200"], env={**os.environ, **ENV})
    try:
        listener.p.wait(20)
    finally:
        pub.kill()
        pub.wait()
    assert listener.stop() == 0, listener.text()
    assert listener.text().count("I heard: [from cyclone]") == 3, listener.text()


@pytest.fixture
def cyclone_talker(isolated_net, tmp_path):
    t = Proc([binary("talker"), "--ros-args", "-r", "__ns:=/drone1", "-p", "rate_hz:=3", "--params-file",
              str(ROOT / "params" / "talker.yaml")], env={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, tmp_path=tmp_path, name="talker")
    assert t.wait_for("started", 10), t.text()
    yield t
    assert t.stop() in (0, -2), t.text()
    assert "panicked" not in t.text()


def test_params_from_a_cyclone_style_client(cyclone_talker):
    t = cyclone_talker
    assert "Cyclone service mapping" in t.text()
    assert "node /drone1/talker started" in t.text() and 'message="plume"' in t.text() and "rate_hz=3.0" in t.text()
    r = py("plumetrack_ros.params", "list", "/drone1/talker")
    assert r.returncode == 0, r.stderr
    names = r.stdout.split()
    assert names == ["diagnostics.period_s", "max_count", "message", "rate_hz", "use_sim_time"]
    r = py("plumetrack_ros.params", "get", "/drone1/talker", "rate_hz")
    assert r.stdout.strip() == "Parameter value is: 3.0", r.stdout + r.stderr
    r = py("plumetrack_ros.params", "get", "/drone1/talker", "diagnostics.period_s")
    assert r.stdout.strip() == "Parameter value is: 2.0", r.stdout + r.stderr
    r = py("plumetrack_ros.params", "set", "/drone1/talker", "rate_hz", "7.5")
    assert (r.returncode, r.stdout.strip()) == (0, "Set parameter successful"), r.stdout + r.stderr
    r = py("plumetrack_ros.params", "get", "/drone1/talker", "rate_hz")
    assert r.stdout.strip() == "Parameter value is: 7.5"
    assert t.wait_for("now rate_hz=7.5", 5), t.text()


def test_out_of_range_set_is_rejected(cyclone_talker):
    r = py("plumetrack_ros.params", "set", "/drone1/talker", "rate_hz", "1000")
    assert r.returncode == 1
    assert r.stdout.strip() == ("Setting parameter failed: set_parameters: parameter 'rate_hz': "
                                "expected a double in [0.1, 100], got 1000"), r.stdout
    r = py("plumetrack_ros.params", "set", "/drone1/talker", "rate_hz", "fast")
    assert "expected double, got string" in r.stdout
    r = py("plumetrack_ros.params", "get", "/drone1/talker", "rate_hz")
    assert r.stdout.strip() == "Parameter value is: 3.0"
    r = py("plumetrack_ros.params", "describe", "/drone1/talker", "rate_hz")
    assert "to_value: 100.0" in r.stdout and "messages per second" in r.stdout, r.stdout


def test_malformed_params_file_stops_the_node_with_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**/talker:\n  ros__parameters:\n    rate_hz: [1, x]\n")
    r = subprocess.run([binary("talker"), "--ros-args", "--params-file", str(bad)], capture_output=True, text=True, timeout=20)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert str(bad) in lines[0] and "'rate_hz'" in lines[0], lines[0]
    assert "panicked" not in r.stderr and "backtrace" not in r.stderr.lower()
    out_of_range = tmp_path / "range.yaml"
    out_of_range.write_text("/**/talker:\n  ros__parameters:\n    rate_hz: 500.0\n")
    r = subprocess.run([binary("talker"), "--ros-args", "--params-file", str(out_of_range)], capture_output=True, text=True, timeout=20)
    assert r.returncode == 2
    assert r.stderr.strip() == f"talker: error: talker: {out_of_range}: parameter 'rate_hz': expected a double in [0.1, 100], got 500"
    r = subprocess.run([binary("talker"), "--ros-args", "--bogus"], capture_output=True, text=True, timeout=20)
    assert r.returncode == 2 and "unknown ROS argument \"--bogus\"" in r.stderr


def test_sim_time_follows_standard_clock_topic(isolated_net, tmp_path):
    t = Proc([binary("talker"), "--ros-args", "-p", "use_sim_time:=true", "-p", "rate_hz:=20.0"], tmp_path=tmp_path, name="talker")
    clock = subprocess.Popen(PY + ["plumetrack_ros.topic", "pub", "/clock", "rosgraph_msgs/msg/Clock",
                                   '{"clock": {"sec": 4242, "nanosec": 500}}', "--qos", "sensor", "--rate", "20", "--count", "400"],
                             env={**os.environ, **ENV})
    try:
        assert t.wait_for("[INFO] [4242.000000500] [talker]: Publishing", 20), t.text()
        assert "sim time" in t.text()
    finally:
        clock.kill()
        clock.wait()
        assert t.stop() in (0, -2), t.text()


def topic_info(topic: str) -> str:
    r = py("plumetrack_ros.topic", "info", topic, "--verbose", "--wait", "3")
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_one_parameter_events_writer_per_node_and_clock_read_only_with_sim_time(isolated_net, tmp_path):
    """As a Cyclone peer sees the graph (`ros2 topic info -v`): each node has exactly one
    /parameter_events writer, with rclcpp's QoS (reliable, volatile), and a /clock reader of type
    rosgraph_msgs/msg/Clock only when it uses sim time (ros2-client's own writer and its /clock
    reader typed builtin_interfaces/msg/Time are switched off: vendor/README.md)."""
    wall = Proc([binary("talker"), "--ros-args", "-p", "rate_hz:=2.0"], tmp_path=tmp_path, name="wall")
    sim = Proc([binary("talker"), "--ros-args", "-r", "__node:=sim_talker", "-p", "use_sim_time:=true"], tmp_path=tmp_path, name="sim")
    try:
        assert wall.wait_for("started", 10) and sim.wait_for("started", 10), wall.text() + sim.text()
        events = topic_info("/parameter_events")
        assert events.startswith("Type: rcl_interfaces/msg/ParameterEvent\nPublisher count: 2\n"), events
        assert events.count("Reliability: RELIABLE") == 2 and events.count("Durability: VOLATILE") == 2, events
        clock = topic_info("/clock")
        assert clock.startswith("Type: rosgraph_msgs/msg/Clock\nPublisher count: 0\n"), clock
        assert "Subscription count: 1\n" in clock and "Reliability: BEST_EFFORT" in clock, clock
    finally:
        for p in (wall, sim):
            assert p.stop() in (0, -2), p.text()
