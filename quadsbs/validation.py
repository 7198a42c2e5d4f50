"""Refusing impossible configuration values with the field named."""

from __future__ import annotations


class ConfigError(ValueError):
    """A configuration value is impossible; the message names the field."""


def require(ok: bool, key: str, message: str, value: object) -> None:
    """Raise ``ConfigError("key message (got value)")`` unless ``ok``."""
    if not ok:
        raise ConfigError(f"{key} {message} (got {value!r})")
