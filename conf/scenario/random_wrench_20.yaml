# @package _global_
# Random 6-D wrenches on the base, each component uniform in +-20 N / N m, a new one every 2 s held 2 s,
# under a 0.5 m/s forward command (the paper's Table I).
scenario:
  name: random_wrench_20
  friction: 1.0
  random_wrench:
    bound: 20.0
    start: 1.0  # after the first second of trotting
    period: 2.0
    hold: 2.0
command:
  vx: 0.5
  vy: 0.0
  yaw_rate: 0.0
duration: 10.0
