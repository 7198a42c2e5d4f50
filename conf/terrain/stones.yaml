# Stepping stones from 1 m ahead: side terrain.size, terrain.gap between them, over a pit terrain.depth deep.
defaults:
  - /schema/terrain/stones@_here_
  - _self_

name: stones
size: 0.2
gap: 0.1
depth: 0.3
