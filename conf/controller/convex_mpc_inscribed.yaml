# The convex MPC with the inscribed friction pyramid (mu / sqrt 2): no force leaves the friction cone
# the sampling MPCs respect, so the comparison is fair (the default pyramid's corners lie outside it).
defaults:
  - convex_mpc
  - _self_

model:
  friction_model: inscribed_pyramid
