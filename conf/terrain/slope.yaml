# A ramp 1 m ahead: terrain.angle deg (negative: down), 6 m long; terrain.across=true tilts the whole
# ground across the path instead.
name: slope
kind: slope
angle: 15.0
