"""Faults in the real closed loop, in the private network namespace: plume_sim (airborne in
LOITER, camera on) + mavlink_bridge + smoke_perception (the shipped model) + plume_controller +
mission_supervisor (+ smoke_flow for the full mission), each a process with its params/ file;
this test is the pilot (it switches to GUIDED over /mavros/set_mode) and watches
supervisor/state, the setpoints on /mavros/setpoint_velocity/cmd_vel and the simulator's ground
truth.

The kill matrix (every node but the simulator killed with SIGKILL mid-mission, then started
again; scripts/kill_matrix.sh runs it several times and writes the reaction times into
docs/results.md):
- perception killed mid-run → HOLD within its 0.5 s staleness limit, zero-velocity setpoints,
  tracking again when it is back;
- the controller killed → HOLD within the same limit (its commands are judged by age too),
  zero-velocity setpoints, tracking again when it is back;
- the supervisor killed → the bridge's setpoint watchdog sends the vehicle zero velocity within
  its 0.5 s and the vehicle stops; a new supervisor takes the vehicle (still in GUIDED) back
  into tracking;
- the flow node killed in the flow survey → the survey holds (the supervisor goes on commanding,
  no transition: without flow it would descend with the heading kept after survey.max_time_s);
  with the node back the survey ends on a stable flow and the drone turns upwind;
- the vehicle switched out of GUIDED → the setpoints stop; back in GUIDED → they resume;
- the speed limit lowered in flight (set_parameters from Cyclone) → the next setpoints obey it; raising
  it past its start-up value is refused, and read-only parameters stay so;
- the MAVLink link cut (the bridge killed) → HOLD, the vehicle comes to a stop (no runaway),
  FAILSAFE when the hold lasts; with the link back the failsafe holds it at zero velocity
  (climbing if it sank below the minimum height).
(Malformed masks and segments: tests/python/test_controller_node.py.) 127.0.0.1 only."""
import json
import os
import re
import signal
import time

import pytest

from bridge_util import free_udp_port
from conftest import ROOT, Proc, binary
from plumetrack_ros.dds import RELIABLE, SENSOR, RosParticipant, qos, wait_matched
from plumetrack_ros.msgdefs import to_json
from plumetrack_ros.mission import wait_connected
from plumetrack_ros.params import ParamClient, ServiceClient

CYCLONE = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
P = ROOT / "params"


ZERO = {"x": 0.0, "y": 0.0, "z": 0.0}


def figures(node, **values):
    """One row of the kill matrix: printed, and appended (JSON lines) to $PLUME_KILL_MATRIX_OUT
    when set (scripts/kill_matrix.sh)."""
    row = {"node": node, **values}
    print("kill matrix:", json.dumps(row))
    out = os.environ.get("PLUME_KILL_MATRIX_OUT")
    if out:
        with open(out, "a") as f:
            f.write(json.dumps(row) + "\n")


def speed_of(m):
    v = m["velocity"]
    return (v["x"] ** 2 + v["y"] ** 2 + v["z"] ** 2) ** 0.5


