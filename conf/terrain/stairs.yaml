# Stairs 1 m ahead: terrain.steps steps of terrain.rise (negative: down) and terrain.tread.
defaults:
  - /schema/terrain/stairs@_here_
  - _self_

name: stairs
rise: 0.08
tread: 0.25
steps: 8
# Blind (perception.enabled=false) up the stairs, robot.swing.step_height defaults to rise + 4 cm
# (quadsbs.config.STAIR_CLEARANCE): the model's default swing, 7 cm on aliengo, trips on 8 cm steps.
