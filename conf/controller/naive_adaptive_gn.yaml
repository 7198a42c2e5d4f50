# Naive sampling with gait frequency adaptation and Gauss-Newton candidates in every step-frequency
# stratum. rho is lower than the paper's 100, which kept the gait at 1.3 Hz through a 50 N push
# (docs/results.md).
defaults:
  - naive_adaptive
  - _self_

gauss_newton_steps: [0.5, 1.0, 1.5]
frequency_weight: 30.0