class Graph:
    def __init__(self, tmp_path, mission="tracking"):
        self.tmp = tmp_path
        self.mission = mission
        self.sim_port, self.bridge_port = free_udp_port(), free_udp_port()
        self.procs = {}
        self.phase = None

    def launch(self):
        # the full mission: launch_sim.sh --mission full's simulator settings (seed 1: drawn 38 m
        # above the plume, as test_launch_sim.py's full mission)
        full = ["-p", "seed:=1", "-p", "start.random:=true", "-p", "start.mode:=above", "-p", "render.smoke_texture:=0.5",
                "-p", "render.smoke_texture_max_pitch_deg:=-45.0"] if self.mission == "full" else []
        self.start("plume_sim", "autopilot ready", "--params-file", P / "sim.yaml", "--params-file", P / "scenarios" / "S.yaml",
                   "-p", "autopilot.airborne_mode:=LOITER", "-p", f"mavlink.bind:=127.0.0.1:{self.sim_port}", *full)
        self.start_bridge()
        self.start_perception()
        if self.mission == "full":
            self.start_flow()
        self.start_controller()
        self.start_supervisor()
        self.part = RosParticipant()
        # deep enough that no state is overwritten between two looks (the topic's own QoS keeps 1)
        self.state = self.part.subscriber("/supervisor/state", "plume_msgs/msg/MissionState", qos(transient_local=True, depth=64))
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
        mode = "detect" if self.mission == "full" else "segment"
        self.start("smoke_perception", f"mode {mode.title()}", "--params-file", P / "smoke_perception.yaml", "-p", f"mode:={mode}")

    def start_flow(self):
        self.start("smoke_flow", "pairs", "--params-file", P / "smoke_flow.yaml")

    def start_controller(self):
        self.start("plume_controller", "commands at", "--params-file", P / "plume_controller.yaml")

    def start_supervisor(self):
        # No end of the run by smoke lost or by a long hold, unless a test asks: faults only.
        self.start("mission_supervisor", "setpoints at", "--params-file", P / "mission_supervisor.yaml", "-p", "autostart:=true",
                   "-p", "smoke_lost_timeout_s:=600.0", "-p", "hold_timeout_s:=8.0", "-p", f"mission:={self.mission}")

    def kill(self, name):
        """SIGKILL; returns the monotonic time it was sent."""
        p = self.procs.pop(name)
        t = time.monotonic()
        p.p.send_signal(signal.SIGKILL)
        p.p.wait()
        p.out.close()
        return t

    def set_mode(self, mode):
        assert wait_connected(15), self.logs()
        r = self.set_mode_client.call({"base_mode": 0, "custom_mode": mode}, 15)
        assert r["mode_sent"], r

    def wait_phase(self, names, timeout_s, entered_after=None):
        """Waits until supervisor/state is one of `names` (entered after the wall-clock time
        `entered_after`, when given); returns (phase, reason, monotonic time seen, wall-clock time
        of the transition: the message's stamp less its time in phase)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for s in self.state.take(N=64):
                m = to_json("plume_msgs/msg/MissionState", s)
                self.phase = (m["phase_name"], m["reason"])
                st = m["header"]["stamp"]
                entered = st["sec"] + st["nanosec"] * 1e-9 - m["time_in_phase_s"]
                if m["phase_name"] in names and (entered_after is None or entered > entered_after):
                    return m["phase_name"], m["reason"], time.monotonic(), entered
            time.sleep(0.01)
        raise AssertionError(f"not {names} within {timeout_s} s (last {self.phase})\n{self.logs()}")

    def phases_since_last_look(self):
        """Every supervisor/state (phase, reason, wall-clock time it was entered) that arrived
        since the last look, without waiting."""
        out = []
        for s in self.state.take(N=64):
            m = to_json("plume_msgs/msg/MissionState", s)
            self.phase = (m["phase_name"], m["reason"])
            st = m["header"]["stamp"]
            out.append((m["phase_name"], m["reason"], st["sec"] + st["nanosec"] * 1e-9 - m["time_in_phase_s"]))
        return out

    def assert_holding(self):
        """A second of HOLD's zero-velocity setpoints at the stream rate."""
        self.setpoints.take(N=256)
        held = self.collect(self.setpoints, "geometry_msgs/msg/TwistStamped", 1.0)
        assert len(held) >= 15, len(held)
        assert all(m["twist"]["linear"] == ZERO for _, m in held), held[-1]

    def restart_and_track(self, start):
        """Starts a node again (`start`), waits for tracking entered after that and for tracking
        setpoints; returns (phase, monotonic time it was seen, monotonic time of the restart,
        seconds from the restart to the transition by the state's own stamp)."""
        restarted, restarted_wall = time.monotonic(), time.time()
        start()
        phase, _, back, entered = self.wait_phase(["TRACKING", "SMOKE_LOST"], 10, entered_after=restarted_wall)
        moving, _ = self.wait_moving(15, 5)
        assert moving >= 15, f"{moving} tracking setpoints within 5 s of tracking again"
        return phase, back, restarted, entered - restarted_wall

    def wait_moving(self, n, timeout_s):
        """Waits for `n` setpoints with a non-zero velocity; returns how many came, and all."""
        got, end = [], time.monotonic() + timeout_s
        while time.monotonic() < end and sum(m["twist"]["linear"] != ZERO for _, m in got) < n:
            got += self.collect(self.setpoints, "geometry_msgs/msg/TwistStamped", 0.1)
        return sum(m["twist"]["linear"] != ZERO for _, m in got), got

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
        for name in ["mission_supervisor", "plume_controller", "smoke_flow", "smoke_perception", "mavlink_bridge", "plume_sim"]:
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
    killed = g.kill("smoke_perception")
    phase, reason, seen, _ = g.wait_phase(["HOLD"], 5)
    assert "perception stale" in reason, reason
    # Staleness is judged on the last frame's stamp (0.5 s); it was already some tens of ms old
    # when the process died. Add one 50 ms step and the delivery of supervisor/state.
    assert seen - killed < 0.65, f"HOLD {seen - killed:.3f} s after perception died"
    g.assert_holding()
    phase, back, restarted, _ = g.restart_and_track(g.start_perception)
    figures("smoke_perception", reaction="HOLD (perception stale)", reaction_s=round(seen - killed, 3),
            after_restart=phase, recovered_s=round(back - restarted, 2))


