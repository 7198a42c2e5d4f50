# Random boxes from 1 m ahead, 6 m long and 3 m wide: side terrain.size, heights uniform in [0, terrain.height].
name: blocks
kind: blocks
height: 0.04
size: 0.3
