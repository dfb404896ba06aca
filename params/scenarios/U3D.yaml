# Scenario U3D of the paper (DESIGN §3), unsteady in 3-D: UH + V_z = 0.3 sin(0.02 pi t).
# Use as a second parameter file after params/sim.yaml:
#   plume_sim --ros-args --params-file params/sim.yaml --params-file params/scenarios/U3D.yaml
# Sinusoids are triples [amplitude_mps, frequency_hz, phase_rad]; 0.02 pi rad/s = 0.01 Hz.
/**/plume_sim:
  ros__parameters:
    scenario: "U3D"
    wind:
      base_mps: [0.0, 4.5, 0.0]
      sine_x: [1.95, 0.02, 0.0]
      sine_y: []
      sine_z: [0.3, 0.01, 0.0]
      series:
        t_s: []
        x_mps: []
        y_mps: []
        z_mps: []
