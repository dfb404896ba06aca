"""scripts/launch_sim.sh end to end, in the private network namespace, as the done-means of the
closed loop: the whole graph (plume_sim, mavlink_bridge, smoke_perception with the shipped model,
plume_controller, mission_supervisor) flies 60 s runs handed over in GUIDED.
- scenario S with the PID, started 70 m downwind so that the source is not reached within the
  60 s: the drone stays inside the plume (t_R >= 80 %) and the run ends by its duration;
- scenario UH (the unsteady wind), from the default start 40 m downwind: the run completes
  without a failsafe (it reaches the source).
Each run's report.json, timeseries.csv, topdown.png and logs are checked to exist."""
import json
import subprocess

import pytest

from conftest import ROOT


def launch(tmp_path, scenario: str, *extra: str, duration: int = 60):
    out = tmp_path / f"run_{scenario}"
    r = subprocess.run([str(ROOT / "scripts" / "launch_sim.sh"), "--scenario", scenario, "--controller", "pid", "--duration", str(duration),
                        "--out", str(out), *extra], capture_output=True, text=True, timeout=duration + 120)
    print(r.stdout)
    report = json.loads((out / "report.json").read_text()) if (out / "report.json").exists() else None
    return r, out, report


@pytest.mark.parametrize("scenario", ["S", "UH"])
def test_a_60_s_tracking_run(isolated_net, tmp_path, scenario):
    extra = ["--sim-param", "start.position_m:=[0.0,70.0,4.0]"] if scenario == "S" else []
    r, out, report = launch(tmp_path, scenario, *extra)
    assert r.returncode == 0, f"{r.stdout}\n{r.stderr}"
    assert "FAILSAFE" not in r.stdout
    assert report is not None, r.stdout
    for f in ("timeseries.csv", "topdown.png", "launch.log"):
        assert (out / f).exists(), f
    assert report["scenario"] == scenario and report["controller"] == "pid"
    assert report["samples"] >= 150, f"{report['samples']} samples: the run did not last (5 Hz over 30 s is 150)"
    if scenario == "S":
        log = (out / "launch.log").read_text()
        assert "DONE (duration of 60.0 s reached)" in log, log
        assert report["metrics"]["t_r_pct"] >= 80.0, report["metrics"]
