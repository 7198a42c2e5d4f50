# A ramp 1 m ahead: terrain.angle deg (negative: down), 6 m long; terrain.across=true tilts the whole
# ground across the path instead.
defaults:
  - /schema/terrain/slope@_here_
  - _self_

name: slope
angle: 15.0
