#!/usr/bin/env bash
# Launch the whole graph against the simulator and fly one tracking run — the paper's simulated
# run and field procedure: the drone hovers in the plume's dispersing region, facing upwind; the
# pilot hands it over in GUIDED; it tracks the plume until the duration, the source, or smoke lost
# for 2 s. Then everything is stopped cleanly and the run's metrics printed.
#
#   scripts/launch_sim.sh --scenario S --controller pid --duration 60 [--out runs/S-pid] [--seed 1] [--bag]
#
# Starts, each with its params/ file, waiting until each is up: plume_sim (params/sim.yaml +
# params/scenarios/<scenario>.yaml, airborne in LOITER), mavlink_bridge, smoke_perception (segment
# mode, the shipped model), plume_controller, mission_supervisor (autostart, duration). Hands over
# with /mavros/set_mode GUIDED, follows supervisor/state, stops the nodes (SIGINT) and prints the
# metrics of plume_sim's report. Writes to --out: report.json, timeseries.csv, topdown.png (the
# simulator's run report), logs/<node>.log, launch.log (every supervisor transition), and with
# --bag a rosbag2 MCAP bag of the run (bag/: masks, segments, commands, states, pose, ground truth;
# python -m plumetrack_ros.bag info/play reads it, as do rosbags and Foxglove).
# DDS stays on loopback: outside a private network namespace the script re-runs itself inside one
# (scripts/netns.sh). Exits 0 when the run ended in DONE, 1 on FAILSAFE, a node failing or a
# timeout, 2 on bad arguments.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

usage() { sed -n '2,/^set -e/{/^#/p}' "$0" | sed 's/^# \{0,1\}//'; exit 2; }
scenario=S controller=pid duration=60 seed=1 out="" bag=0
BAG_TOPICS=(/smoke/mask /smoke/segment /controller/cmd_vel /controller/action /supervisor/state /mavros/state
  /mavros/local_position/pose /mavros/setpoint_velocity/cmd_vel /sim/ground_truth /sim/metrics)
args=("$@")
while [[ $# -gt 0 ]]; do
  case "$1" in
    --scenario) scenario=${2:?}; shift 2 ;;
    --controller) controller=${2:?}; shift 2 ;;
    --duration) duration=${2:?}; shift 2 ;;
    --seed) seed=${2:?}; shift 2 ;;
    --out) out=${2:?}; shift 2 ;;
    --bag) bag=1; shift ;;
    -h|--help) usage ;;
    *) echo "launch_sim: unknown argument $1" >&2; usage ;;
  esac
done
[[ -f params/scenarios/$scenario.yaml ]] || { echo "launch_sim: no scenario $scenario (params/scenarios: $(cd params/scenarios && ls | sed 's/.yaml//' | tr '\n' ' '))" >&2; exit 2; }
[[ $controller == pid ]] || { echo "launch_sim: controller $controller not available (pid only: the DRL controller is not in this build)" >&2; exit 2; }
[[ $duration =~ ^[0-9]+([.][0-9]+)?$ ]] || { echo "launch_sim: --duration wants seconds, got $duration" >&2; exit 2; }
[[ $seed =~ ^[0-9]+$ ]] || { echo "launch_sim: --seed wants a non-negative integer, got $seed" >&2; exit 2; }
out=${out:-runs/$scenario-$controller-$(date +%Y%m%d-%H%M%S)}

ifaces=$(tail -n +3 /proc/net/dev | cut -d: -f1 | tr -d ' ' | sort | tr '\n' ' ')
if [[ $ifaces != "lo " ]]; then
  exec scripts/netns.sh "$0" "${args[@]}" --out "$out"
fi

bin=${PLUME_BIN_DIR:-target/release}
for b in plume_sim mavlink_bridge smoke_perception plume_controller mission_supervisor; do
  [[ -x $bin/$b ]] || { echo "launch_sim: $bin/$b not built (scripts/setup.sh builds everything)" >&2; exit 1; }
