#!/usr/bin/env bash
# The demo: a simulated tracking mission in scenario S, end to end. Sets up a fresh machine if
# needed (scripts/setup.sh), then scripts/launch_sim.sh — in a private network namespace (loopback
# only) — starts plume_sim (the drone hovering 40 m downwind in the plume, facing upwind, in
# LOITER), mavlink_bridge, smoke_perception (the shipped model), plume_controller (PID) and
# mission_supervisor; hands the vehicle over in GUIDED as the pilot does; tracks for 60 s (or to the
# source); stops everything; prints the paper's five metrics beside the paper's Table 1 row.
# Writes runs/demo/: report.json, timeseries.csv, topdown.png (the trajectory over the plume),
# bag/ (rosbag2 MCAP of masks, segments, commands, states, pose, ground truth), logs/.
#   scripts/demo.sh [--scenario UH] [--duration 90]    (other launch_sim.sh options pass through)
# Exits non-zero if the run ends in a failsafe or a node fails.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
[[ -f .local/env.sh && -x target/release/mission_supervisor && -x target/release/plume_sim ]] || scripts/setup.sh
rm -rf runs/demo
exec scripts/launch_sim.sh --scenario S --controller pid --duration 60 --bag --out runs/demo "$@"
