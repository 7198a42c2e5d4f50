# The paper's MPPI (Algorithm 4): exponentially weighted average of K force-spline samples
# (MPPIConfig in quadsbs/mpc/sampling/optimizers.py).
defaults:
  - /schema/controller/mppi@_here_
  - _self_
