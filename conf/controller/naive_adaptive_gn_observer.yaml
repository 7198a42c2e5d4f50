# The recommended sampling controller (beyond the paper): naive_adaptive_gn with the disturbance
# observer, so that every rollout, and so the choice of step frequency, sees the estimated external
# wrench, and with the chosen frequency taken at once (swings in progress re-timed), as the rollouts
# assumed, except while a swing steps up or down (then at full stance: a re-timed swing down a stair cut
# its path over the edge short). Each piece is switchable: controller.observer.enabled,
# controller.gait_adaptation.switch (full_stance, immediate, immediate_on_level).
# A small cost on the horizontal forces: without it the best sample's feet push against each other (forces
# that cancel, so the trunk's cost never sees them) and stance feet creep (docs/results.md, stepping stones).
defaults:
  - naive_adaptive_gn
  - _self_

observer:
  enabled: true
gait_adaptation:
  switch: immediate_on_level
weights:
  force: [0.01, 0.01, 0.0]
