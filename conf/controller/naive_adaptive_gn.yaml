# Naive sampling with gait frequency adaptation and Gauss-Newton candidates in every step-frequency
# stratum (see naive_gn.yaml and naive_adaptive.yaml).
defaults:
  - naive_adaptive
  - _self_

gauss_newton_steps: [0.5, 1.0, 1.5]
