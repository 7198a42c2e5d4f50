# One leg in swing at a time (swing share 0.2, offsets a quarter cycle apart).
name: crawl
step_frequency: 0.5
duty_factor: 0.8
phase_offsets: [0.0, 0.5, 0.75, 0.25]
