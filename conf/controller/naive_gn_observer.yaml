# naive_gn with the disturbance observer: the fixed-gait variant of naive_adaptive_gn_observer.
defaults:
  - naive_gn
  - _self_

observer:
  enabled: true
