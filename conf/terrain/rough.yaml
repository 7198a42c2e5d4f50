# Rough ground from 1 m ahead: smooth noise of terrain.amplitude (largest height) and terrain.wavelength.
defaults:
  - /schema/terrain/rough@_here_
  - _self_

name: rough
amplitude: 0.03
wavelength: 0.5
