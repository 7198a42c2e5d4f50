# The convex MPC with the disturbance observer (beyond the paper): the estimated external wrench is held
# over the horizon in its prediction.
defaults:
  - convex_mpc
  - _self_

observer:
  enabled: true
