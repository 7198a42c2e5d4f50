# Naive sampling with gait frequency adaptation and Gauss-Newton candidates in every step-frequency
# stratum; rho lower than the paper's 100, for the reason in docs/results.md (lateral push).
defaults:
  - naive_adaptive
  - _self_

gauss_newton:
  steps: [0.5, 1.0, 1.5]
gait_adaptation:
  weight: 30.0
