# mission_supervisor: every parameter with its default (docs/nodes.md has ranges and meanings).
#   mission_supervisor --ros-args --params-file params/mission_supervisor.yaml -p autostart:=true
/**/mission_supervisor:
  ros__parameters:
    autostart: false             # start at launch, as if supervisor/start were called
    rate_hz: 20.0                # /mavros/setpoint_velocity/cmd_vel while commanding
    duration_s: 0.0              # end the run this long after tracking began; 0 = no limit
    guided_modes: ["GUIDED", "OFFBOARD"]  # commands only in these /mavros/state modes
    hold_stream_while_waiting: true  # zero-velocity setpoints while waiting for the handover (PX4's OFFBOARD needs a stream)
    perception_timeout_s: 0.5    # HOLD when smoke/segment (by stamp) or controller/cmd_vel is older
    link_timeout_s: 1.0          # HOLD when disconnected or without local pose this long
    hold_timeout_s: 10.0         # FAILSAFE when a HOLD lasts longer
    smoke_lost_timeout_s: 2.0    # DONE when smoke is lost longer (the authors' end condition)
    min_height_m: 0.7            # never below this above home (the authors' value)
    min_height_margin_m: 0.3     # no descent commanded within this of it
    climb_mps: 0.5               # climb commanded below it (FAILSAFE)
    geofence_radius_m: 300.0     # FAILSAFE beyond this horizontal distance from home; 0 = off
    tracking_gimbal_pitch_deg: 0.0  # gimbal forward on entering tracking
    max_horizontal_mps: 2.5      # the authors' limits
    max_vertical_mps: 4.0
    state_period_s: 1.0          # supervisor/state on every change and at this period
    diagnostics_period_s: 1.0
