"""Output files that appear whole or not at all: written to a temporary file beside the target, then renamed
(a rename within one folder is atomic, so a reader, or a resumed evaluation, never sees half a file)."""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


def temporary_file(path: Path, suffix: str = ".tmp") -> Path:
    """A new empty hidden file in ``path``'s folder; ``suffix`` for writers that go by the extension."""
    fd, tmp = tempfile.mkstemp(dir=Path(path).parent, prefix=f".{Path(path).name}.", suffix=suffix)
    os.close(fd)
    return Path(tmp)


def commit(tmp: Path, path: Path, finish: Callable[[], None]) -> Path:
    """Call ``finish`` (what completes ``tmp``), then rename ``tmp`` to ``path``; ``tmp`` is removed if
    either fails."""
    try:
        finish()
        tmp.chmod(0o644)  # mkstemp makes it 0600: outputs are readable like any other file
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return Path(path)


def atomic_write(path: Path, write: Callable[[Path], None], suffix: str = ".tmp") -> Path:
    """``write(tmp)`` to a temporary file beside ``path``, then rename it to ``path``."""
    tmp = temporary_file(path, suffix)
    return commit(tmp, path, lambda: write(tmp))


def write_text(path: Path, text: str) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_text(text))


def write_json(path: Path, data: Any) -> Path:
    """Indented JSON; NaN and infinities become null (JSON has no such numbers)."""
    return write_text(path, json.dumps(_finite(data), indent=2, allow_nan=False))


def write_npz(path: Path, **arrays: np.ndarray) -> Path:
    return atomic_write(path, lambda tmp: np.savez_compressed(tmp, **arrays), suffix=".npz")  # .npz: or numpy adds it


def _finite(data: Any) -> Any:
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {k: _finite(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [_finite(v) for v in data]
    return data
