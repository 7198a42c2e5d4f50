# python -m quadsbs.evaluate scenario=random_wrench_20 controllers=[convex_mpc,naive,naive_adaptive] episodes=50
# The same robot, gait, scenario and command as quadsbs.run; `controllers` lists controller configs
# (conf/controller/*.yaml), each run on the same episode seeds. A `controller.*` override applies to every
# listed controller that has the setting; `controller` itself is a stand-in holding any controller's keys.
defaults:
  - quadsbs_evaluation_schema
  - _self_
  - robot: aliengo
  - gait: trot
  - /schema/evaluation/any_controller@controller
  - scenario: random_wrench_20
  - terrain: flat

duration: 10.0
seed: 0
device: cpu
dtype: float32
sim_dt: 0.002
plots: true
command:
  vx: 0.5
  vy: 0.0
  yaw_rate: 0.0
episodes: 50
controllers: [convex_mpc, naive, naive_adaptive]
workers: 1

hydra:
  output_subdir: null  # quadsbs.evaluate writes .hydra/ itself once the folder accepted the evaluation
  run:
    # Rerunning the same command resumes here: finished episodes are kept and not run again.
    dir: outputs/evaluate/${scenario.name}
  sweep:
    dir: outputs/evaluate-sweep/${scenario.name}
    subdir: ${hydra.job.override_dirname}
