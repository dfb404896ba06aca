"""scripts/launch_sim.sh end to end, in the private network namespace, as the done-means of the
closed loop: the whole graph (plume_sim, mavlink_bridge, smoke_perception with the shipped model,
plume_controller, mission_supervisor) flies 60 s runs handed over in GUIDED.
- scenario S with the PID, started 70 m downwind so that the source is not reached within the
  60 s: the drone stays inside the plume (t_R >= 80 %) and the run ends by its duration;
- scenario UH (the unsteady wind), from the default start 40 m downwind: the run completes
  without a failsafe (it reaches the source); with --dashboard, the page at the URL the launch
  prints answers during the run, and its websocket shows the mission tracking;
- scenario UH with the shipped PPO policy (--controller drl), 30 s: the policy flies it (its
  decisions in controller/action), the supervisor's state names it, and no failsafe.
Each run's report.json, timeseries.csv, topdown.png and logs are checked to exist. During the S
run, a ROS 2 tool's late join is checked: its first latched samples are the current ones."""
import json
import re
import subprocess
import threading
import time
import urllib.request

import pytest

from conftest import ROOT
from plumetrack_ros import names
from plumetrack_ros.dds import RosParticipant, qos
from plumetrack_ros.testing import free_tcp_port


def launch(tmp_path, scenario: str, *extra: str, duration: int = 60, on_line=None, controller: str = "pid"):
    """Runs launch_sim.sh; ``on_line(line)`` sees each line of its output as it comes."""
    out = tmp_path / f"run_{scenario}"
    p = subprocess.Popen([str(ROOT / "scripts" / "launch_sim.sh"), "--scenario", scenario, "--controller", controller, "--duration", str(duration),
                          "--out", str(out), *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = []
    reader = threading.Thread(target=lambda: [(lines.append(ln), on_line and on_line(ln)) for ln in p.stdout], daemon=True)
    reader.start()
    try:
        p.wait(timeout=duration + 120)
    finally:
        p.kill()
    reader.join(5)
    r = subprocess.CompletedProcess(p.args, p.returncode, "".join(lines), p.stderr.read())
    print(r.stdout)
    report = json.loads((out / "report.json").read_text()) if (out / "report.json").exists() else None
    return r, out, report


class DashboardCheck:
    """Opens the dashboard the launch prints, during the run (from the launch's output thread)."""

    def __init__(self):
        self.port = free_tcp_port()
        self.seen = None

    def __call__(self, line: str) -> None:
        m = re.search(r"dashboard: open (http://127\.0\.0\.1:(\d+)/\?token=(\S+))", line)
        if not m or self.seen is not None:
            return
        from websockets.sync.client import connect

        url, port, token = m.group(1), m.group(2), m.group(3)
        try:
            status = urllib.request.urlopen(url, timeout=10).status
            phases = set()
            with connect(f"ws://127.0.0.1:{port}/ws?token={token}", additional_headers={"Origin": f"http://127.0.0.1:{port}"},
                         open_timeout=10) as ws:
                for _ in range(200):
                    msg = ws.recv(timeout=10)
                    if isinstance(msg, str) and json.loads(msg)["op"] == "state":
                        mission = json.loads(msg)["summary"]["mission"]
                        phases.add(mission and mission["phase"])
                        if "TRACKING" in phases:
                            break
            self.seen = (int(port), status, phases)
        except Exception as e:  # reported by the test; the launch's output must still be read
            self.seen = (int(port), None, repr(e))


class LateJoiner:
    """The latched topics (``/mavros/state``, ``supervisor/state``) read as a ROS 2 tool that joins a
    running graph reads them (``ros2 topic echo --once``): an early participant follows them from
    the launch on; ``join_after_s`` later a new participant subscribes, with keep last 1 (the
    graph's QoS) and keep last 10 (a typical rclpy depth). Its first sample of each topic must be
    the current one: no older than the newest the early reader had when the late one joined."""

    TOPICS = ("MAVROS_STATE", "SUPERVISOR_STATE")

    def __init__(self, join_after_s: float = 20.0):
        self.join_after_s = join_after_s
        self.result = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    @staticmethod
    def _key(x):
        return (x.header.stamp.sec, x.header.stamp.nanosec)

    def _run(self):
        try:
            early_dp = RosParticipant()
            early = {t: early_dp.subscriber(*names.topic(t), qos(transient_local=True, depth=1)) for t in self.TOPICS}
            newest = {t: None for t in self.TOPICS}
            end = time.monotonic() + self.join_after_s
            while time.monotonic() < end:
                for t, r in early.items():
                    for x in r.take(N=100):
                        newest[t] = self._key(x)
                time.sleep(0.01)
            late_dp = RosParticipant()
            late = {(t, d): late_dp.subscriber(*names.topic(t), qos(transient_local=True, depth=d)) for t in self.TOPICS for d in (1, 10)}
            first = {k: None for k in late}
            end = time.monotonic() + 5.0
            while time.monotonic() < end and any(v is None for v in first.values()):
                for k, r in late.items():
                    got = r.take(N=100)
                    if got and first[k] is None:
                        first[k] = self._key(got[0])
                time.sleep(0.005)
            self.result = (newest, first)
        except Exception as e:  # reported by the test
            self.result = repr(e)

    def check(self):
        self.thread.join(30)
        assert isinstance(self.result, tuple), f"late joiner: {self.result}"
        newest, first = self.result
        for (t, depth), got in first.items():
            assert newest[t] is not None, f"the early reader saw no {t}"
            assert got is not None, f"the late reader (keep last {depth}) got no {t}"
            assert got >= newest[t], f"the late reader's (keep last {depth}) first {t} is stamped {got}, older than the current {newest[t]}"


@pytest.mark.parametrize("scenario", ["S", "UH"])
def test_a_60_s_tracking_run(isolated_net, tmp_path, scenario):
    extra = ["--sim-param", "start.position_m:=[0.0,70.0,4.0]"] if scenario == "S" else []
    check, joiner = None, LateJoiner() if scenario == "S" else None
    if scenario == "UH":
        check = DashboardCheck()
        extra += ["--dashboard", str(check.port)]
    r, out, report = launch(tmp_path, scenario, *extra, on_line=check)
    assert r.returncode == 0, f"{r.stdout}\n{r.stderr}"
    assert "FAILSAFE" not in r.stdout
    assert report is not None, r.stdout
    for f in ("timeseries.csv", "topdown.png", "launch.log"):
        assert (out / f).exists(), f
    assert report["scenario"] == scenario and report["controller"] == "pid"
    assert report["samples"] >= 150, f"{report['samples']} samples: the run did not last (5 Hz over 30 s is 150)"
    if check is not None:
        assert check.seen is not None, "no dashboard URL printed"
        port, status, phases = check.seen
        assert port == check.port and status == 200 and "TRACKING" in phases, check.seen
    if scenario == "S":
        joiner.check()
        log = (out / "launch.log").read_text()
        assert "DONE (duration of 60.0 s reached)" in log, log
        assert report["metrics"]["t_r_pct"] >= 80.0, report["metrics"]


def test_a_drl_run_flies_the_shipped_policy(isolated_net, tmp_path):
    r, out, report = launch(tmp_path, "UH", controller="drl", duration=30)
    assert r.returncode == 0, f"{r.stdout}\n{r.stderr}"
    assert "FAILSAFE" not in r.stdout
    assert report is not None and report["controller"] == "drl", r.stdout
    assert report["samples"] >= 50, report["samples"]
    ctl = (out / "logs" / "plume_controller.log").read_text()
    assert "policy models/ppo_policy.onnx: 3 masks of 64x64, decisions at 10 Hz (arg-max)" in ctl, ctl
    assert "drl: tracking" in ctl, ctl
    assert "policy failed" not in ctl and "panicked" not in ctl, ctl


def test_a_simulator_that_dies_fails_the_run_and_one_that_ends_it_does_not(isolated_net, tmp_path):
    """plume_sim gone with a non-zero exit status (killed 3 s into tracking) fails the run, named
    with its status (it was logged as the run's end at the source); plume_sim ending the
    run itself (its run.duration_s here, the source in a run) ends it with 0 and the sim's reason."""
    def kill_the_sim(line: str) -> None:
        if "supervisor: TRACKING" in line:
            out = re.escape(str(tmp_path / "killed" / "run_S"))
            threading.Timer(3.0, subprocess.run, (["pkill", "-KILL", "-f", f"plume_sim --ros-args.*run.report_dir:={out}( |$)"],)).start()

    r, _, _ = launch(tmp_path / "killed", "S", duration=30, on_line=kill_the_sim)
    assert r.returncode == 1, f"{r.stdout}\n{r.stderr}"
    assert "launch_sim: plume_sim died (exit status 137)" in r.stdout and "ended the run" not in r.stdout, r.stdout

    r, out, report = launch(tmp_path / "ended", "S", "--sim-param", "run.duration_s:=12.0", duration=30)
    assert r.returncode == 0, f"{r.stdout}\n{r.stderr}"
    assert "launch_sim: plume_sim ended the run: run finished at t = 12.0 s: duration reached" in r.stdout, r.stdout
    assert " died" not in r.stdout and report is not None, r.stdout


def test_px4_is_handed_over_in_offboard_and_the_pilot_takes_it_back(isolated_net, tmp_path):
    """--autopilot px4, scenario S from the default start: OFFBOARD is accepted (the supervisor's
    hold stream ran before the switch), the run tracks, and 20 s in the pilot's switch to
    AUTO.LOITER stops the commands: after the supervisor's WAIT_FOR_GUIDED for it, only zero
    velocity reaches /mavros/setpoint_velocity/cmd_vel (read back from the run's bag)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    r, out, report = launch(tmp_path, "S", "--autopilot", "px4", "--pilot-takeback", "20", "--bag")
    assert r.returncode == 0, f"{r.stdout}\n{r.stderr}"
    log = (out / "launch.log").read_text()
    for line in ("autopilot px4", "pilot: OFFBOARD", "pilot: AUTO.LOITER (takes the vehicle back)", "the supervisor gave the vehicle back"):
        assert line in log, log
    assert "FAILSAFE" not in log, log
    assert report is not None and report["metrics"]["t_r_pct"] >= 80.0, report and report["metrics"]
    states, setpoints = [], []
    for f in sorted((out / "bag").glob("*.mcap")):
        with open(f, "rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _, channel, message, msg in reader.iter_decoded_messages(topics=["/supervisor/state", "/mavros/setpoint_velocity/cmd_vel"]):
                if channel.topic == "/supervisor/state":
                    states.append((message.log_time, msg.phase_name, msg.reason))
                else:
                    v = msg.twist.linear
                    setpoints.append((message.log_time, (v.x, v.y, v.z)))
    states.sort()
    setpoints.sort()
    tracking = next(t for t, phase, _ in states if phase == "TRACKING")
    back = next(t for t, phase, reason in states if phase == "WAIT_FOR_GUIDED" and "vehicle in AUTO.LOITER" in reason)
    moving = [v for t, v in setpoints if tracking < t < back and any(abs(c) > 0.1 for c in v)]
    assert len(moving) > 100, f"{len(moving)} tracking commands between the handover and the takeback"
    after = [v for t, v in setpoints if t > back + 100_000_000]  # the state and a last command may cross in flight
    assert after and all(v == (0.0, 0.0, 0.0) for v in after), f"after the takeback: {after[:10]}"


def test_a_full_mission_from_above_the_plume(isolated_net, tmp_path):
    """--mission full, scenario S, seed 1: drawn 38 m above the plume with the gimbal down, the
    graph (with smoke_flow) searches, surveys the flow, turns upwind, descends on the box and
    tracks; perception's mode is switched by the supervisor through its set_parameters. The drone
    is inside the plume when it reaches the tracking height (the simulator's observer samples)."""
    r, out, report = launch(tmp_path, "S", "--mission", "full", "--seed", "1", duration=15)
    assert r.returncode == 0, f"{r.stdout}\n{r.stderr}"
    log = (out / "launch.log").read_text()
    for state in ("FLOW_SURVEY", "ALIGN_UPWIND", "DESCEND", "TRACKING (at ", "DONE (duration of 15.0 s reached)"):
        assert f"supervisor: {state}" in log, log
    assert "FAILSAFE" not in log and "REACQUIRE" not in log, log
    sup = (out / "logs" / "mission_supervisor.log").read_text()
    assert "perception now in mode detect" in sup and "perception now in mode segment" in sup, sup
    m = re.search(r"smoke flows toward (-?\d+)° ENU", log)
    assert m and abs(int(m.group(1)) - 90) <= 10, log  # the S wind blows toward +y (north, 90°)
    rows = [ln.split(",") for ln in (out / "timeseries.csv").read_text().splitlines()[1:]]
    low = next(row for row in rows if float(row[3]) <= 6.6)
    assert low[7] == "1", f"not inside the plume at the tracking height: {low}"


def test_two_drones_by_namespace(isolated_net, tmp_path):
    """Two complete graphs in one DDS domain: /drone1 flies S, /drone2 UL, each with its own
    simulator on its own MAVLink port (launch_sim.sh --ns, --mavlink-port). No cross-talk: DDS
    discovery shows each drone's setpoint topic written by its own supervisor alone and read by
    its own bridge alone, nothing under the root /mavros; both hand over and track to the duration
    or the source."""
    from plumetrack_ros.topic import endpoints

    drones = {"/drone1": ("S", 14555), "/drone2": ("UL", 14565)}
    runs = {}

    def fly(ns, scenario, port):
        runs[ns] = launch(tmp_path / ns[1:], scenario, "--ns", ns, "--mavlink-port", str(port), duration=40)

    threads = [threading.Thread(target=fly, args=(ns, *a)) for ns, a in drones.items()]
    for t in threads:
        t.start()
    time.sleep(20)  # both graphs up and tracking
    dp = RosParticipant()
    owners = {}
    for ns in drones:
        topic = lambda tid: names.topic(tid, ns)[0]
        setpoint = endpoints(dp, topic("MAVROS_SETPOINT_VELOCITY"), 2.0)
        supervisor = {e.participant_key for e in endpoints(dp, topic("SUPERVISOR_STATE"), 1.0)["PUBLISHER"]}
        bridge = {e.participant_key for e in endpoints(dp, topic("MAVROS_STATE"), 1.0)["PUBLISHER"]}
        writers = {e.participant_key for e in setpoint["PUBLISHER"]}
        readers = {e.participant_key for e in setpoint["SUBSCRIPTION"]}
        assert len(supervisor) == 1 and len(bridge) == 1, (ns, supervisor, bridge)
        assert writers == supervisor, f"{topic('MAVROS_SETPOINT_VELOCITY')} written by {writers}, its supervisor is {supervisor}"
        assert readers == bridge, f"{topic('MAVROS_SETPOINT_VELOCITY')} read by {readers}, its bridge is {bridge}"
        owners[ns] = supervisor | bridge
    assert not owners["/drone1"] & owners["/drone2"], owners
    root = endpoints(dp, names.topic("MAVROS_SETPOINT_VELOCITY")[0], 1.0)
    assert not root["PUBLISHER"] and not root["SUBSCRIPTION"], root
    for t in threads:
        t.join(200)
    for ns, (scenario, _) in drones.items():
        r, out, report = runs[ns]
        assert r.returncode == 0, f"{ns}: {r.stdout}\n{r.stderr}"
        log = (out / "launch.log").read_text()
        # from 40 m downwind the source comes at about the duration (S near 38 s): either ends the run
        ended = "DONE (duration of 40.0 s reached)" in log or "plume_sim ended the run: run finished at t = " in log and "source region reached" in log
        assert f"namespace {ns}" in log and ended and "FAILSAFE" not in log, log
        assert report["scenario"] == scenario and report["metrics"]["t_r_pct"] >= 80.0, (ns, report["metrics"])
        assert f"{ns}/mission_supervisor" in (out / "logs" / "mission_supervisor.log").read_text()
