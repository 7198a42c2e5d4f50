"""Physical constants and naming conventions shared by every layer (no imports: safe anywhere)."""

GRAVITY = 9.81  # [m/s^2]
LEG_NAMES = ("FL", "FR", "RL", "RR")  # leg order of every (4, ...) array and of the 12 joints
MAX_STEP_FREQUENCY = 10.0  # [Hz] the highest step frequency a gait or the sampler may ask for
