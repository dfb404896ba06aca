"""The ground station package (python/plumetrack_ros): its graph is the Rust side's export, its
rclpy stand-in encodes byte-exact as the Rust crates do, and the ``plumetrack`` command reads and
steers a running simulated mission in the private network namespace (status, echo, call)."""
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, binary
from plumetrack_ros import names
from plumetrack_ros.cli import parse_request
from plumetrack_ros.msgdefs import cdr_payload
from plumetrack_ros.params import ServiceClient
from test_mission_faults import graph  # noqa: F401  (the fixture)
from plumetrack_ros.ros import BACKEND, from_dict, get_message, get_service, to_dict

#: The console script setup installs (pip install -e python), next to the venv's python.
PLUMETRACK = [str(Path(sys.executable).parent / "plumetrack")]


def test_the_plumetrack_command_is_installed():
    r = subprocess.run([*PLUMETRACK, "--help"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0 and "plumetrack status" in r.stdout, r.stdout + r.stderr


def test_graph_json_is_what_the_rust_side_exports():
    out = subprocess.run([binary("plume_graph")], check=True, capture_output=True, text=True).stdout
    assert json.loads(out) == json.loads(names.GRAPH_FILE.read_text()), \
        f"{names.GRAPH_FILE} is out of date: regenerate it with target/release/plume_graph > {names.GRAPH_FILE.relative_to(ROOT)}"
    assert names.topic("SUPERVISOR_STATE", "/drone1") == ("/drone1/supervisor/state", "plume_msgs/msg/MissionState")
    assert names.topic("MAVROS_STATE", "/drone1")[0] == "/drone1/mavros/state", "MAVROS's names are relative, as MAVROS's"
    assert names.topic("MAVROS_STATE")[0] == "/mavros/state"
    assert names.topic("DIAGNOSTICS", "/drone1")[0] == "/diagnostics", "absolute names stay"
    assert names.QOS[names.TOPICS["SUPERVISOR_STATE"]["qos"]]["durability"] == "transient_local"


def graph_types() -> list[str]:
    types = {t["type"] for t in names.TOPICS.values()}
    for s in names.SERVICES.values():
        types |= {s["type"] + "_Request", s["type"] + "_Response"}
    return sorted(types)


SAMPLES = [json.loads(line) for line in subprocess.run([binary("plume_cdr"), "samples", "0", "3"], check=True, capture_output=True,
                                                       text=True).stdout.splitlines()]


@pytest.mark.parametrize("type_name", graph_types())
def test_the_stand_in_encodes_every_graph_type_as_the_rust_crates(type_name):
    assert BACKEND == "cyclonedds", "rclpy is not installable here: the stand-in is what runs"
    mine = [s for s in SAMPLES if s["type"] == type_name]
    assert mine, f"{type_name} is not a type of the Rust crates"
    cls = get_message(type_name)
    for s in mine:
        msg = from_dict(cls, s["value"])
        assert cdr_payload(msg).hex() == s["cdr_hex"], f"{type_name} seed {s['seed']}"
        back = cls.deserialize(b"\x00\x01\x00\x00" + bytes.fromhex(s["cdr_hex"]))
        assert json.loads(json.dumps(to_dict(back), default=list)) == s["value"]


def test_the_stand_in_has_rclpys_defaults_constants_and_service_classes():
    assert get_message("geometry_msgs/msg/Quaternion")().w == 1.0, "the .msg default (float64 w 1)"
    state = get_message("plume_msgs/msg/MissionState")
    assert state().phase_name == "" and state().header.stamp.sec == 0
    assert state.PHASE_IDLE == 0 and isinstance(state.PHASE_DONE, int)
    trig = get_service("std_srvs/srv/Trigger")
    assert to_dict(trig.Response(success=True, message="ok")) == {"success": True, "message": "ok"}
    with pytest.raises(ValueError, match="no field nope"):
        from_dict(state, {"nope": 1})
    assert to_dict(from_dict(state, {"header": {"frame_id": "f"}}))["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "f"}


def test_requests_from_the_command_line():
    assert parse_request("SRV_CONTROLLER_SELECT", ["pid"]) == {"controller": "pid"}
    assert parse_request("SRV_MAVROS_ARMING", ["true"]) == {"value": True}
    assert parse_request("SRV_MAVROS_SET_MODE", ['{"custom_mode": "GUIDED"}']) == {"custom_mode": "GUIDED"}
    assert parse_request(None, ["base_mode:=0", "custom_mode:=LOITER"]) == {"base_mode": 0, "custom_mode": "LOITER"}
    assert parse_request("SRV_SUPERVISOR_START", []) == {}
    with pytest.raises(SystemExit, match="JSON"):
        parse_request("SRV_SUPERVISOR_START", ["now"])


def test_status_names_what_did_not_come_under_the_drones_namespace():
    from plumetrack_ros.status import format_summary

    nothing = {"link": None, "battery": None, "mission": None, "controller": None, "position_m": None, "nodes": {},
               "perception": {"segment_rate_hz": 0.0, "stale": True}}
    text = format_summary({**nothing, "namespace": "/drone1"})
    for line in ("link:        no /drone1/mavros/state", "battery:     no /drone1/mavros/battery",
                 "mission:     no /drone1/supervisor/state", "controller:  no /drone1/controller/action",
                 "perception:  /drone1/smoke/segment 0.0 Hz (stale)", "nodes:       no /diagnostics"):
        assert line in text, text
    text = format_summary({**nothing, "namespace": "/"})
    assert "link:        no /mavros/state" in text and "mission:     no /supervisor/state" in text, text


def test_a_namespace_is_taken_as_ros_2_takes_it():
    from plumetrack_ros import names

    for given in ("drone1", "/drone1", "/drone1/", "drone1/"):
        assert names.namespace(given) == "/drone1", given
        assert names.resolve("mavros/state", given) == "/drone1/mavros/state", given
    assert names.namespace("") == names.namespace("/") == "" and names.resolve("supervisor/state", "/") == "/supervisor/state"
    assert names.resolve("/diagnostics", "drone1") == "/diagnostics"
    assert names.namespace("fleet/drone_2") == "/fleet/drone_2"
    for bad, token in (("/1drone", "1drone"), ("/drone 1", "drone 1"), ("/a//b", ""), ("drone-1", "drone-1")):
        with pytest.raises(ValueError, match=f"{token!r} is not a name"):
            names.namespace(bad)
    r = plumetrack("--ns", "drone-1", "status", timeout=30)
    assert r.returncode == 2 and "argument --ns: namespace 'drone-1': 'drone-1' is not a name" in r.stderr, r.stderr
    r = subprocess.run([*PLUMETRACK, "mission", "--ns", "/a//b", "start"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "argument --ns" in r.stderr, r.stderr


def plumetrack(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([*PLUMETRACK, *args], capture_output=True, text=True, timeout=timeout)


def test_status_echo_and_calls_against_the_simulated_mission(graph):
    g = graph  # the simulated mission, tracking in GUIDED (test_mission_faults.graph)
    r = plumetrack("status", "--json", "--wait", "4")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["link"] == {"connected": True, "mode": "GUIDED", "armed": True, "stale": False}, s["link"]
    assert s["mission"]["phase"] in ("TRACKING", "SMOKE_LOST") and s["mission"]["controller"] == "pid", s["mission"]
    assert s["controller"]["name"] == "pid" and not s["controller"]["stale"], s["controller"]
    assert s["perception"]["segment_rate_hz"] > 5.0, s["perception"]
    assert s["battery"] is not None and 0 < s["battery"]["percentage"] <= 100, s["battery"]
    alive = {n for n, d in s["nodes"].items() if d["alive"]}
    for node in ("/mavlink_bridge", "/plume_controller", "/mission_supervisor", "/smoke_perception"):
        assert node in alive, (node, s["nodes"])
    text = plumetrack("status", "--wait", "2").stdout
    assert "connected, mode GUIDED, armed" in text and "controller:  pid" in text, text

    r = plumetrack("call", "controller/select", "pid")
    assert r.returncode == 0 and json.loads(r.stdout)["success"] is True, (r.stdout, r.stderr)
    r = plumetrack("call", "controller/select", "mpc")
    assert r.returncode == 1 and json.loads(r.stdout)["active"] == "pid" and "unknown controller" in r.stdout, r.stdout
    r = plumetrack("call", "supervisor/abort")
    assert r.returncode == 0, (r.stdout, r.stderr)
    phase, reason, _, _ = g.wait_phase(["DONE"], 5)
    assert "abort" in reason, reason
    r = plumetrack("echo", "supervisor/state", "--count", "1", "--timeout", "10")
    assert r.returncode == 0 and json.loads(r.stdout.splitlines()[0])["phase_name"] == "DONE", (r.stdout, r.stderr)
    # A Cyclone client sends a request again until it hears the reply: the same request id
    # twice is answered twice but acted on once (abort from TRACKING ends in DONE, not IDLE).
    wire = ServiceClient(g.part, "/supervisor/start", "std_srvs/srv/Trigger")
    assert wire.call({})["success"]
    g.wait_phase(["TRACKING", "SMOKE_LOST"], 10)
    wire = ServiceClient(g.part, "/supervisor/abort", "std_srvs/srv/Trigger")
    seq, sample = wire.request_sample(get_service("std_srvs/srv/Trigger").Request())
    replies = []

    def send_and_wait_reply() -> None:
        n = len(replies)
        wire.writer.write(sample)
        end = time.monotonic() + 5
        while len(replies) == n and time.monotonic() < end:
            replies.extend(r for r in wire.reader.take(N=8) if r.sequence_number == seq)
            time.sleep(0.02)

    send_and_wait_reply()
    g.wait_phase(["DONE"], 5)
    send_and_wait_reply()  # the same request again, after it was acted on
    assert len(replies) == 2 and all(r.success for r in replies), replies
    phases = [m["phase_name"] for _, m in g.collect(g.state, "plume_msgs/msg/MissionState", 2.5)]
    assert "DONE" in phases and "IDLE" not in phases, f"the resent abort ran twice: {phases}"

    r = plumetrack("call", "/no/such/service")
    assert r.returncode != 0 and "not a service of the graph" in r.stderr, r.stderr
    r = plumetrack("call", "/no/such/service", "--type", "std_srvs/srv/Trigger", "--timeout", "2")
    assert r.returncode == 2 and "not available" in r.stderr, r.stderr
