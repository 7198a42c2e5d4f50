# Sampling MPC with the naive optimizer (PyTorch, device and dtype from the top-level config).
name: naive
horizon: 12
dt: 0.02
frequency: 100.0
friction_coefficient: 0.5
force_min: 0.0
force_max_ratio: 1.0
# With the smaller lumped inertia, one sampling iteration per tick cannot keep aliengo up (measured).
inertia: composite
num_samples: 10000
iterations: 1
# torch.compile of the tick (10x faster here); the first tick compiles, before the episode clock starts.
compile: true
# anchor-facts.md has 8 per component (2 segments x 4 points); with 8, naive sampling fell after
# 4.65 s of the 0.5 m/s trot here, with 4 it kept up (|vx error| 0.049), with 3 it tracked best (0.042).
num_knots: 3
friction_model: cone
weights:
  # anchor-facts.md: the input term is off in the reference sampling controllers.
  force: [0.0, 0.0, 0.0]
naive_small_std: 0.2
naive_large_std: 3.0
naive_uniform_range: 10.0
