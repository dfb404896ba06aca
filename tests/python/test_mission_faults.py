"""Faults in the real closed loop, in the private network namespace: plume_sim (airborne in
LOITER, camera on) + mavlink_bridge + smoke_perception (the shipped model) + plume_controller +
mission_supervisor, each a process with its params/ file; this test is the pilot (it switches
to GUIDED over /mavros/set_mode) and watches supervisor/state, the setpoints on
/mavros/setpoint_velocity/cmd_vel and the simulator's ground truth.

- perception killed mid-run → HOLD within its 0.5 s staleness limit, zero-velocity setpoints,
  tracking again when it is back;
- the vehicle switched out of GUIDED → the setpoints stop; back in GUIDED → they resume;
- the speed limit lowered in flight (set_parameters from Cyclone) → the next setpoints obey it; raising
  it past its start-up value is refused, and read-only parameters stay so;
- the MAVLink link cut (the bridge killed) → HOLD, the vehicle comes to a stop (no runaway),
  FAILSAFE when the hold lasts; with the link back the failsafe holds it at zero velocity
  (climbing if it sank below the minimum height).
(Malformed masks and segments: tests/python/test_controller_node.py.) 127.0.0.1 only."""
import signal
import time

import pytest

from bridge_util import free_udp_port
from conftest import ROOT, Proc, binary
from plumetrack_ros.dds import LATCHED, RELIABLE, SENSOR, RosParticipant, wait_matched
from plumetrack_ros.msgdefs import to_json
from plumetrack_ros.mission import wait_connected
from plumetrack_ros.params import ParamClient, ServiceClient

CYCLONE = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
P = ROOT / "params"


