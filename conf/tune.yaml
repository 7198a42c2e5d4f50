# python -m quadsbs.tune tune=recommended scenario=random_wrench_20 workers=2 [executor=ray ray.address=auto]
# An Optuna study of a preset's settings (tune.space) for success on the training seeds, each trial an
# evaluation like quadsbs.evaluate's on the same executor; the best written as a preset, then validated
# against the preset it started from on seeds disjoint from the training seeds (Fisher's exact test).
defaults:
  - quadsbs_tune_schema
  - _self_
  - robot: aliengo
  - gait: trot
  - /schema/evaluation/any_controller@controller
  - scenario: random_wrench_20
  - terrain: flat
  - tune: recommended

duration: 10.0
device: cpu
dtype: float32
sim_dt: 0.002
plots: false  # the trials' evaluations draw no figures; the study draws its own
command:
  vx: 0.5
  vy: 0.0
  yaw_rate: 0.0
workers: 1

hydra:
  output_subdir: null
  run:
    # Rerunning the same command resumes the study (its SQLite storage and the trials' episodes are here).
    dir: outputs/tune/${tune.preset}_${scenario.name}
