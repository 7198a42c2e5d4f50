# Cross-entropy method over K force-spline samples (CEMConfig in quadsbs/mpc/sampling/optimizers.py).
defaults:
  - /schema/controller/cem@_here_
  - _self_
