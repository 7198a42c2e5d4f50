name: bound
step_frequency: 1.8
duty_factor: 0.65
phase_offsets: [0.5, 0.5, 0.0, 0.0]
