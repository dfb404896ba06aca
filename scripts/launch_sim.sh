#!/usr/bin/env bash
# Launch the whole graph against the simulator and fly one tracking run — the paper's simulated
# run and field procedure: the drone hovers in the plume's dispersing region, facing upwind; the
# pilot hands it over (GUIDED on ArduPilot, OFFBOARD on PX4); it tracks the plume until the
# duration, the source, or smoke lost for 2 s. Then everything is stopped cleanly and the run's
# metrics printed.
#
#   scripts/launch_sim.sh --scenario S --controller pid|drl|auto --duration 60 [--out runs/S-pid] [--seed 1] [--bag]
#                         [--autopilot ardupilot|px4]   (the simulated autopilot; its hold and handover modes
#                                                        come from its mode table: LOITER -> GUIDED, AUTO.LOITER -> OFFBOARD)
#                         [--pilot-takeback S]   (S s into tracking the pilot switches back to the hold mode: the
#                                                 supervisor must stop commanding; the run ends 2 s later)
#                         [--scenario-file my_wind.yaml]   (any wind in the params/scenarios format, instead of --scenario)
#                         [--random-start]   (the start drawn from --seed as plume_eval draws it: start.* in params/sim.yaml)
#                         [--model my_seg.onnx]   (a segmentation model in place of the shipped one)
#                         [--mission tracking|full]   (full: the paper's two phases from a start drawn high above
#                                                      the plume by --seed, gimbal down: search, flow survey (smoke_flow),
#                                                      upwind alignment, box-guided descent, then tracking)
#                         [--sim-param NAME:=VALUE ...]   (plume_sim parameters, e.g. start.position_m:=[0.0,70.0,4.0])
#                         [--param NODE:NAME:=VALUE ...]   (any node's parameter, e.g. plume_controller:pid.kh:=2.0)
#                         [--dashboard PORT]   (the live web dashboard on http://127.0.0.1:PORT; its URL with the token is printed)
#                         [--ns /drone1]   (every node under this namespace, as `__ns:=/drone1`: /drone1/mavros/state,
#                                           /drone1/supervisor/state, ...; the default is the root namespace)
#                         [--mavlink-port P]   (the simulated autopilot's UDP port, default 14555; the bridge binds
#                                               P - 5: give each drone of one DDS domain its own)
#
# Starts, each with its params/ file, waiting until each is up: plume_sim (params/sim.yaml +
# params/scenarios/<scenario>.yaml, airborne in the hold mode), mavlink_bridge, smoke_perception (segment
# mode, the shipped model), plume_controller, mission_supervisor (autostart, duration). Hands over
# with /mavros/set_mode GUIDED or OFFBOARD (on PX4 once the supervisor's hold stream has run for
# 1.5 s: PX4 refuses OFFBOARD without one), follows supervisor/state, stops the nodes (SIGINT) and prints the
# metrics of plume_sim's report. Writes to --out: report.json, timeseries.csv, observer.png,
# photo.png and observer.json (the simulator's run report), topdown.png (scripts/plot_eval.py: the
# trajectory over both observers' views, axes in metres), logs/<node>.log, launch.log (every supervisor transition), and with
# --bag a rosbag2 MCAP bag of the run (bag/: masks, segments, commands, states, pose, ground truth;
# python -m plumetrack_ros.bag info/play reads it, as do rosbags and Foxglove). With --dashboard,
# plumetrack dashboard runs next to the nodes, on a Unix socket ($out/dashboard.sock) that a relay
# started before the network namespace serves on 127.0.0.1:PORT, so a browser on this machine
# reaches it (docs/ground_station.md).
# Two drones share one DDS domain by namespace: run two launches, each with its --ns and --mavlink-port,
# inside one network namespace (scripts/netns.sh bash -c '...'). DDS stays on loopback: outside a private
# network namespace the script re-runs itself inside one (scripts/netns.sh).
# Exits 0 when the run ended in DONE or plume_sim ended it (exit status 0: the source reached, or its
# run.duration_s), 1 on FAILSAFE, a node dying (named with its exit status), a node failing or a
# timeout, 2 on bad arguments.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

