# Random boxes from 1 m ahead, 6 m long and 3 m wide: side terrain.size, heights uniform in [0, terrain.height].
defaults:
  - /schema/terrain/blocks@_here_
  - _self_

name: blocks
height: 0.04
size: 0.3
