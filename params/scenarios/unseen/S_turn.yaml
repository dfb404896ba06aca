# A wind outside the PPO policy's training draws (nodes/sim/src/env.rs WIND_*: crosswind steps of
# 0.5-1.5 m/s): S, then from t = 20 s a lasting 2.5 m/s crosswind step over 2 s (the wind turns by
# 29 degrees). Compared with S. Series values are added to base_mps and hold after the last sample.
/**/plume_sim:
  ros__parameters:
    scenario: "S_turn"
    wind:
      base_mps: [0.0, 4.5, 0.0]
      sine_x: []
      sine_y: []
      sine_z: []
      series:
        t_s:   [0.0, 20.0, 22.0]
        x_mps: [0.0, 0.0,  2.5]
        y_mps: []
        z_mps: []
