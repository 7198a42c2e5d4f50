"""Unitree's CRC of a low-level message, the SDK's value at a quarter of its CPU time.

The SDK's ``CRC.Crc`` packs the message (``struct.pack`` of its fields), turns the packed bytes into a list of
32-bit words in a Python loop, copies that list into a ctypes array and runs its C routine on it. The loop
and the copy are three quarters of its 100-160 us (docs/unitree.md), paid on every LowState and LowCmd at
the torque rate, by the bridge and by the simulated robot. ``checksum()`` keeps the SDK's packing and its C
routine, and hands the packed bytes to the routine as one buffer.
"""

from __future__ import annotations

import ctypes

import numpy as np
from unitree_sdk2py.utils.crc import CRC


class _PackedOnce(CRC):
    """The SDK's CRC with the packed bytes passed to its C routine as they are (Linux: the routine's
    library is there)."""

    _Singleton__instance = None  # an instance of its own: the SDK's CRC is a singleton

    def _CRC__Trans(self, packed: bytes) -> bytes:  # the SDK's name for its loop over the words
        return packed

    def _crc_ctypes(self, packed: bytes) -> int:
        words = np.frombuffer(packed, dtype="<u4")[:-1]  # the CRC field itself left out, as the SDK does
        return self.crc_lib.crc32_core(words.ctypes.data_as(ctypes.POINTER(ctypes.c_uint32)), len(words))


def checksum() -> CRC:
    """An object whose ``Crc(msg)`` is the SDK's CRC of a unitree_go (or unitree_hg) LowState_ or LowCmd_:
    the fast one where the SDK runs its C routine (Linux), else the SDK's own."""
    sdk = CRC()
    return _PackedOnce() if getattr(sdk, "crc_lib", None) is not None and sdk.platform == "Linux" else sdk
