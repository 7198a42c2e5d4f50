# Random wrenches of +-10 N / N m for aliengo's size (its 24.6 kg, 0.5 m legs), scaled to the robot's
# mass and mass x leg length (scenario.scale_to_robot): the per-robot table in docs/robots.md.
defaults:
  - random_wrench_5
  - _self_

name: random_wrench_10_scaled
random_wrench:
  bound: 10.0
scale_to_robot: true
