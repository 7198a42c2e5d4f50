"""Refusing impossible configuration values with the field named."""

from __future__ import annotations

import math
from collections.abc import Iterable


class ConfigError(ValueError):
    """A configuration value is impossible; the message names the field."""


def finite(value: float | Iterable[float]) -> bool:
    """Whether a number, or every number of a list, is finite (a comparison alone lets inf through)."""
    return all(math.isfinite(v) for v in value) if isinstance(value, Iterable) else math.isfinite(value)


def require(ok: bool, key: str, message: str, value: object) -> None:
    """Raise ``ConfigError("key message (got value)")`` unless ``ok``."""
    if not ok:
        raise ConfigError(f"{key} {message} (got {value!r})")
