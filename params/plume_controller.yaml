# plume_controller: every parameter with its default, the authors' values (DESIGN §3; docs/nodes.md
# has ranges and meanings).
#   plume_controller --ros-args --params-file params/plume_controller.yaml -p pid.kh:=2.0
/**/plume_controller:
  ros__parameters:
    controller: "pid"            # pid (drl and auto arrive with the DRL controller)
    rate_hz: 20.0                # controller/cmd_vel and controller/action
    max_input_age_s: 0.5         # hover when no smoke/segment is newer than this (by stamp)
    mask_side: 320               # smoke/mask images of another size are refused
    pid:
      kh: 3.0                    # left = -kh * eh (eh = cx - 0.5, right positive)
      kv: 5.0                    # up = kv * ev (ev = 0.5 - cy, up positive)
      ki_h: 0.0                  # integral and derivative terms: off in the authors' law
      ki_v: 0.0
      kd_h: 0.0
      kd_v: 0.0
      integral_limit: 1.0        # bound on each error integral (error x s)
      forward_mps: 1.0           # constant forward speed while tracking
    lost:
      forward_mps: 0.5           # slow forward while the smoke is lost
      keep_last_estimate: true   # ... with the last lateral/vertical command; how long is too
                                 # long is mission_supervisor's smoke_lost_timeout_s
    limits:
      forward_mps: 2.5
      lateral_mps: 2.5
      vertical_mps: 4.0
    diagnostics_period_s: 1.0
