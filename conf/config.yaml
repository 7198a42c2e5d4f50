# quadsbs: python -m quadsbs.run robot=aliengo gait=trot controller=convex_mpc scenario=flat command.vx=0.5
defaults:
  - quadsbs_schema
  - _self_  # first, so that a scenario can set its own command and duration
  - robot: aliengo
  - gait: trot
  - controller: convex_mpc
  - scenario: flat
  - terrain: flat

duration: 10.0
seed: 0
device: cpu
dtype: float32
sim_dt: 0.002
plots: true
render: false
viewer: false  # true: MuJoCo's viewer, live; arrows vx / vy, page up / down yaw rate, end stop
command:
  vx: 0.5
  vy: 0.0
  yaw_rate: 0.0
