# plume_controller: every parameter with its default, the authors' values (DESIGN §3; docs/nodes.md
# has ranges and meanings).
#   plume_controller --ros-args --params-file params/plume_controller.yaml -p pid.kh:=2.0
/**/plume_controller:
  ros__parameters:
    controller: "pid"            # pid, drl (the PPO policy) or auto (switches by plume unsteadiness, from the policy);
                                 # controller/select changes it at run time
    rate_hz: 20.0                # controller/cmd_vel and controller/action
    max_input_age_s: 0.5         # hover when no smoke/segment (PID) / smoke/mask (DRL) is within this of now (by stamp)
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
    drl:
      model: "models/ppo_policy.onnx"  # scripts/train_ppo.py export; relative to the working directory
      rate_hz: 10.0              # policy decisions per second, each on the newest smoke/mask
      sample: false              # true: draw the action from the policy's probabilities (arg-max otherwise)
      seed: 0                    # seed of the draws
      forward_mps: 1.0           # the action speeds the policy was trained with (DESIGN section 3)
      lateral_mps: 1.5           # left / right
      hard_factor: 2.0           # hard left / right = 2 x 1.5, clamped to lateral_max_mps
      lateral_max_mps: 2.5
      vertical_mps: 2.0          # up / down
      min_area_fraction: 0.001953125  # a mask shows smoke from 200 px of 320 x 320 (as in training)
    auto:
      window_s: 5.0              # unsteadiness signal: RMS of the segments' eh over this window (no smoke: 0.5)
      drl_above: 0.22            # pid active: hand over to the policy above this (UH's median under the pid: 0.25)
      pid_below: 0.12            # policy active: hand back to the pid below this (S's: 0.06-0.10)
      min_dwell_s: 5.0           # least time between two switches
      lateral_window_s: 15.0     # lateral motion: RMS of the lateral command (smoothed over 1 s) over this window
      pid_below_lateral_mps: 0.4 # the hand-back also needs this below 0.4 m/s (under the first policy, 9 s in 10: UH 0.74, U3D 0.68 m/s and up)
    switch_blend_s: 0.5          # a switch ramps the command from the old controller's over this long
    onnxruntime:
      library: ""                # libonnxruntime.so; "" reads ORT_DYLIB_PATH (.local/env.sh sets it)
    diagnostics_period_s: 1.0