usage() { sed -n '2,/^set -e/{/^#/p}' "$0" | sed 's/^# \{0,1\}//'; exit 2; }
scenario=S scenario_file="" controller=pid duration=60 seed=1 out="" bag=0 model="" sim_params=() node_params=() dashboard="" autopilot=ardupilot takeback="" mission=tracking ns="" mavlink_port=14555
# relative to the drone's namespace
BAG_TOPICS=(smoke/mask smoke/segment controller/cmd_vel controller/action supervisor/state mavros/state
  mavros/local_position/pose mavros/setpoint_velocity/cmd_vel sim/ground_truth sim/metrics)
args=("$@")
while [[ $# -gt 0 ]]; do
  case "$1" in
    --scenario) scenario=${2:?}; shift 2 ;;
    --scenario-file) scenario_file=${2:?}; shift 2 ;;
    --random-start) sim_params+=(-p start.random:=true); shift ;;
    --controller) controller=${2:?}; shift 2 ;;
    --duration) duration=${2:?}; shift 2 ;;
    --seed) seed=${2:?}; shift 2 ;;
    --out) out=${2:?}; shift 2 ;;
    --bag) bag=1; shift ;;
    --model) model=${2:?}; shift 2 ;;
    --sim-param) sim_params+=(-p "${2:?}"); shift 2 ;;
    --param) [[ ${2:-} =~ ^[a-z_]+:[A-Za-z0-9_.]+:= ]] || { echo "launch_sim: --param wants NODE:NAME:=VALUE, got '${2:-}'" >&2; exit 2; }
      node_params+=("$2"); shift 2 ;;
    --dashboard) dashboard=${2:?}; shift 2 ;;
    --autopilot) autopilot=${2:?}; shift 2 ;;
    --pilot-takeback) takeback=${2:?}; shift 2 ;;
    --mission) mission=${2:?}; shift 2 ;;
    --ns) ns=${2:?}; shift 2 ;;
    --mavlink-port) mavlink_port=${2:?}; shift 2 ;;
    -h|--help) usage ;;
    *) echo "launch_sim: unknown argument $1" >&2; usage ;;
  esac
