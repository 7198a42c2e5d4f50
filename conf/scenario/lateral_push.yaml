# @package _global_
# The paper's Fig. 4: a 40 N lateral push on the base for 3 s from t = 2 s, with a 0.1 m/s lateral command.
scenario:
  name: lateral_push
  friction: 1.0
  push:
    wrench: [0.0, 40.0, 0.0, 0.0, 0.0, 0.0]  # world frame: force x, y, z [N], torque x, y, z [N m]
    start: 2.0
    duration: 3.0
command:
  vx: 0.0
  vy: 0.1
  yaw_rate: 0.0
duration: 10.0
