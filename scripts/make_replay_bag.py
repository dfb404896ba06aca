#!/usr/bin/env python3
"""Record the replay fixture: a simulated tracking run's masks and segments, and the golden
commands the controller's library makes from them.

    scripts/make_replay_bag.py [--seconds 8] [--out tests/fixtures/bags/replay_S]

Flies scripts/launch_sim.sh --scenario S --bag (the whole graph: simulator, bridge, perception
with the shipped model, controller, supervisor; in a private network namespace), keeps the first
`--seconds` of its /smoke/mask, /smoke/segment, /mavros/state and /mavros/local_position/pose
(plumetrack_ros.bag filter) as the committed bag OUT/, and writes OUT.golden.txt: every 20 Hz step
of the controller replaying that bag (`cargo run -p plume_controller --example replay`), and
OUT.responses.txt: its decision right after each segment (`--responses`).
tests replay it: nodes/controllers/tests/replay.rs (the library, twice, against the golden) and
tests/python/test_replay.py (the node, over DDS with the bag's /clock).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TOPICS = ["/smoke/mask", "/smoke/segment", "/mavros/state", "/mavros/local_position/pose"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--out", type=Path, default=ROOT / "tests" / "fixtures" / "bags" / "replay_S")
    a = ap.parse_args()
    env = {**os.environ, "PYTHONPATH": str(ROOT / "scripts")}
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"
        r = subprocess.run([str(ROOT / "scripts" / "launch_sim.sh"), "--scenario", "S", "--duration", str(a.seconds + 4), "--bag",
                            "--out", str(run)], cwd=ROOT)
        if not (run / "bag" / "metadata.yaml").exists():
            print(f"make_replay_bag: the run left no bag (launch_sim.sh exit {r.returncode})", file=sys.stderr)
            return 1
        if a.out.exists():
            shutil.rmtree(a.out)
        a.out.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run([str(ROOT / ".venv" / "bin" / "python"), "-m", "plumetrack_ros.bag", "filter", str(run / "bag"), str(a.out), *TOPICS,
                        "--duration", str(a.seconds)], check=True, env=env)
    def replay(*flags: str) -> str:
        return subprocess.run(["cargo", "run", "--quiet", "--release", "-p", "plume_controller", "--example", "replay", "--",
                               str(a.out / f"{a.out.name}_0.mcap"), *flags], check=True, capture_output=True, text=True, cwd=ROOT).stdout

    golden = replay()
    gpath = a.out.with_name(a.out.name + ".golden.txt")
    gpath.write_text(golden)
    a.out.with_name(a.out.name + ".responses.txt").write_text(replay("--responses"))
    steps = golden.splitlines()[1:]
    tracking = sum(1 for s in steps if s.split()[1] == "tracking")
    size = sum(f.stat().st_size for f in a.out.iterdir())
    print(f"make_replay_bag: {a.out} ({size / 1e6:.2f} MB), {gpath.name}: {len(steps)} steps, {tracking} tracking")
    return 0


if __name__ == "__main__":
    sys.exit(main())
