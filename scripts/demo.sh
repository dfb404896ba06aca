#!/usr/bin/env bash
# The runtime demo (until the simulator's plume demo replaces it): in a private network
# namespace, a talker in /drone1 with params/talker.yaml, a listener, and a Cyclone DDS
# parameter client that reads, changes and (out of range) fails to change rate_hz.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
[[ -f .local/env.sh && -x target/release/talker ]] || scripts/setup.sh
# shellcheck source=/dev/null
source .local/env.sh
exec scripts/netns.sh bash -c '
  set -euo pipefail
  export RMW_IMPLEMENTATION=rmw_cyclonedds_cpp
  py=.venv/bin/python
  target/release/talker --ros-args -r __ns:=/drone1 --params-file params/talker.yaml -p rate_hz:=2.0 &
  talker=$!
  target/release/listener --ros-args -r __ns:=/drone1 -p max_count:=6 &
  listener=$!
  sleep 1
  echo "--- parameters of /drone1/talker"
  $py -m plumetrack_ros.params dump /drone1/talker
  echo "--- set rate_hz 5.0"
  $py -m plumetrack_ros.params set /drone1/talker rate_hz 5.0
  echo "--- set rate_hz 500 (out of range)"
  $py -m plumetrack_ros.params set /drone1/talker rate_hz 500 || true
  wait $listener
  kill -INT $talker
  wait $talker || true
'
