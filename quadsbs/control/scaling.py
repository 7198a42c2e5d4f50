"""The controller's and gait's settings, tuned on aliengo, carried over to another robot's size.

Every setting with a unit is multiplied by the Froude-similarity factor of that unit
(:class:`quadsbs.robots.similarity.Similarity`): a time by sqrt(lambda), a frequency by its inverse, a
force by mu, a torque by mu lambda, and each cost weight so that its term stays the same share of the
cost (a weight on a squared length by 1 / lambda^2, on a squared speed by 1 / lambda, on a squared rate
by lambda, on a squared force by 1 / mu^2). Dimensionless settings (friction, force bounds as multiples
of the weight, duty factor, sample counts, temperatures of dimensionless costs) stay. On aliengo every
factor is 1 and the config comes back unchanged. ``robot.froude_scaling=false`` turns this off.
"""

from __future__ import annotations

import copy
import dataclasses

from quadsbs.config import Config
from quadsbs.mpc.config import CostWeights
from quadsbs.mpc.sampling.config import SamplingConfig
from quadsbs.robots.similarity import Similarity

# The optimizers' settings in newtons (NaiveOptimizerConfig, MPPIOptimizerConfig, CEMOptimizerConfig).
_NOISE_IN_NEWTONS = {"small_std", "large_std", "uniform_range", "noise_std", "std_min", "std_max"}


def _weights(weights: CostWeights, s: Similarity) -> CostWeights:
    def times(values: list[float], factor: float) -> list[float]:
        return [v * factor for v in values]

    return dataclasses.replace(
        weights, position=times(weights.position, s.length**-2), velocity=times(weights.velocity, 1 / s.length),
        orientation=list(weights.orientation), angular_rate=times(weights.angular_rate, s.time**2),
        force=times(weights.force, s.force**-2))


def scaled_to_robot(cfg: Config, similarity: Similarity) -> Config:
    """``cfg`` (as composed, for aliengo's size) with its gait and controller settings scaled to a robot of
    these factors; a new config, ``cfg`` is not changed."""
    if not cfg.robot.froude_scaling:
        return cfg
    s = similarity
    out = copy.deepcopy(cfg)
    out.gait.step_frequency = cfg.gait.step_frequency / s.time
    c = out.controller
    c.dt = cfg.controller.dt * s.time
    c.weights = _weights(cfg.controller.weights, s)
    c.observer.time_constant *= s.time
    c.observer.max_force *= s.force
    c.observer.max_torque *= s.torque
    if isinstance(c, SamplingConfig):  # its noise is in newtons, its knot cost per N^2
        for key in _NOISE_IN_NEWTONS & {f.name for f in dataclasses.fields(c.optimizer)}:
            setattr(c.optimizer, key, getattr(c.optimizer, key) * s.force)
        c.spline.knot_weight *= s.force**-2
        c.gauss_newton.damping *= s.force**-2  # on J^T J, whose unit is cost per N^2
        adaptation = c.gait_adaptation
        adaptation.frequencies = [f / s.time for f in adaptation.frequencies]
        adaptation.nominal /= s.time
        adaptation.weight *= s.time**2  # rho (f - f_nominal)^2 keeps its share of the cost
    return out
