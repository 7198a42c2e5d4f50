"""The sampling MPCs: force parametrisation (``spline``), cost (``cost``), the batched rollout and
scoring kernel (``kernel``), optimizers, Gauss-Newton candidates, and the planner that runs a tick."""

from quadsbs.mpc.sampling.config import SamplingConfig
from quadsbs.mpc.sampling.optimizers import CEMConfig, MPPIConfig, NaiveConfig
from quadsbs.mpc.sampling.planner import SamplingMPC

__all__ = ["CEMConfig", "MPPIConfig", "NaiveConfig", "SamplingConfig", "SamplingMPC"]
