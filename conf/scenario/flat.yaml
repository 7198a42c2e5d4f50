# Flat ground, no disturbance.
name: flat
friction: 1.0