def test_controller_killed_holds_within_its_limit_and_resumes(graph):
    g = graph
    time.sleep(2.0)
    killed = g.kill("plume_controller")
    phase, reason, seen, _ = g.wait_phase(["HOLD"], 5)
    # its commands are judged by age as the segments are: the segment fresh, the command not
    m = re.search(r"smoke/segment stamp ([0-9.]+) s ago, last controller/cmd_vel ([0-9.]+) s ago", reason)
    assert m and float(m.group(1)) < 0.5 <= float(m.group(2)), reason
    assert seen - killed < 0.65, f"HOLD {seen - killed:.3f} s after the controller died"
    g.assert_holding()
    phase, back, restarted, _ = g.restart_and_track(g.start_controller)
    figures("plume_controller", reaction="HOLD (controller/cmd_vel stale)", reaction_s=round(seen - killed, 3),
            after_restart=phase, recovered_s=round(back - restarted, 2))


def test_supervisor_killed_the_bridge_stops_the_vehicle_and_a_new_one_takes_over(graph):
    g = graph
    time.sleep(2.0)
    g.truth.take(N=256)
    bridge = g.procs["mavlink_bridge"]
    before = bridge.text().count("watchdog: no setpoint")
    killed = g.kill("mission_supervisor")
    # The bridge's setpoint watchdog (safety.timeout_s 0.5): one zero-velocity setpoint to the
    # vehicle when the newest setpoint is 0.5 s old; the log line gives that age, the test sees the
    # line within its 50 ms polling.
    end = time.monotonic() + 3.0
    while bridge.text().count("watchdog: no setpoint") == before and time.monotonic() < end:
        time.sleep(0.005)
    seen = time.monotonic()
    lines = [ln for ln in bridge.text().splitlines() if "watchdog: no setpoint" in ln]
    assert len(lines) > before, f"no watchdog trip within 3 s of the supervisor's death\n{bridge.text()[-2000:]}"
    age_s = float(re.search(r"no setpoint for ([0-9.]+) s", lines[-1]).group(1))
    assert age_s < 0.65, lines[-1]
    assert seen - killed < 0.65, f"the watchdog tripped {seen - killed:.3f} s after the supervisor died"
    # The vehicle stops: the autopilot holds the zero target (and zeroes it at GUID_TIMEOUT anyway).
    truth = g.collect(g.truth, "plume_msgs/msg/SimGroundTruth", 4.0)
    v = [speed_of(m) for _, m in truth]
    assert len(v) > 20 and max(v[-5:]) < max(0.05, 0.1 * v[0]), f"still moving 4 s after the trip at {v[0]:.2f} m/s: {v[-5:]}"
    # a new supervisor: the vehicle is still in GUIDED, so it tracks again (its own states only:
    # the dead one's last TRACKING is still in the reader)
    phase, _, _, recovered_s = g.restart_and_track(g.start_supervisor)
    figures("mission_supervisor", reaction="bridge watchdog: zero velocity to the vehicle", reaction_s=round(seen - killed, 3),
            last_setpoint_age_s=age_s, after_restart=phase, recovered_s=round(recovered_s, 2))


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
    cut_wall = time.time()
    cut = g.kill("mavlink_bridge")
    # No runaway: with no setpoints the autopilot zeroes a GUIDED velocity target after
    # GUID_TIMEOUT (3 s of simulated time); the vehicle then stops. Its velocity PID still holds
    # the I term that balanced the drag while tracking, so the speed overshoots through zero and
    # dies out slowly: in the vehicle model (params/sim.yaml vehicle.velocity_*: P 2/s, I 1/s²,
    # D 0.5; drag 0.4/s) about 5 % of the speed at the cut is left 3 to 4 s after the timeout, so
    # the bound is 10 % of it (or 0.05 m/s), with margin for a simulator a little behind the wall
    # clock. Distance is judged too, which does not depend on that: at most the speed at the cut
    # for 3 s, plus the stopping distance.
    # the states are read as they come (a 1 s HOLD sample could otherwise be the last one before FAILSAFE)
    truth, states, end = [], [], time.monotonic() + 8.0
    while time.monotonic() < end:
        truth += g.collect(g.truth, "plume_msgs/msg/SimGroundTruth", 0.1)
        states += g.phases_since_last_look()
    assert len(truth) > 20, len(truth)
    speed = [(m["velocity"]["x"] ** 2 + m["velocity"]["y"] ** 2 + m["velocity"]["z"] ** 2) ** 0.5 for _, m in truth]
    pos = [(m["position"]["x"], m["position"]["y"], m["position"]["z"]) for _, m in truth]
    travelled = sum(sum((b[i] - a[i]) ** 2 for i in range(3)) ** 0.5 for a, b in zip(pos, pos[1:]))
    assert max(speed[-5:]) < max(0.05, 0.1 * speed[0]), f"still moving 8 s after the cut at {speed[0]:.2f} m/s: {speed[-5:]}"
    assert travelled <= speed[0] * 3.0 + 1.0, f"{travelled:.2f} m after the cut at {speed[0]:.2f} m/s"
    holds = [(r, t) for p, r, t in states if p == "HOLD"]
    if not holds:
        _, reason, _, held = g.wait_phase(["HOLD"], 1)
    else:
        reason, held = holds[0]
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
    stopped = next((t for (t, m), v in zip(truth, speed) if v < max(0.05, 0.1 * speed[0])), None)
    figures("mavlink_bridge", reaction="HOLD (link lost); the autopilot's GUID_TIMEOUT stops the vehicle",
            reaction_s=round(held - cut_wall, 2), vehicle_stopped_s=stopped and round(stopped - cut, 2),
            after_restart="FAILSAFE (held at zero velocity)")