done
if [[ -n $scenario_file ]]; then
  # checked as plume_sim reads it: one line naming the file and the key at fault
  checked=$("${PLUME_BIN_DIR:-target/release}/plume_eval" --check-scenario "$scenario_file" 2>&1) || { echo "launch_sim: ${checked#plume_eval: }" >&2; exit 2; }
  scenario=${checked##*: scenario }
else
  [[ -f params/scenarios/$scenario.yaml ]] || { echo "launch_sim: no scenario $scenario (params/scenarios: $(cd params/scenarios && ls | sed 's/.yaml//' | tr '\n' ' '); or --scenario-file PATH)" >&2; exit 2; }
  scenario_file=params/scenarios/$scenario.yaml
fi
[[ $controller =~ ^(pid|drl|auto)$ ]] || { echo "launch_sim: --controller wants pid, drl or auto, got '$controller'" >&2; exit 2; }
[[ $duration =~ ^[0-9]+([.][0-9]+)?$ ]] || { echo "launch_sim: --duration wants seconds, got $duration" >&2; exit 2; }
[[ $seed =~ ^[0-9]+$ ]] || { echo "launch_sim: --seed wants a non-negative integer, got $seed" >&2; exit 2; }
[[ -z $dashboard || $dashboard =~ ^[0-9]+$ ]] || { echo "launch_sim: --dashboard wants a TCP port, got $dashboard" >&2; exit 2; }
[[ -z $takeback || $takeback =~ ^[0-9]+([.][0-9]+)?$ ]] || { echo "launch_sim: --pilot-takeback wants seconds, got $takeback" >&2; exit 2; }
[[ $mission =~ ^(tracking|full)$ ]] || { echo "launch_sim: --mission wants tracking or full, got '$mission'" >&2; exit 2; }
[[ $mission == tracking || -z $takeback ]] || { echo "launch_sim: --pilot-takeback is for tracking missions" >&2; exit 2; }
[[ -z $ns || $ns =~ ^(/[A-Za-z][A-Za-z0-9_]*)+$ ]] || { echo "launch_sim: --ns wants a ROS namespace such as /drone1, got '$ns'" >&2; exit 2; }
[[ $mavlink_port =~ ^[0-9]+$ ]] && (( mavlink_port >= 1029 && mavlink_port <= 65535 )) \
  || { echo "launch_sim: --mavlink-port wants a UDP port in 1029-65535 (the bridge binds it - 5), got '$mavlink_port'" >&2; exit 2; }
bridge_port=$((mavlink_port - 5))
ns_args=(${ns:+-r "__ns:=$ns"})
perception_mode=segment first_state=TRACKING descent_s=0 nodes=(plume_sim mavlink_bridge smoke_perception plume_controller mission_supervisor)
if [[ $mission == full ]]; then
  # drawn above the plume; the smoke textured while the camera looks down (optical flow needs it;
  # the shipped segmentation model was trained on smooth smoke: plume_eval --mission full does the same)
  sim_params+=(-p start.random:=true -p start.mode:=above -p render.smoke_texture:=0.5 -p render.smoke_texture_max_pitch_deg:=-45.0
    -p run.score_from:=TRACKING)
  # the supervisor sets perception's mode from here on
  perception_mode=detect first_state=SEARCH,FLOW_SURVEY,ALIGN_UPWIND,DESCEND descent_s=390 nodes+=(smoke_flow)
fi
# the autopilot's hold and handover modes, from its mode table (mavlink_wire::modes, exported in graph.json)
modes=$(.venv/bin/python -c 'import sys; from plumetrack_ros.names import AUTOPILOTS as A
a = A.get(sys.argv[1]); a and print(a["hold"], a["handover"])' "$autopilot")
[[ -n $modes ]] || { echo "launch_sim: --autopilot wants ardupilot or px4, got '$autopilot'" >&2; exit 2; }
read -r hold_mode handover_mode <<<"$modes"
out=${out:-runs/${ns:+${ns//\//}-}$scenario-$controller-$(date +%Y%m%d-%H%M%S)}

if [[ -n $dashboard && ${PLUME_DASHBOARD_RELAYED:-} != 1 ]]; then
  # outside the namespace the graph will run in: 127.0.0.1:PORT relayed to the dashboard's socket
  # for as long as this launch (its process id stays through the exec below) runs
  mkdir -p "$out/logs"
  .venv/bin/python -m plumetrack_ros.serving forward --listen "127.0.0.1:$dashboard" --unix "$out/dashboard.sock" \
    --while-pid $$ >"$out/logs/dashboard_relay.log" 2>&1 &
  export PLUME_DASHBOARD_RELAYED=1
fi

ifaces=$(tail -n +3 /proc/net/dev | cut -d: -f1 | tr -d ' ' | sort | tr '\n' ' ')
if [[ $ifaces != "lo " ]]; then
  exec scripts/netns.sh "$0" "${args[@]}" --out "$out"
fi

name=launch_sim
STOP_ORDER=(recorder mission_supervisor plume_controller smoke_flow smoke_perception mavlink_bridge plume_sim)
# shellcheck source=scripts/launch_common.sh
source scripts/launch_common.sh
launch_setup "${nodes[@]}"
export ROS_LOCALHOST_ONLY=1

log "scenario $scenario, controller $controller, $duration s, autopilot $autopilot, mission $mission, namespace ${ns:-/}, MAVLink 127.0.0.1:$bridge_port <-> 127.0.0.1:$mavlink_port; writing to $out"
start plume_sim "autopilot ready" "${ns_args[@]}" --params-file params/sim.yaml --params-file "$scenario_file" -p scenario:="$scenario" \
  -p seed:="$seed" -p autopilot.flavour:="$autopilot" -p autopilot.airborne_mode:="$hold_mode" \
  -p run.controller:="$controller" -p run.report_dir:="$out" \
  -p run.stop_at_source_m:=5.0 -p mavlink.bind:="127.0.0.1:$mavlink_port" "${sim_params[@]}"
start mavlink_bridge "FCU link" "${ns_args[@]}" --params-file params/mavlink_bridge.yaml -p fcu_url:="udp://127.0.0.1:$bridge_port@127.0.0.1:$mavlink_port"
start smoke_perception "mode ${perception_mode^}" "${ns_args[@]}" --params-file params/smoke_perception.yaml -p mode:="$perception_mode" ${model:+-p segment.model:="$model"}
[[ $mission != full ]] || start smoke_flow "pairs" "${ns_args[@]}" --params-file params/smoke_flow.yaml
start plume_controller "commands at" "${ns_args[@]}" --params-file params/plume_controller.yaml -p controller:="$controller"
start mission_supervisor "setpoints at" "${ns_args[@]}" --params-file params/mission_supervisor.yaml -p autostart:=true -p duration_s:="$duration" -p mission:="$mission"
if [[ -n $dashboard ]]; then
  STOP_ORDER=(dashboard "${STOP_ORDER[@]}")
  # its log holds the URL with the token: readable by this user only, and kept out of launch.log
  (umask 077; exec $py -m plumetrack_ros.dashboard --ns "$ns" --unix "$out/dashboard.sock" --port "$dashboard" >"$out/logs/dashboard.log" 2>&1) &
  pids[dashboard]=$!
  for _ in $(seq 100); do grep -q "open http" "$out/logs/dashboard.log" && break; sleep 0.1; done
  grep -q "open http" "$out/logs/dashboard.log" || { log "the dashboard did not start:"; cat "$out/logs/dashboard.log"; exit 1; }
  log "dashboard up on 127.0.0.1:$dashboard (its URL, with the token, is in $out/logs/dashboard.log)"
  echo "$name: dashboard: $(grep -o 'open http.*' "$out/logs/dashboard.log")"
fi

mission wait WAIT_FOR_GUIDED --timeout 20 | tee -a "$out/launch.log"
if [[ $bag == 1 ]]; then record "${BAG_TOPICS[@]/#/$ns/}"; fi
# PX4 accepts OFFBOARD only once setpoints have streamed for a second (the supervisor's hold
# stream began with WAIT_FOR_GUIDED); ArduCopter takes GUIDED at once
[[ $autopilot != px4 ]] || sleep 1.5
log "pilot: $handover_mode"
mission set-mode "$handover_mode" --timeout 15 | tee -a "$out/launch.log"
mission wait "$first_state" --timeout 10 >>"$out/launch.log" 2>&1 || { log "the handover to $handover_mode was not taken: no $first_state within 10 s"; exit 1; }
status=0 mission_ok=1 sim_ended=0
if [[ -n $takeback ]]; then
  sleep "$takeback"
  log "pilot: $hold_mode (takes the vehicle back)"
  mission set-mode "$hold_mode" --timeout 10 | tee -a "$out/launch.log"
  # the supervisor stops commanding at its first step after /mavros/state shows the mode (heartbeats
  # come at 1 Hz): within 3 s, by the reason that names the mode (the first WAIT_FOR_GUIDED has another)
  if mission wait WAIT_FOR_GUIDED --reason "vehicle in $hold_mode" --timeout 3 >>"$out/launch.log" 2>&1; then
    log "the supervisor gave the vehicle back: WAIT_FOR_GUIDED"
    # the run ends 2 s later, so that its logs and bag show what reaches the vehicle in the hold
    sleep 2
  else
    log "the supervisor did not give the vehicle back"
    status=1
  fi
else
  # Until DONE or FAILSAFE, or until plume_sim ends the run itself (the source reached).
  (exec $py -m plumetrack_ros.mission --ns "$ns" wait DONE,FAILSAFE --fail-on FAILSAFE \
    --timeout "$(awk "BEGIN{print $duration + $descent_s + 30}")" >>"$out/launch.log" 2>&1) &
  waiter=$!
  tail -n 0 -f "$out/launch.log" --pid "$waiter" &
  tailer=$!
  while kill -0 "$waiter" 2>/dev/null && kill -0 "${pids[plume_sim]}" 2>/dev/null; do sleep 0.2; done
  kill -0 "${pids[plume_sim]}" 2>/dev/null || kill "$waiter" 2>/dev/null || true
  wait "$waiter" || mission_ok=0
  wait "$tailer" 2>/dev/null || true
fi
# a node gone before the stop died, except plume_sim gone with exit status 0: it ended the run
# itself (the source reached), also where that came with the mission's own end
for n in "${!pids[@]}"; do
  kill -0 "${pids[$n]}" 2>/dev/null && continue
  rc=0 && wait "${pids[$n]}" || rc=$?
  if [[ $n == plume_sim && $rc == 0 ]]; then
    sim_ended=1
    log "plume_sim ended the run: $(grep -o 'run finished at .*' "$out/logs/plume_sim.log" || echo 'it stopped')"
    continue
  fi
  log "$n died (exit status $rc)"
  status=1
done
[[ $mission_ok == 1 || $sim_ended == 1 ]] || status=1
stop_all
trap - EXIT
check_logs "${nodes[@]}" || status=1
mission report "$out" | tee -a "$out/launch.log"
if [[ -f $out/observer.json ]]; then
  $py scripts/plot_eval.py run "$out" >/dev/null || { log "the top-down plot failed"; status=1; }
fi
exit $status
