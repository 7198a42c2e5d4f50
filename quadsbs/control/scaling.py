"""The controller's, gait's and perception's settings, tuned on aliengo, carried over to another robot's size.

Every setting with a unit is multiplied by the Froude-similarity factor of that unit
(:class:`quadsbs.robots.similarity.Similarity`): a length by lambda, a speed and a time by sqrt(lambda), a
frequency by 1 / sqrt(lambda), a force by mu, a torque by mu lambda, and each cost weight so that its term
stays the same share of the cost (a weight on a squared length by 1 / lambda^2, on a squared speed by
1 / lambda, on a squared rate by lambda, on a squared force by 1 / mu^2). Dimensionless settings (friction,
force bounds as multiples of the weight, duty factor, sample counts, temperatures of dimensionless costs,
ratios of squared lengths) stay. On aliengo every
factor is 1 and the config comes back unchanged. ``robot.froude_scaling=false`` turns this off. Each
setting's unit is in its field's metadata (:mod:`quadsbs.units`), so a new setting scales once it says its unit.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from typing import Any

import quadsbs.units as units
from quadsbs.config import Config
from quadsbs.robots.similarity import Similarity
from quadsbs.units import unit_of


def _factors(s: Similarity) -> dict[str, Callable[[float], float]]:
    """Each unit's change of a value (written as before, so that a scaled config has the same floats)."""
    return {units.LENGTH: lambda v: v * s.length, units.SPEED: lambda v: v * s.speed,
            units.TIME: lambda v: v * s.time, units.FREQUENCY: lambda v: v / s.time,
            units.FORCE: lambda v: v * s.force, units.TORQUE: lambda v: v * s.torque,
            units.PER_SQUARED_LENGTH: lambda v: v * s.length**-2, units.PER_SQUARED_SPEED: lambda v: v * (1 / s.length),
            units.PER_SQUARED_RATE: lambda v: v * s.time**2, units.PER_SQUARED_FORCE: lambda v: v * s.force**-2}


def _scale(config: Any, factors: dict[str, Callable[[float], float]]) -> None:
    """Scale in place every field of the dataclass ``config`` (and of its nested ones) that has a unit."""
    for f in dataclasses.fields(config):
        value, unit = getattr(config, f.name), unit_of(f)
        if dataclasses.is_dataclass(value):
            _scale(value, factors)
        elif unit is not None:
            change = factors[unit]
            setattr(config, f.name, [change(v) for v in value] if isinstance(value, list) else change(value))


def scaled_to_robot(cfg: Config, similarity: Similarity) -> Config:
    """``cfg`` (as composed, for aliengo's size) with its gait, controller and perception settings scaled to a
    robot of these factors (each setting made with ``quadsbs.units.scaled``); a new config, ``cfg`` is not changed."""
    if not cfg.robot.froude_scaling:
        return cfg
    out = copy.deepcopy(cfg)
    factors = _factors(similarity)
    _scale(out.gait, factors)
    _scale(out.controller, factors)
    _scale(out.perception, factors)
    return out
