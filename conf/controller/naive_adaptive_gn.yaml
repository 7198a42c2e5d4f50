# Naive sampling with gait frequency adaptation and Gauss-Newton candidates in every step-frequency
# stratum (see naive_gn.yaml and naive_adaptive.yaml).
defaults:
  - naive_adaptive
  - _self_

gauss_newton_steps: [0.5, 1.0, 1.5]
# rho: the paper's 100 kept the gait at 1.3 Hz through a 50 N lateral push (94.6 % of the time; fell in
# 3 of 3 episodes); with 30 it stepped at up to 2.4 Hz and stayed up, and on flat ground it still
# trotted at 1.3 Hz 100 % of the time (docs/results.md).
frequency_weight: 30.0
