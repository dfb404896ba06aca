"""The committed replay fixture (tests/fixtures/bags/replay_S: masks and segments of a simulated
run, scripts/make_replay_bag.py) played over DDS with its /clock (plumetrack_ros.bag play --clock)
into the plume_controller process running on sim time: every command it sends is, exactly, one the
controller's library made from the same bag right after one of its segments (the golden
tests/fixtures/bags/replay_S.responses.txt; the node's 20 Hz steps fall on another phase than the
library's, so which segments they act on differs). nodes/controllers/tests/replay.rs checks the
library against the goldens line by line."""
import os
import subprocess
import sys
import time

import numpy as np

from conftest import ROOT, Proc, binary
from plumetrack_ros.dds import RELIABLE, RosParticipant, wait_matched
from plumetrack_ros.msgdefs import to_json

BAGS = ROOT / "tests" / "fixtures" / "bags"


def golden(name: str):
    """(forward, left, up, eh, ev) as float32, and whether smoke was visible, per golden line."""
    out = []
    for line in (BAGS / name).read_text().splitlines()[1:]:
        f = line.split()
        out.append((tuple(np.float32(float(x)) for x in f[2:7]), f[1] == "tracking"))
    return out


def test_the_node_replays_the_bag_as_its_library_does(isolated_net, tmp_path):
    steps = golden("replay_S.golden.txt")
    expected = set(golden("replay_S.responses.txt"))
    node = Proc([binary("plume_controller"), "--ros-args", "--params-file", str(ROOT / "params" / "plume_controller.yaml"),
                 "-p", "use_sim_time:=true"], tmp_path=tmp_path, name="controller")
    try:
        assert node.wait_for("commands at", 20), node.text()
        part = RosParticipant()
        actions = part.subscriber("/controller/action", "plume_msgs/msg/ControllerAction", RELIABLE)
        player = subprocess.Popen([sys.executable, "-m", "plumetrack_ros.bag", "play", str(BAGS / "replay_S"), "--clock", "--delay", "2.0"],
                                  env={**os.environ, "PYTHONPATH": str(ROOT / "scripts")}, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        assert wait_matched(actions, 15), node.text()
        got = []
        while player.poll() is None:
            got += [to_json("plume_msgs/msg/ControllerAction", a) for a in actions.take(N=64)]
            time.sleep(0.01)
        time.sleep(0.3)
        got += [to_json("plume_msgs/msg/ControllerAction", a) for a in actions.take(N=64)]
        assert player.returncode == 0, player.stdout.read()
    finally:
        assert node.stop() in (0, -2), node.text()
    moving = [a for a in got if a["smoke_visible"] or a["forward_mps"] != 0.0]
    assert len(moving) >= 0.8 * sum(1 for (c, v) in steps if v or c[0] != 0), (len(moving), len(steps))
    for a in moving:
        key = (tuple(np.float32(a[k]) for k in ("forward_mps", "left_mps", "up_mps", "eh", "ev")), a["smoke_visible"])
        assert key in expected, f"command {key} is not one the library made from this bag"
    seen = {(tuple(np.float32(a[k]) for k in ("forward_mps", "left_mps", "up_mps", "eh", "ev")), a["smoke_visible"]) for a in moving}
    tracked = {s for s in expected if s[1]}
    assert len(seen & tracked) >= 0.5 * len(tracked), f"{len(seen & tracked)} of {len(tracked)} tracking commands seen"
