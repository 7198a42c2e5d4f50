# The recommended preset's settings that the disturbance rejection depends on and that were set by hand:
# the observer's time constant, the step-frequency regularisation and the naive sampler's two noise
# scales. Training seeds 1000-1019 and validation seeds 2000-2039 share nothing with the seeds the
# results tables report (0-49, 100-119, 200-219).
preset: naive_adaptive_gn_observer
space:
  - {key: observer.time_constant, low: 0.03, high: 0.3, log: true}
  - {key: gait_adaptation.weight, low: 3.0, high: 300.0, log: true}
  - {key: optimizer.small_std, low: 0.05, high: 0.6, log: true}
  - {key: optimizer.large_std, low: 1.0, high: 6.0, log: true}
trials: 8
train_seed: 1000
train_episodes: 20
prune_after: 10
validation_seed: 2000
validation_episodes: 40
