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


def _field(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def positive(config: object, prefix: str, *keys: str) -> None:
    """Each ``config.<key>`` a positive finite number, else a ConfigError naming ``prefix.key``."""
    for key in keys:
        value = getattr(config, key)
        require(finite(value) and value > 0, _field(prefix, key), "must be positive and finite", value)


def positive_or_derived(config: object, prefix: str, *keys: str) -> None:
    """Each ``config.<key>`` None (derived from the model) or a positive finite number."""
    for key in keys:
        value = getattr(config, key)
        require(value is None or (finite(value) and value > 0), _field(prefix, key),
                "must be positive and finite (or null: derived)", value)


def non_negative(config: object, prefix: str, *keys: str) -> None:
    """Each ``config.<key>`` a non-negative finite number, else a ConfigError naming ``prefix.key``."""
    for key in keys:
        value = getattr(config, key)
        require(finite(value) and value >= 0, _field(prefix, key), "must be non-negative and finite", value)


def one_of(value: object, key: str, choices: Iterable[object]) -> None:
    """``value`` one of ``choices``, else a ConfigError naming ``key`` and listing them."""
    choices = list(choices)
    require(value in choices, key, f"must be one of {choices}", value)
