"""Counter-based noise for the samplers: every number is a pure function of (seed, draw, stream, index).

Why not ``torch.Generator``: its CPU generator (Mersenne Twister) is serial and cost about as much as
the whole compiled rollout, and inductor's own CPU random numbers were slower still (docs/architecture.md).
An integer hash is a handful of elementwise tensor ops, so ``torch.compile`` fuses it into the sampling
kernel, and it gives the same numbers on every device, so CPU and CUDA solves can be compared sample
for sample.

The hash is the 32-bit integer mix with multiplier 0x45d9f3b. Per-sample bits are computed in int32,
whose products wrap modulo 2^32, as the hash's do, with logical shifts written as arithmetic shifts and a
mask: twice the vector lanes of int64, and the same bits (``mix`` on Python ints, or int64 tensors masked
to 32 bits, is the reference). Normals come from pairs of uniforms by Box-Muller.
"""

from __future__ import annotations

import math

import torch

_MASK = 0xFFFFFFFF
_MULTIPLIER = 0x45D9F3B
_GOLDEN = 0x9E3779B9  # odd constant that spreads consecutive stream numbers


def mix(x):
    """Hash of 32-bit values (int or int64 tensor) to 32-bit values."""
    x = (((x >> 16) ^ x) * _MULTIPLIER) & _MASK
    x = (((x >> 16) ^ x) * _MULTIPLIER) & _MASK
    return (x >> 16) ^ x


def _shift16(x: torch.Tensor) -> torch.Tensor:
    """Logical x >> 16 of int32 tensors holding 32-bit patterns."""
    return (x >> 16) & 0xFFFF


def mix32(x: torch.Tensor) -> torch.Tensor:
    """``mix`` of int32 tensors holding 32-bit patterns (the same bits, as int32)."""
    x = (_shift16(x) ^ x) * _MULTIPLIER
    x = (_shift16(x) ^ x) * _MULTIPLIER
    return _shift16(x) ^ x


def as_int32(x: torch.Tensor) -> torch.Tensor:
    """int64 values in [0, 2^32) as the int32 tensors of the same bit patterns."""
    return torch.where(x >= 2**31, x - 2**32, x).to(torch.int32)


class NoiseSource:
    """Owns the seed and a draw counter; ``next_key`` hands one draw's key to a ``NoiseStream``.

    The counter is a Python int and each key is hashed on the host (``mix`` of Python ints gives the
    tensors' bits) and handed over as a new 0-d tensor: one op a tick instead of the hash's eleven, no host
    sync, and a compiled consumer sees the same input every tick (no recompilation).
    """

    def __init__(self, seed: int, device: torch.device):
        self.seed_key = mix(seed & _MASK)
        self.device = device
        self.draws = 0

    def reset(self) -> None:
        self.draws = 0

    def next_key(self) -> torch.Tensor:
        key = mix(self.draws ^ self.seed_key)
        self.draws += 1
        return torch.full((), key, dtype=torch.int64, device=self.device)


class NoiseStream:
    """Uniform and normal tensors from one draw's key; each call uses a fresh stream of that key."""

    def __init__(self, key: torch.Tensor):
        self.key = key
        self.streams = 0

    def _bits(self, count: int) -> torch.Tensor:
        """(count,) int32 random 32-bit patterns."""
        self.streams += 1
        stream_key = as_int32(mix(self.key ^ ((self.streams * _GOLDEN) & _MASK)))
        index = torch.arange(count, dtype=torch.int32, device=self.key.device)
        return mix32(mix32(index) ^ stream_key)

    def uniform(self, shape: tuple[int, ...], dtype: torch.dtype) -> torch.Tensor:
        """Uniform in the open interval (0, 1), 24 bits of resolution."""
        count = math.prod(shape)
        top = (self._bits(count) >> 8) & 0xFFFFFF  # the upper 24 bits
        return ((top.to(dtype) + 0.5) * 2.0**-24).reshape(shape)

    def normal(self, shape: tuple[int, ...], dtype: torch.dtype) -> torch.Tensor:
        """Standard normal by Box-Muller: each pair of uniforms gives a cosine and a sine normal."""
        count = math.prod(shape)
        pairs = (count + 1) // 2
        u = self.uniform((2, pairs), dtype)
        radius = torch.sqrt(-2.0 * torch.log(u[0]))
        angle = (2.0 * math.pi) * u[1]
        return torch.cat([radius * torch.cos(angle), radius * torch.sin(angle)])[:count].reshape(shape)
