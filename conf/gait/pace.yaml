name: pace
step_frequency: 1.4
duty_factor: 0.7
phase_offsets: [0.8, 0.3, 0.8, 0.3]
