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
    # the full mission (mission: full): search, flow survey, upwind alignment, descent, then tracking
    mission: "tracking"          # tracking: start in the plume; full: the paper's two phases
    perception:
      node: "smoke_perception"   # its mode is set through <node>/set_parameters
      resend_s: 0.5              # an unanswered request is sent again after this
    search:
      gimbal_pitch_deg: -90.0    # straight down in the descending phase
      speed_mps: 2.0             # along an outward spiral at constant height
      spacing_m: 25.0            # between turns (under the 30 m-high footprint, 34 m)
      max_time_s: 240.0          # DONE when no box was seen this long
      min_box_score: 0.4         # the authors' detection confidence
      box_timeout_s: 0.5         # a box older than this (by stamp) is not seen
    survey:                      # the authors' earlier code: >= 10 samples over >= 10 s, give up after 30 s
      min_samples: 10
      min_time_s: 10.0
      max_time_s: 30.0           # then descend with the heading kept
      min_stability: 0.8         # mean resultant length of the flow directions
      hold_box: true             # keep the box centred in the survey and the alignment (false: hover in place, the authors')
    align:                       # the authors' earlier code
      yaw_rate_radps: 0.2
      fine_yaw_rate_radps: 0.04  # within fine_within_rad of upwind
      fine_within_rad: 0.5
      tolerance_rad: 0.05
    descend:                     # DESIGN §4, the authors' simulation values, steering in metres (gain_per_m)
      guided_above_m: 15.0       # above: the box steers, and a lost box means REACQUIRE
      steer_when_low: true       # below: the same, and a box lost off to the side too (false: straight down, the authors' law)
      tracking_height_m: 6.5     # gimbal forward, perception segmenting, TRACKING
      descent_mps: 3.0
      box_ev: 0.10               # box centre held at cy = 0.40 (not with gain_per_m while the box spans the image's height)
      gain: 5.0                  # the authors' law: forward (ev - box_ev) * gain, left -eh * gain (m/s per image fraction)
      gain_per_m: 1.0            # > 0: the box's offset on the ground (image error x footprint at the height) at this m/s per m, instead of gain
      camera_hfov_deg: 75.0      # the gimbal camera's fields of view (the simulator's: 640x480, fx = fy = 417 px)
      camera_vfov_deg: 59.8
      over_box_within: 0.5       # full descent speed while straight below is within this middle share of the box's width, a hover at its side (1: anywhere)
      chase_upwind_mps: 1.0      # upwind while slowed off a full-height box (gain_per_m > 0), and in REACQUIRE; once facing upwind
      box_lost_s: 1.0            # REACQUIRE when no box this long (low: only one lost off to the side)
    reacquire:
      climb_mps: 1.5
      toward_last_mps: 2.5       # toward the side of the image where the box was last seen
      max_climb_m: 25.0          # HOLD when this much climbing did not bring the box back
      max_retries: 8             # HOLD at a loss after this many returns to the descent
