#!/usr/bin/env bash
# Launch the graph on a real vehicle's companion computer: the same nodes as launch_sim.sh without
# the simulator — mavlink_bridge to the flight controller, a camera source, smoke_perception,
# plume_controller, mission_supervisor — each with its params/ file, each waited for. The pilot
# flies to the plume, hovering, facing upwind, and hands over by switching to GUIDED (PX4:
# OFFBOARD); switching out of it takes the vehicle back at once. On PX4 the mission must be
# started first (--autostart, or python -m plumetrack_ros.mission start): the supervisor then
# streams zero-velocity setpoints, without which PX4 refuses OFFBOARD; switch after a second of
# it, with the RC's offboard switch or `python -m plumetrack_ros.mission set-mode OFFBOARD`
# (plumetrack mission set-mode OFFBOARD). Runs until Ctrl-C or SIGTERM
# (a shell that starts it in the background ignores its SIGINT: stop it with SIGTERM there),
# printing every supervisor transition, then stops the nodes cleanly.
#
#   scripts/launch_drone.sh --fcu-url serial:///dev/ttyACM0:115200 --camera-folder /data/frames
#   scripts/launch_drone.sh --fcu-url udp://:14540@127.0.0.1:14557 --camera external --autostart --bag
#
#   --fcu-url URL        the bridge's fcu_url (MAVROS syntax; params/mavlink_bridge.yaml lists examples)
#   --camera-folder DIR  image_folder_camera publishes DIR's .png frames (30 Hz, looping) as camera/image_raw
#   --camera external    another camera driver publishes camera/image_raw (rgb8/bgr8, e.g. a ROS 2
#                        v4l2_camera or usb_cam node on a machine with ROS 2)
#   --controller pid     the in-plume controller: pid, drl (the PPO policy) or auto
#   --autostart          start the mission at launch (else: python -m plumetrack_ros.mission start)
#   --duration S         end the run S seconds after tracking began (default 0: no limit)
#   --bag                record masks, segments, commands, states and pose to OUT/bag
#   --out DIR            logs (and the bag); default runs/drone-<date>
#   --ns /drone1         every node under this namespace (`__ns:=/drone1`): /drone1/mavros/state,
#                        /drone1/camera/image_raw, ...; several drones can then share one DDS domain
# DDS goes where ROS 2 settings send it (ROS_DOMAIN_ID, ROS_LOCALHOST_ONLY / ROS_AUTOMATIC_DISCOVERY_RANGE):
# the ground station on the same network sees every topic. Exits 0 after a clean stop, 1 if a node
# failed to start or died, 2 on bad arguments.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

usage() { sed -n '2,/^set -e/{/^#/p}' "$0" | sed 's/^# \{0,1\}//'; exit 2; }
fcu_url="" camera="" controller=pid autostart=false duration=0 bag=0 out="" ns=""
# relative to the drone's namespace
BAG_TOPICS=(smoke/mask smoke/segment controller/cmd_vel controller/action supervisor/state mavros/state
  mavros/local_position/pose mavros/setpoint_velocity/cmd_vel)
while [[ $# -gt 0 ]]; do
  case "$1" in
    --fcu-url) fcu_url=${2:?}; shift 2 ;;
    --camera-folder) camera=${2:?}; shift 2 ;;
    --camera) [[ ${2:-} == external ]] || { echo "launch_drone: --camera takes 'external' (or use --camera-folder DIR)" >&2; exit 2; }; camera=external; shift 2 ;;
    --controller) controller=${2:?}; shift 2 ;;
    --autostart) autostart=true; shift ;;
    --duration) duration=${2:?}; shift 2 ;;
    --bag) bag=1; shift ;;
    --out) out=${2:?}; shift 2 ;;
    --ns) ns=${2:?}; shift 2 ;;
    -h|--help) usage ;;
    *) echo "launch_drone: unknown argument $1" >&2; usage ;;
  esac
done
[[ -n $fcu_url ]] || { echo "launch_drone: --fcu-url is required" >&2; usage; }
[[ -n $camera ]] || { echo "launch_drone: a camera is required: --camera-folder DIR or --camera external" >&2; usage; }
[[ $camera == external || -d $camera ]] || { echo "launch_drone: no folder $camera" >&2; exit 2; }
[[ $controller =~ ^(pid|drl|auto)$ ]] || { echo "launch_drone: --controller wants pid, drl or auto, got '$controller'" >&2; exit 2; }
[[ $duration =~ ^[0-9]+([.][0-9]+)?$ ]] || { echo "launch_drone: --duration wants seconds, got $duration" >&2; exit 2; }
[[ -z $ns || $ns =~ ^(/[A-Za-z][A-Za-z0-9_]*)+$ ]] || { echo "launch_drone: --ns wants a ROS namespace such as /drone1, got '$ns'" >&2; exit 2; }
ns_args=(${ns:+-r "__ns:=$ns"})
out=${out:-runs/drone-${ns:+${ns//\//}-}$(date +%Y%m%d-%H%M%S)}

name=launch_drone
STOP_ORDER=(recorder mission_supervisor plume_controller smoke_perception image_folder_camera mavlink_bridge)
nodes=(mavlink_bridge smoke_perception plume_controller mission_supervisor)
[[ $camera == external ]] || nodes+=(image_folder_camera)
# shellcheck source=scripts/launch_common.sh
source scripts/launch_common.sh
launch_setup "${nodes[@]}"
stopping=0
trap 'stopping=1' INT TERM

log "fcu_url $fcu_url, camera $camera, controller $controller, namespace ${ns:-/}; writing to $out"
start mavlink_bridge "FCU link" "${ns_args[@]}" --params-file params/mavlink_bridge.yaml -p fcu_url:="$fcu_url"
if [[ $camera != external ]]; then
  start image_folder_camera "frames from" "${ns_args[@]}" --params-file params/image_folder_camera.yaml -p folder:="$camera"
fi
start smoke_perception "mode Segment" "${ns_args[@]}" --params-file params/smoke_perception.yaml -p mode:=segment
start plume_controller "commands at" "${ns_args[@]}" --params-file params/plume_controller.yaml -p controller:="$controller"
start mission_supervisor "setpoints at" "${ns_args[@]}" --params-file params/mission_supervisor.yaml -p autostart:="$autostart" -p duration_s:="$duration"
if [[ $bag == 1 ]]; then record "${BAG_TOPICS[@]/#/$ns/}"; fi
log "up; the pilot hands over with GUIDED (PX4: OFFBOARD, once the mission is started); Ctrl-C stops"
(exec $py -m plumetrack_ros.mission --ns "$ns" follow >>"$out/launch.log" 2>&1) &
pids[follower]=$!
tail -n +1 -f "$out/launch.log" --pid "${pids[follower]}" &
tailer=$!
status=0
while [[ $stopping == 0 ]]; do
  for n in "${nodes[@]}"; do
    kill -0 "${pids[$n]}" 2>/dev/null || { log "$n died; its log: $out/logs/$n.log"; status=1; stopping=1; }
  done
  sleep 0.5
done
log "stopping"
kill -TERM "${pids[follower]}" 2>/dev/null || true
unset "pids[follower]"
stop_all
trap - EXIT
kill "$tailer" 2>/dev/null || true
check_logs "${nodes[@]}" || status=1
exit $status
