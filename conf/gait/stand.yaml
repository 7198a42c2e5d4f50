# All legs in stance: the phases never advance.
name: stand
step_frequency: 0.0
duty_factor: 0.65
phase_offsets: [0.0, 0.0, 0.0, 0.0]
