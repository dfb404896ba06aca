# Shared by scripts/launch_sim.sh and scripts/launch_drone.sh (sourced, not run): starting the
# nodes of the graph one by one, each waited for, logging, recording, and stopping them cleanly.
# The caller sets: name (for messages), out (the run's folder), STOP_ORDER (node names, first
# stopped first), then calls launch_setup NODE_BINARIES...

# launch_setup BINARY...: checks the binaries, loads the environment, prepares $out.
launch_setup() {
  bin=${PLUME_BIN_DIR:-target/release}
  for b in "$@"; do
    [[ -x $bin/$b ]] || { echo "$name: $bin/$b not built (scripts/setup.sh builds everything)" >&2; exit 1; }
  done
  # shellcheck source=/dev/null
  source .local/env.sh
  # Services answer Cyclone-based clients (ROS 2 on Cyclone DDS, plumetrack_ros) with this mapping.
  export RMW_IMPLEMENTATION=rmw_cyclonedds_cpp
  py=.venv/bin/python
  mkdir -p "$out/logs"
  : >"$out/launch.log"
  declare -gA pids=()
  trap stop_all EXIT
}

log() { echo "$name: $*" | tee -a "$out/launch.log"; }

# the mission tool, for the drone in the caller's $ns ("" = the root namespace)
mission() { $py -m plumetrack_ros.mission --ns "${ns:-}" "$@"; }

# stop_all: SIGINT to every started process in STOP_ORDER, SIGKILL after 10 s.
stop_all() {
  local n p
  for n in "${STOP_ORDER[@]}"; do
    p=${pids[$n]:-}
    [[ -n $p ]] || continue
    kill -INT "$p" 2>/dev/null || true
    for _ in $(seq 100); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$p" 2>/dev/null || true
    wait "$p" 2>/dev/null || true
    unset "pids[$n]"
  done
}

# start NAME READY_LINE ARGS...: starts node NAME with --ros-args ARGS (and -p NAME:=VALUE for
# each NAME:NAME:=VALUE in the caller's node_params), waits (20 s) for READY_LINE in its log
# ($out/logs/NAME.log); exits with its log's tail if it does not come up.
start() {
  local node=$1 ready=$2 p extra=()
  shift 2
  for p in ${node_params[@]+"${node_params[@]}"}; do
    [[ $p != "$node:"* ]] || extra+=(-p "${p#"$node:"}")
  done
  "$bin/$node" --ros-args "$@" "${extra[@]}" >"$out/logs/$node.log" 2>&1 &
  pids[$node]=$!
  for _ in $(seq 200); do
    grep -q -- "$ready" "$out/logs/$node.log" && { log "$node up"; return 0; }
    kill -0 "${pids[$node]}" 2>/dev/null || break
    sleep 0.1
  done
  log "$node did not come up; its log:"
  tail -n 20 "$out/logs/$node.log" | tee -a "$out/launch.log"
  exit 1
}

# record TOPIC...: records the topics to $out/bag (plumetrack_ros.bag) until stop_all.
record() {
  $py -m plumetrack_ros.bag record "$out/bag" "$@" >"$out/logs/recorder.log" 2>&1 &
  pids[recorder]=$!
  local last=${*: -1}
  for _ in $(seq 250); do grep -q "recording $last " "$out/logs/recorder.log" && break; sleep 0.1; done
  grep -q "recording $last " "$out/logs/recorder.log" || { log "the recorder did not start:"; cat "$out/logs/recorder.log"; exit 1; }
  log "recording $# topics to $out/bag"
}

# check_logs NAME...: 1 if a node's log shows a panic.
check_logs() {
  local n bad=0
  for n in "$@"; do
    ! grep -q "panicked" "$out/logs/$n.log" 2>/dev/null || { log "$n panicked"; bad=1; }
  done
  return $bad
}
