# Rough ground from 1 m ahead: smooth noise of terrain.amplitude (largest height) and terrain.wavelength.
name: rough
kind: rough
amplitude: 0.03
wavelength: 0.5
