# mavlink_bridge: every parameter with its default (docs/nodes.md has ranges and meanings).
#   mavlink_bridge --ros-args --params-file params/mavlink_bridge.yaml
# The defaults talk to plume_sim (or ArduPilot SITL started with `--serial0 udpclient:127.0.0.1:14550`):
# the bridge binds 127.0.0.1:14550 and sends to the autopilot on 127.0.0.1:14555.
#
# Other flight controllers — replace fcu_url (and, for PX4, nothing else):
#   ArduPilot SITL, TCP (sim_vehicle.py's default SERIAL0):  fcu_url: "tcp://127.0.0.1:5760"
#   ArduPilot SITL through MAVProxy (`--out 127.0.0.1:14550`): fcu_url: "udp://127.0.0.1:14550@"
#   PX4 SITL (its onboard link, as MAVROS's px4.launch):     fcu_url: "udp://:14540@127.0.0.1:14557"
#   Pixhawk on USB:                                          fcu_url: "serial:///dev/ttyACM0:115200"
#   Pixhawk TELEM2 on a Raspberry Pi UART:                   fcu_url: "/dev/ttyAMA0:921600"
#   ...with RTS/CTS flow control:                            fcu_url: "serial-hwfc:///dev/ttyAMA0:921600"
#   own ids from the URL (MAVROS style):                     fcu_url: "udp://127.0.0.1:14550@127.0.0.1:14555/?ids=1,191"
# A ground station next to it (QGroundControl / MAVProxy listening on 14550 of the GCS host):
#   gcs_url: "udp://:14556@192.168.1.10:14550"   (bind 14556 here; any address works on a real network)
/**/mavlink_bridge:
  ros__parameters:
    fcu_url: "udp://127.0.0.1:14550@127.0.0.1:14555"
    gcs_url: ""                    # transparent forward of every frame both ways; "" = none
    system_id: 1                   # own ids: 1/191 = onboard computer
    component_id: 191
    tgt_system: 1                  # the FCU
    tgt_component: 1
    mavlink_version: 0             # 0 = auto: MAVLink 1 until the FCU speaks 2 (PX4); or 1 / 2
    conn:
      timeout: 10.0                # s without a heartbeat until /mavros/state connected = false
      heartbeat_rate: 1.0          # companion HEARTBEAT, Hz (0 = none)
      heartbeat_mav_type: "ONBOARD_CONTROLLER"
    cmd:
      command_ack_timeout: 5.0     # s to wait for each COMMAND_ACK
      use_comp_id_system_control: false
    setpoint_velocity:
      mav_frame: "LOCAL_NED"       # cmd_vel in ENU (map); BODY_NED: cmd_vel in FLU (base_link)
    safety:                        # not in MAVROS: the last line of defence (DESIGN §3)
      timeout_s: 0.5               # setpoint watchdog: one zero setpoint in GUIDED/OFFBOARD, then silence
      max_horizontal_mps: 2.5
      max_vertical_mps: 4.0
      max_yaw_rate_radps: 0.3
      stream_rate_hz: 20.0         # the last setpoint is re-sent at this rate (PX4 OFFBOARD needs > 2 Hz)
    local_position:
      frame_id: "map"
      child_frame_id: "base_link"
    global_position:
      frame_id: "map"
    imu:
      frame_id: "base_link"
    mount:
      frame_id: "base_link"
      gimbal_manager: false        # true: GIMBAL_MANAGER_SET_PITCHYAW instead of DO_MOUNT_CONTROL
    signing:
      key_file: ""                 # MAVLink 2 signing key, 64 hex digits; unsigned frames are then dropped
      link_id: 0
    diagnostics:
      period_s: 1.0
