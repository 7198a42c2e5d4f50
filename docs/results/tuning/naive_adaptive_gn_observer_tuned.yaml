# Tuned by python -m quadsbs.tune (study 'naive_adaptive_gn_observer_tuned', trial 7 of 8) from
# naive_adaptive_gn_observer: 7/20 successes on the training seeds 1000-1019.
# Validated on other seeds: see validation.md beside the study.
defaults:
  - naive_adaptive_gn_observer
  - _self_

observer:
  time_constant: 0.050839280167989984
gait_adaptation:
  weight: 4.086639202926996
optimizer:
  small_std: 0.1282426391685951
  large_std: 3.502621880427999
