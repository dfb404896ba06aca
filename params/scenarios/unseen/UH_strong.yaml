# A wind outside the PPO policy's training draws (nodes/sim/src/env.rs WIND_*: mean 0.6-1.4 x the
# scenario's, so 2.7-6.3 m/s): UH's crosswind sine with a 7.0 m/s mean. Compared with UH.
/**/plume_sim:
  ros__parameters:
    scenario: "UH_strong"
    wind:
      base_mps: [0.0, 7.0, 0.0]
      sine_x: [1.95, 0.02, 0.0]
      sine_y: []
      sine_z: []
      series:
        t_s: []
        x_mps: []
        y_mps: []
        z_mps: []
