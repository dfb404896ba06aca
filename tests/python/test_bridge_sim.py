"""plume_sim (ArduCopter flavour, on the ground, disarmed, camera off) + mavlink_bridge in front
of it, flown by scripts/mavros_fly_sim.py — a MAVROS user's script (GUIDED, arm, takeoff to 5 m,
1 m/s east for 3 s on /mavros/setpoint_velocity/cmd_vel, pose checked). 127.0.0.1 only."""
import subprocess
import sys

from bridge_util import free_udp_port, start_bridge, stop_bridge
from conftest import ROOT, Proc, binary

SIM_PARAMS = ["--params-file", str(ROOT / "params" / "sim.yaml")]


def test_mavros_script_flies_plume_sim_through_the_bridge(isolated_net, tmp_path):
    sim_port = free_udp_port()
    sim = Proc([binary("plume_sim"), "--ros-args", *SIM_PARAMS, "-p", f"mavlink.bind:=127.0.0.1:{sim_port}",
                "-p", "start.airborne:=false", "-p", "render.enabled:=false"], tmp_path=tmp_path, name="plume_sim")
    bridge = None
    try:
        assert sim.wait_for(f"on 127.0.0.1:{sim_port}", 20), sim.text()  # MAVLink bound
        bridge, _ = start_bridge(tmp_path, sim_port)
        r = subprocess.run([sys.executable, str(ROOT / "scripts" / "mavros_fly_sim.py"), "--altitude", "5", "--speed", "1",
                            "--seconds", "3"], capture_output=True, text=True, timeout=150)
        print(r.stdout)
        assert r.returncode == 0, (f"script failed ({r.returncode})\n{r.stdout}\n{r.stderr}\n--- bridge ---\n"
                                   f"{bridge.text()[-3000:]}\n--- sim ---\n{sim.text()[-3000:]}")
        assert "OK: took off, flew east, holding" in r.stdout
    finally:
        if bridge is not None:
            stop_bridge(bridge)
        assert sim.stop() in (0, -2), sim.text()
        assert "panicked" not in sim.text()