@pytest.fixture
def full_graph(isolated_net, tmp_path):
    g = Graph(tmp_path, mission="full")
    try:
        g.launch()
        g.wait_phase(["WAIT_FOR_GUIDED"], 20)
        g.set_mode("GUIDED")
        g.wait_phase(["SEARCH", "FLOW_SURVEY"], 10)
        yield g
    finally:
        g.stop()


def test_flow_killed_in_the_survey_holds_it_and_the_survey_ends_when_the_node_is_back(full_graph):
    g = full_graph
    _, _, _, began = g.wait_phase(["FLOW_SURVEY"], 60)
    time.sleep(1.0)
    killed = g.kill("smoke_flow")
    # without flow the survey cannot end on a stable direction: it holds (the supervisor keeps
    # commanding, at 20 Hz) and makes no transition
    g.setpoints.take(N=256)
    g.phases_since_last_look()
    during = g.collect(g.setpoints, "geometry_msgs/msg/TwistStamped", 4.0)
    assert len(during) >= 60, f"{len(during)} setpoints in 4 s of the survey without flow"
    phases = g.phases_since_last_look()
    assert phases and all(p == "FLOW_SURVEY" and abs(t - began) < 0.1 for p, _, t in phases), \
        f"{phases} while the flow node was dead (the survey began at {began:.2f}; last {g.phase})"
    restarted = time.monotonic()
    g.start_flow()
    # survey.max_time_s is 30 s from the survey's start: ending before that, on a stable flow
    phase, reason, aligned, _ = g.wait_phase(["ALIGN_UPWIND", "DESCEND"], 29 - (time.time() - began))
    assert phase == "ALIGN_UPWIND" and "turning upwind" in reason, (phase, reason)
    figures("smoke_flow", reaction="FLOW_SURVEY holds (no transition; without flow: DESCEND with the heading kept after 30 s)",
            reaction_s=None, held_s=round(restarted - killed, 1), after_restart=phase, recovered_s=round(aligned - restarted, 2))
