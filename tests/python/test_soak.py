"""The soak run, short: scripts/soak.sh --minutes 3 (the 30-minute run's figures are in
docs/results.md). The whole graph holds the drone tracking in scenario S; the script fails when a
node's memory grows by more than 5 MiB after the first minute, a topic's steady rate leaves
0.5-1.5 x its median, a node logs more than a warning a minute, or the run does not last."""
import json
import subprocess

from conftest import ROOT


def test_a_3_minute_soak(isolated_net, tmp_path):
    out = tmp_path / "soak"
    r = subprocess.run([str(ROOT / "scripts" / "soak.sh"), "--minutes", "3", "--out", str(out)], capture_output=True, text=True, timeout=420)
    print(r.stdout)
    report = json.loads((out / "soak.json").read_text())
    assert r.returncode == 0, f"{r.stdout}\n{r.stderr}"
    assert not report["problems"], report["problems"]
    assert set(report["nodes"]) == {"plume_sim", "mavlink_bridge", "smoke_perception", "plume_controller", "mission_supervisor"}, report["nodes"]
    for topic in ("/smoke/segment", "/controller/action", "/mavros/local_position/pose", "/supervisor/state", "/mavros/state"):
        assert topic in report["rates_hz"], f"{topic} not followed: {sorted(report['rates_hz'])}"
    assert (out / "rss.png").exists()
