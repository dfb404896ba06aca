#!/usr/bin/env bash
# The demo: the simulator flown the MAVROS way. In a private network namespace (loopback only):
# plume_sim (ArduCopter on the ground, disarmed; camera off to spare the CPU), mavlink_bridge in
# front of it with params/mavlink_bridge.yaml, and scripts/mavros_fly_sim.py — a MAVROS user's
# script — setting GUIDED, arming, taking off to 5 m and flying east at 1 m/s on
# /mavros/setpoint_velocity/cmd_vel. Then perception: plume_sim hovering in the plume with its
# 30 Hz camera feeding smoke_perception (the shipped segmentation model), rate and latency
# printed by scripts/bench_perception_node.py. Then the talker/listener runtime demo (parameters
# read and set over DDS). Exits non-zero if the flight fails or perception falls behind.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
[[ -f .local/env.sh && -x target/release/mavlink_bridge && -x target/release/plume_sim ]] || scripts/setup.sh
# shellcheck source=/dev/null
source .local/env.sh
exec scripts/netns.sh bash -c '
  set -euo pipefail
  export RMW_IMPLEMENTATION=rmw_cyclonedds_cpp
  py=.venv/bin/python
  logs=$(mktemp -d)
  pids=()
  cleanup() { for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done; wait || true; }
  trap cleanup EXIT
  echo "--- plume_sim (logs in $logs) and mavlink_bridge"
  target/release/plume_sim --ros-args --params-file params/sim.yaml -p start.airborne:=false \
      -p render.enabled:=false >"$logs/plume_sim.log" 2>&1 &
  pids+=($!)
  target/release/mavlink_bridge --ros-args --params-file params/mavlink_bridge.yaml >"$logs/mavlink_bridge.log" 2>&1 &
  pids+=($!)
  echo "--- scripts/mavros_fly_sim.py: GUIDED, arm, take off to 5 m, 1 m/s east for 3 s"
  if ! $py scripts/mavros_fly_sim.py --altitude 5 --speed 1 --seconds 3; then
    echo "--- flight failed; bridge log:"; tail -n 30 "$logs/mavlink_bridge.log"; exit 1
  fi
  echo "--- what the bridge logged"
  grep -E "FCU|accepted|watchdog" "$logs/mavlink_bridge.log" | cut -c1-160 || true
  cleanup; trap - EXIT
  echo "--- perception: plume_sim in the plume, camera 30 Hz -> smoke_perception (segment, models/smoke_seg_320x256.onnx)"
  $py scripts/bench_perception_node.py --seconds 10
  echo "--- runtime demo: talker in /drone1 with params/talker.yaml, a listener, parameters over DDS"
  target/release/talker --ros-args -r __ns:=/drone1 --params-file params/talker.yaml -p rate_hz:=2.0 &
  talker=$!
  target/release/listener --ros-args -r __ns:=/drone1 -p max_count:=6 &
  listener=$!
  sleep 1
  $py -m plumetrack_ros.params dump /drone1/talker
  echo "--- set rate_hz 5.0"
  $py -m plumetrack_ros.params set /drone1/talker rate_hz 5.0
  echo "--- set rate_hz 500 (out of range)"
  $py -m plumetrack_ros.params set /drone1/talker rate_hz 500 || true
  wait $listener
  kill -INT $talker
  wait $talker || true
'
