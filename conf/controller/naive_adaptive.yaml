# Naive sampling with gait frequency adaptation (the paper's section IV-C): each sample also carries a
# step frequency from {1.3, 2.0, 2.4} Hz, regularised towards the nominal 1.3 Hz.
defaults:
  - naive
  - _self_

gait_adaptation:
  enabled: true
