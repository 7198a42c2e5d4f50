# Flat ground at z = 0.
defaults:
  - /schema/terrain/flat@_here_
  - _self_

name: flat
