# @package _global_
# The paper's Fig. 4 push (40 N lateral for 3 s, 0.1 m/s lateral command), varied per seed so that seeds
# are independent trials: onset uniform in 2.0-2.5 s, direction turned by up to +-20 deg about world z.
# The paper's lateral_push is the same push in every episode (a deterministic controller then repeats
# one episode); use this one for success rates.
defaults:
  - lateral_push
scenario:
  name: lateral_push_varied
  push:
    start_jitter: 0.5
    direction_jitter: 20.0
