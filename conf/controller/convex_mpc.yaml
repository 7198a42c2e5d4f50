# Gradient-based baseline: linearised single-rigid-body MPC solved by OSQP through qpsolvers
# (ConvexMPCConfig in quadsbs/mpc/convex.py).
defaults:
  - /schema/controller/convex_mpc@_here_
  - _self_
