"""The unit a setting scales with when it is carried to another robot's size, kept in its field's metadata.

A config field made with :func:`scaled` says how its value changes with the robot's size (Froude
similarity, :mod:`quadsbs.control.scaling`): a time, a frequency, a force, a torque, or a cost weight on the
square of one of them. A setting with a unit that belongs to the computer rather than the robot (a solve's
latency, a time budget) or none at all (friction, duty factor, a sample count) is a plain field and stays.
"""

from __future__ import annotations

from dataclasses import MISSING, Field, field
from typing import Any

LENGTH = "m"
SPEED = "m/s"
TIME = "s"
FREQUENCY = "Hz"
FORCE = "N"
TORQUE = "N m"
PER_SQUARED_LENGTH = "1/m^2"  # a weight on a squared position
PER_SQUARED_SPEED = "1/(m/s)^2"
PER_SQUARED_RATE = "1/(rad/s)^2"  # on a squared angular rate, or a squared frequency
PER_SQUARED_FORCE = "1/N^2"
UNITS = (LENGTH, SPEED, TIME, FREQUENCY, FORCE, TORQUE, PER_SQUARED_LENGTH, PER_SQUARED_SPEED, PER_SQUARED_RATE,
         PER_SQUARED_FORCE)


def scaled(unit: str, default: Any = MISSING, default_factory: Any = MISSING) -> Any:
    """A dataclass field of ``unit`` (one of ``UNITS``), scaled with the robot's size."""
    if unit not in UNITS:
        raise ValueError(f"unknown unit {unit!r}; the units are {', '.join(UNITS)}")
    return field(default=default, default_factory=default_factory, metadata={"unit": unit})


def unit_of(f: Field) -> str | None:
    """The unit a field scales with, or None for a setting that stays."""
    return f.metadata.get("unit")
