# An example of a wind that is not one of the paper's: the S wind, then at t = 30 s a 2 s gust
# that swings the wind 3 m/s to the east, and from t = 60 s a lasting direction step (2 m/s west).
# Series values are added to base_mps; two samples at the same time make a step.
/**/plume_sim:
  ros__parameters:
    scenario: "gust_step"
    wind:
      base_mps: [0.0, 4.5, 0.0]
      sine_x: []
      sine_y: []
      sine_z: []
      series:
        t_s:   [0.0, 30.0, 31.0, 32.0, 60.0, 60.0]
        x_mps: [0.0, 0.0,  3.0,  0.0,  0.0, -2.0]
        y_mps: []
        z_mps: []
