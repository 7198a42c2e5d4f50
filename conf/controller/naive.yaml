# The paper's naive sampling MPC (Algorithm 3): the best of K force-spline samples (PyTorch; device and
# dtype from the top-level config). Every value is the schema's default (NaiveConfig in
# quadsbs/mpc/sampling/optimizers.py); `python -m quadsbs.run controller=naive --cfg job` prints them.
defaults:
  - /schema/controller/naive@_here_
  - _self_
