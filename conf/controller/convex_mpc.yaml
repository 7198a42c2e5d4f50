# Gradient-based baseline: linearised single-rigid-body MPC solved by OSQP (through qpsolvers).
name: convex_mpc
horizon: 12
dt: 0.02
frequency: 100.0
friction_coefficient: 0.5
force_min: 0.0
force_max_ratio: 1.0
# Legs as point masses at the hips: with the locked composite inertia the MPC rings and falls on a1.
inertia: lumped
weights:
  # Departures from anchor-facts.md's weights, measured in closed loop (aliengo, 0.5 m/s trot): with
  # R = 0.1 on fx, fy the baseline lags the command by ~0.15 m/s, and with zero x, y weight a standing
  # robot creeps ~9 cm in 5 s. The reference position is the integrated command (see controller.py).
  position: [500.0, 500.0, 1500.0]
  force: [0.003, 0.003, 0.001]
