# Stairs 1 m ahead: terrain.steps steps of terrain.rise (negative: down) and terrain.tread.
name: stairs
kind: stairs
rise: 0.08
tread: 0.25
steps: 8