class Graph:
    def __init__(self, tmp_path):
        self.tmp = tmp_path
        self.sim_port, self.bridge_port = free_udp_port(), free_udp_port()
        self.procs = {}
        self.phase = None

    def launch(self):
        self.start("plume_sim", "autopilot ready", "--params-file", P / "sim.yaml", "--params-file", P / "scenarios" / "S.yaml",
                   "-p", "autopilot.airborne_mode:=LOITER", "-p", f"mavlink.bind:=127.0.0.1:{self.sim_port}")
        self.start_bridge()
        self.start_perception()
        self.start("plume_controller", "commands at", "--params-file", P / "plume_controller.yaml")
        # No end of the run by smoke lost or by a long hold, unless a test asks: faults only.
        self.start("mission_supervisor", "setpoints at", "--params-file", P / "mission_supervisor.yaml", "-p", "autostart:=true",
                   "-p", "smoke_lost_timeout_s:=600.0", "-p", "hold_timeout_s:=8.0")
        self.part = RosParticipant()
        self.state = self.part.subscriber("/supervisor/state", "plume_msgs/msg/MissionState", LATCHED)
        self.setpoints = self.part.subscriber("/mavros/setpoint_velocity/cmd_vel", "geometry_msgs/msg/TwistStamped", SENSOR)
        self.truth = self.part.subscriber("/sim/ground_truth", "plume_msgs/msg/SimGroundTruth", RELIABLE)
        self.set_mode_client = ServiceClient(self.part, "/mavros/set_mode", "mavros_msgs/srv/SetMode")
        for e in (self.state, self.setpoints, self.truth):
            assert wait_matched(e, 20), self.logs()

    def start(self, name, ready, *args, env=None):
        p = Proc([binary(name), "--ros-args", *map(str, args)], env={**CYCLONE, **(env or {})}, tmp_path=self.tmp, name=name)
        self.procs[name] = p
        assert p.wait_for(ready, 30), p.text()
        return p

    def start_bridge(self):
        self.start("mavlink_bridge", "FCU link", "--params-file", P / "mavlink_bridge.yaml",
                   "-p", f"fcu_url:=udp://127.0.0.1:{self.bridge_port}@127.0.0.1:{self.sim_port}")

    def start_perception(self):
        self.start("smoke_perception", "mode Segment", "--params-file", P / "smoke_perception.yaml", "-p", "mode:=segment")

    def kill(self, name):
        p = self.procs.pop(name)
        p.p.send_signal(signal.SIGKILL)
        p.p.wait()
        p.out.close()

    def set_mode(self, mode):
        assert wait_connected(15), self.logs()
        r = self.set_mode_client.call({"base_mode": 0, "custom_mode": mode}, 15)
        assert r["mode_sent"], r

    def wait_phase(self, names, timeout_s):
        """Waits until supervisor/state is one of `names`; returns (phase, reason, monotonic time
        seen, wall-clock time of the transition: the message's stamp less its time in phase)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for s in self.state.take(N=64):
                m = to_json("plume_msgs/msg/MissionState", s)
                self.phase = (m["phase_name"], m["reason"])
                if m["phase_name"] in names:
                    st = m["header"]["stamp"]
                    return m["phase_name"], m["reason"], time.monotonic(), st["sec"] + st["nanosec"] * 1e-9 - m["time_in_phase_s"]
            time.sleep(0.01)
        raise AssertionError(f"not {names} within {timeout_s} s (last {self.phase})\n{self.logs()}")

    def collect(self, reader, type_name, seconds):
        out, end = [], time.monotonic() + seconds
        while time.monotonic() < end:
            out += [(time.monotonic(), to_json(type_name, s)) for s in reader.take(N=64)]
            time.sleep(0.01)
        return out

    def logs(self):
        return "\n".join(f"--- {n} ---\n{p.text()[-1500:]}" for n, p in self.procs.items())

    def stop(self):
        """Stops every process (even when one misbehaves), then checks how each ended."""
        ended = []
        for name in ["mission_supervisor", "plume_controller", "smoke_perception", "mavlink_bridge", "plume_sim"]:
            p = self.procs.pop(name, None)
            if p is not None:
                ended.append((name, p.stop(), p.text()))
        for name, rc, text in ended:
            assert "panicked" not in text, text[-3000:]
            assert rc in (0, -2), f"{name} exit {rc}\n{text[-3000:]}"


@pytest.fixture
def graph(isolated_net, tmp_path):
    g = Graph(tmp_path)
    try:
        g.launch()
        g.wait_phase(["WAIT_FOR_GUIDED"], 20)
        g.set_mode("GUIDED")
        g.wait_phase(["TRACKING", "SMOKE_LOST"], 10)
        yield g
    finally:
        g.stop()


def test_perception_killed_holds_within_its_limit_and_resumes(graph):
    g = graph
    time.sleep(2.0)
    killed = time.monotonic()
    g.kill("smoke_perception")
    phase, reason, seen, _ = g.wait_phase(["HOLD"], 5)
    assert "perception stale" in reason, reason
    # Staleness is judged on the last frame's stamp (0.5 s); it was already some tens of ms old
    # when the process died. Add one 50 ms step and the delivery of supervisor/state.
    assert seen - killed < 0.65, f"HOLD {seen - killed:.3f} s after perception died"
    g.setpoints.take(N=256)
    held = g.collect(g.setpoints, "geometry_msgs/msg/TwistStamped", 1.0)
    assert len(held) >= 15, len(held)
    assert all(m["twist"]["linear"] == {"x": 0.0, "y": 0.0, "z": 0.0} for _, m in held), held[-1]
    g.start_perception()
    phase, reason, _, _ = g.wait_phase(["TRACKING", "SMOKE_LOST"], 10)
    print(f"HOLD {seen - killed:.3f} s after the kill; back in {phase}: {reason}")


def test_switched_out_of_guided_stops_the_commands(graph):
    g = graph
    time.sleep(1.0)
    g.set_mode("LOITER")
    _, reason, _, _ = g.wait_phase(["WAIT_FOR_GUIDED"], 5)
    assert "LOITER" in reason and "pilot" in reason, reason
    g.setpoints.take(N=256)
    after = g.collect(g.setpoints, "geometry_msgs/msg/TwistStamped", 2.0)
    assert len(after) >= 30, f"{len(after)} setpoints in 2 s: the hold stream for the next handover runs at 20 Hz"
    moving = [m for _, m in after if m["twist"]["linear"] != {"x": 0.0, "y": 0.0, "z": 0.0}]
    assert moving == [], f"{len(moving)} commands after the pilot took over: {moving[:3]}"
    g.set_mode("GUIDED")
    g.wait_phase(["TRACKING", "SMOKE_LOST"], 5)
    assert len(g.collect(g.setpoints, "geometry_msgs/msg/TwistStamped", 1.0)) >= 15


def test_speed_limit_lowered_in_flight_applies_and_cannot_pass_its_start_up_value(graph):
    g = graph
    params = ParamClient("/mission_supervisor", g.part)
    assert params.set({"max_horizontal_mps": 0.4}) == [(True, "")]
    assert g.procs["mission_supervisor"].wait_for("now rate_hz=20 max_horizontal_mps=0.4", 5), g.logs()
    time.sleep(0.2)
    g.setpoints.take(N=256)
    sps = g.collect(g.setpoints, "geometry_msgs/msg/TwistStamped", 1.0)
    assert len(sps) >= 15, len(sps)
    speeds = [(m["twist"]["linear"]["x"] ** 2 + m["twist"]["linear"]["y"] ** 2) ** 0.5 for _, m in sps]
    assert max(speeds) <= 0.4 + 1e-6 and max(speeds) > 0.3, speeds
    ok, why = params.set({"max_horizontal_mps": 3.0})[0]
    assert not ok and "max_horizontal_mps" in why and "2.5" in why, why
    ok, why = params.set({"geofence_radius_m": 1000.0})[0]
    assert not ok and "read-only" in why, why
    assert params.get(["max_horizontal_mps", "geofence_radius_m"]) == [0.4, 300.0]


def test_link_cut_holds_the_vehicle_stops_then_failsafe(graph):
    g = graph
    time.sleep(2.0)
    g.truth.take(N=256)
    cut, cut_wall = time.monotonic(), time.time()
    g.kill("mavlink_bridge")
    # No runaway: with no setpoints the autopilot zeroes a GUIDED velocity target after
    # GUID_TIMEOUT (3 s of simulated time); the vehicle then stops. Its velocity PID still holds
    # the I term that balanced the drag while tracking, so the speed overshoots through zero and
    # dies out slowly: in the vehicle model (params/sim.yaml vehicle.velocity_*: P 2/s, I 1/s²,
    # D 0.5; drag 0.4/s) about 5 % of the speed at the cut is left 3 to 4 s after the timeout, so
    # the bound is 10 % of it (or 0.05 m/s), with margin for a simulator a little behind the wall
    # clock. Distance is judged too, which does not depend on that: at most the speed at the cut
    # for 3 s, plus the stopping distance.
    truth = g.collect(g.truth, "plume_msgs/msg/SimGroundTruth", 8.0)
    assert len(truth) > 20, len(truth)
    speed = [(m["velocity"]["x"] ** 2 + m["velocity"]["y"] ** 2 + m["velocity"]["z"] ** 2) ** 0.5 for _, m in truth]
    pos = [(m["position"]["x"], m["position"]["y"], m["position"]["z"]) for _, m in truth]
    travelled = sum(sum((b[i] - a[i]) ** 2 for i in range(3)) ** 0.5 for a, b in zip(pos, pos[1:]))
    assert max(speed[-5:]) < max(0.05, 0.1 * speed[0]), f"still moving 8 s after the cut at {speed[0]:.2f} m/s: {speed[-5:]}"
    assert travelled <= speed[0] * 3.0 + 1.0, f"{travelled:.2f} m after the cut at {speed[0]:.2f} m/s"
    _, reason, _, held = g.wait_phase(["HOLD"], 1)
    assert "link lost" in reason, reason
    assert held - cut_wall < 1.6, f"HOLD {held - cut_wall:.2f} s after the cut (link_timeout_s 1.0)"
    _, reason, _, _ = g.wait_phase(["FAILSAFE"], 6)
    assert "held for more than 8.0 s" in reason, reason
    g.start_bridge()
    g.setpoints.take(N=256)
    back = g.collect(g.setpoints, "geometry_msgs/msg/TwistStamped", 3.0)
    # Zero velocity — or, below the minimum height, a climb at climb_mps and nothing else.
    assert len(back) >= 20 and all(m["twist"]["linear"] in ({"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 0.0, "y": 0.0, "z": 0.5})
                                   for _, m in back[-10:]), back[-3:]