done
# shellcheck source=/dev/null
source .local/env.sh
export ROS_LOCALHOST_ONLY=1 RMW_IMPLEMENTATION=rmw_cyclonedds_cpp
py=.venv/bin/python
mission() { PYTHONPATH=scripts $py -m plumetrack_ros.mission "$@"; }
mkdir -p "$out/logs"
log() { echo "launch_sim: $*" | tee -a "$out/launch.log"; }
: >"$out/launch.log"

declare -A pids=()
stop_all() {
  # The recorder first (it writes the bag's metadata when it stops), the simulator last (its report).
  for n in recorder mission_supervisor plume_controller smoke_perception mavlink_bridge plume_sim; do
    local p=${pids[$n]:-}
    [[ -n $p ]] || continue
    kill -INT "$p" 2>/dev/null || true
    for _ in $(seq 100); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$p" 2>/dev/null || true
    wait "$p" 2>/dev/null || true
    unset "pids[$n]"
  done
}
trap stop_all EXIT

# start NAME READY_LINE ARGS...: starts a node, waits (20 s) for READY_LINE in its log.
start() {
  local name=$1 ready=$2; shift 2
  "$bin/$name" --ros-args "$@" >"$out/logs/$name.log" 2>&1 &
  pids[$name]=$!
  for _ in $(seq 200); do
    grep -q -- "$ready" "$out/logs/$name.log" && { log "$name up"; return 0; }
    kill -0 "${pids[$name]}" 2>/dev/null || break
    sleep 0.1
  done
  log "$name did not come up; its log:"; tail -n 20 "$out/logs/$name.log" | tee -a "$out/launch.log"; exit 1
}

log "scenario $scenario, controller $controller, $duration s; writing to $out"
start plume_sim "autopilot ready" --params-file params/sim.yaml --params-file "params/scenarios/$scenario.yaml" \
  -p seed:="$seed" -p autopilot.airborne_mode:=LOITER -p run.controller:="$controller" -p run.report_dir:="$out" \
  -p run.stop_at_source_m:=5.0
start mavlink_bridge "FCU link" --params-file params/mavlink_bridge.yaml
start smoke_perception "mode Segment" --params-file params/smoke_perception.yaml -p mode:=segment
start plume_controller "commands at" --params-file params/plume_controller.yaml -p controller:="$controller"
start mission_supervisor "setpoints at" --params-file params/mission_supervisor.yaml -p autostart:=true -p duration_s:="$duration"

mission wait WAIT_FOR_GUIDED --timeout 20 | tee -a "$out/launch.log"
if [[ $bag == 1 ]]; then
  PYTHONPATH=scripts $py -m plumetrack_ros.bag record "$out/bag" "${BAG_TOPICS[@]}" >"$out/logs/recorder.log" 2>&1 &
  pids[recorder]=$!
  for _ in $(seq 200); do grep -q "recording /sim/metrics" "$out/logs/recorder.log" && break; sleep 0.1; done
  grep -q "recording /sim/metrics" "$out/logs/recorder.log" || { log "the recorder did not start:"; cat "$out/logs/recorder.log"; exit 1; }
  log "recording ${#BAG_TOPICS[@]} topics to $out/bag"
fi
log "pilot: GUIDED"
mission set-mode GUIDED --timeout 15 | tee -a "$out/launch.log"
status=0
mission wait DONE,FAILSAFE --fail-on FAILSAFE --timeout "$(awk "BEGIN{print $duration + 30}")" | tee -a "$out/launch.log" || status=$?
[[ ${PIPESTATUS[0]} -eq 0 ]] || status=1
for n in "${!pids[@]}"; do
  kill -0 "${pids[$n]}" 2>/dev/null || { [[ $n == plume_sim ]] && log "plume_sim ended the run (source reached)" || { log "$n died"; status=1; }; }
done
stop_all
trap - EXIT
for n in plume_sim mavlink_bridge smoke_perception plume_controller mission_supervisor; do
  ! grep -q "panicked" "$out/logs/$n.log" || { log "$n panicked"; status=1; }
done
mission report "$out" | tee -a "$out/launch.log"
exit $status
