# plume_sim: every parameter with its default. Give a scenario file after this one:
#   plume_sim --ros-args --params-file params/sim.yaml --params-file params/scenarios/UH.yaml
# docs/simulator.md explains the model and where each value comes from; docs/nodes.md lists ranges.
/**/plume_sim:
  ros__parameters:
    scenario: "S"                 # label written into reports (the scenario file sets it)
    seed: 1                       # plume turbulence (and look, see render.look_seed)
    real_time_factor: 1.0         # simulated s per wall s; 0 = as fast as possible (needs clock.publish)
    physics_rate_hz: 100.0
    ground_truth_rate_hz: 10.0    # sim/ground_truth and sim/metrics
    plume_map_rate_hz: 1.0        # sim/plume_map (nav_msgs/OccupancyGrid of the observer image); 0 = off
    spin_up_s: -1.0               # plume released before t = 0; negative = one lifetime
    clock:
      publish: false              # publish /clock and stamp with sim time (others: use_sim_time:=true)
    run:
      duration_s: 0.0             # 0 = until SIGINT/SIGTERM
      stop_at_source_m: 0.0       # stop when this close (horizontally) to the source; 0 = never
      score_from: ""              # "": the observer scores while the vehicle is flown; TRACKING: from the supervisor's first TRACKING
      report_dir: ""              # report.json, timeseries.csv, topdown.png; "" = none
      controller: ""              # label for the report
    wind:                         # ENU m/s; the scenario files replace this section
      base_mps: [0.0, 4.5, 0.0]
      sine_x: []                  # triples [amplitude_mps, frequency_hz, phase_rad, ...]
      sine_y: []
      sine_z: []
      series:                     # piecewise linear, added to the rest
        t_s: []
        x_mps: []
        y_mps: []
        z_mps: []
    plume:
      source_m: [0.0, 0.0, 2.0]
      release_rate_hz: 10.0
      sigma0_m: 0.5
      growth_m2ps: 0.28
      lifetime_s: 50.0
      source_kgps: 0.05
      meander:
        sigma_mps: [0.35, 0.10, 0.22]
        tau_s: 30.0
      relative:
        sigma_mps: [0.25, 0.25, 0.10]
        tau_s: 2.0
    vehicle:                      # ArduCopter's velocity loop in a wind that pushes (docs/simulator.md)
      velocity_tau_s: 0.5         # 1 / PSC_VELXY_P
      velocity_i_ps2: 1.0         # PSC_VELXY_I
      velocity_d: 0.5             # PSC_VELXY_D
      velocity_d_filter_hz: 5.0   # PSC_VELXY_FLTD
      velocity_imax_mps2: 10.0    # PSC_VELXY_IMAX
      velocity_z_p_ps: 5.0        # PSC_VELZ_P
      lean_max_deg: 30.0          # ANGLE_MAX
      drag_xy_ps: 0.4             # linear drag on the air-relative velocity, 1/s
      drag_z_ps: 0.0
      accel_xy_mps2: 2.5
      accel_z_mps2: 2.5
      speed_xy_max_mps: 10.0
      climb_max_mps: 2.5
      descent_max_mps: 1.5
      yaw_rate_max_radps: 1.57
      yaw_tau_s: 0.25
      land_speed_mps: 0.5
      gimbal_rate_dps: 90.0
      position_gain_ps: 1.0
    camera:
      width: 640
      height: 480
      fx_px: 417.0
      fy_px: 417.0
      rate_hz: 30.0
      offset_m: [0.1, 0.0, -0.1]  # body FLU
    home:
      latitude_deg: 44.7275
      longitude_deg: -93.0975
      altitude_m: 290.0
    start:
      position_m: [0.0, 40.0, 4.0]  # 40 m downwind of the source, 4 m up
      yaw_rad: -1.5707963267948966  # facing upwind (south)
      gimbal_pitch_deg: 0.0
      airborne: true              # hovering, armed, GUIDED (the paper's start)
      random: false               # true: draw the start from the seed within the ranges below
      downwind_m: [30.0, 70.0]    # on the plume's instantaneous centre line at this distance
      crosswind_offset_m: 1.0     # +- offset from that centre line
      height_m: [2.0, 6.0]
      heading_error_deg: 15.0     # +- from upwind
      mode: "in_plume"            # drawn starts: in_plume (above), or above: the full mission's start high above the plume
      above_height_m: [30.0, 60.0]  # above: height range
      above_offset_m: 40.0        # above: up to this far from the centre line's point, any direction; any heading, gimbal down
    mavlink:
      bind: "127.0.0.1:14555"
      remote: ""                  # e.g. "127.0.0.1:14550" to talk first
    autopilot:
      flavour: "ardupilot"        # or "px4"
      system_id: 1
      component_id: 1
      guided_timeout_s: 3.0
      offboard_timeout_s: 1.0
      offboard_min_rate_hz: 2.0
      takeoff_speed_mps: 2.5
      rtl_altitude_m: 15.0
      disarm_delay_s: 10.0
      max_setpoint_speed_mps: 50.0
      rate_heartbeat_hz: 1.0
      rate_sys_status_hz: 2.0
      rate_extended_sys_state_hz: 2.0
      rate_local_position_hz: 10.0
      rate_global_position_hz: 10.0
      rate_attitude_hz: 10.0
      rate_attitude_quaternion_hz: 10.0
      rate_mount_orientation_hz: 10.0
      airborne_mode: ""           # airborne start: "" = GUIDED (PX4 AUTO.LOITER); LOITER = the pilot hands over to GUIDED
    render:
      enabled: true
      look_seed: 0                # 0 = default look; else randomised from this seed
      mask_threshold_kgpm2: 0.001
      frame_id: "camera_optical_frame"
      smoke_texture: -1.0         # the smoke's texture 0-1 (optical flow needs some); negative = the look's (default look: 0)
      smoke_texture_max_pitch_deg: 0.0  # texture only while the gimbal pitch is at or below this (0 = always)
    observer:
      cell_m: 0.5
      downwind_min_m: -10.0
      downwind_max_m: 150.0
      crosswind_half_m: 50.0
      threshold_kgpm2: 0.00025     # smoke = optical depth >= 1 seen from above (docs/simulator.md)
      rate_hz: 5.0
      mean_line_smoothing_m: 4.0
      compare_thresholds_kgpm2: [0.0001, 0.00025, 0.0005]  # also scored at optical depth 0.4, 1, 2 (report.json)
      photo:                      # the authors' method: a nadir photo, Otsu, largest contour (docs/simulator.md)
        enabled: true
        altitude_m: 80.0          # observer drone height; footprint 123 m along x 92 m across the wind
        width: 640                # the authors' camera (long side along the wind)
        height: 480
        fx_px: 417.0
        fy_px: 417.0
        centre_downwind_m: 55.0   # station the observer hovers over
        rate_hz: 1.0              # photos per second (25-40 ms each to render)
