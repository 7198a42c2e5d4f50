name: trot
step_frequency: 1.4
duty_factor: 0.65
phase_offsets: [0.5, 1.0, 1.0, 0.5]
