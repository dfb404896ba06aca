# Scenario UL of the paper (DESIGN §3), unsteady, low frequency: + V_x = 1.35 sin(0.02 pi t).
# Use as a second parameter file after params/sim.yaml:
#   plume_sim --ros-args --params-file params/sim.yaml --params-file params/scenarios/UL.yaml
# Sinusoids are triples [amplitude_mps, frequency_hz, phase_rad]; 0.02 pi rad/s = 0.01 Hz.
/**/plume_sim:
  ros__parameters:
    scenario: "UL"
    wind:
      base_mps: [0.0, 4.5, 0.0]
      sine_x: [1.35, 0.01, 0.0]
      sine_y: []
      sine_z: []
      series:
        t_s: []
        x_mps: []
        y_mps: []
        z_mps: []
