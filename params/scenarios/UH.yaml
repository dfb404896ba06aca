# Scenario UH of the paper (DESIGN §3), unsteady, high frequency: + V_x = 1.95 sin(0.04 pi t).
# Use as a second parameter file after params/sim.yaml:
#   plume_sim --ros-args --params-file params/sim.yaml --params-file params/scenarios/UH.yaml
# Sinusoids are triples [amplitude_mps, frequency_hz, phase_rad]; 0.02 pi rad/s = 0.01 Hz.
/**/plume_sim:
  ros__parameters:
    scenario: "UH"
    wind:
      base_mps: [0.0, 4.5, 0.0]
      sine_x: [1.95, 0.02, 0.0]
      sine_y: []
      sine_z: []
      series:
        t_s: []
        x_mps: []
        y_mps: []
        z_mps: []
