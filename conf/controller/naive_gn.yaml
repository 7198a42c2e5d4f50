# Naive sampling plus Gauss-Newton candidates (beyond the paper): each iteration, the residuals of each
# mean are linearised by finite differences over D + 1 rollouts, and the mean moved 0.5, 1 and 1.5 times
# along the Gauss-Newton direction joins the samples; the best sample still wins (docs/results.md).
defaults:
  - naive
  - _self_

gauss_newton:
  steps: [0.5, 1.0, 1.5]
