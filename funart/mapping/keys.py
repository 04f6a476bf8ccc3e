"""Packed int64 keys of signed integer grid coordinates (voxels, blocks, cells): sortable, so sets
of coordinates are searched with ``np.searchsorted`` instead of per-coordinate Python loops."""

from __future__ import annotations

import numpy as np

_OFF = 1 << 20  # packed coordinates hold -2^20 .. 2^20 - 1 per axis
_MASK = (1 << 21) - 1


def pack_coords(c: np.ndarray) -> np.ndarray:
    """(N, 3) int coordinates in [-2^20, 2^20) -> (N,) int64 keys whose order is lexicographic."""
    c = np.asarray(c, dtype=np.int64) + _OFF
    return (c[:, 0] << 42) | (c[:, 1] << 21) | c[:, 2]


def unpack_keys(k: np.ndarray) -> np.ndarray:
    """Inverse of ``pack_coords``: (N,) int64 -> (N, 3) int64."""
    k = np.asarray(k, dtype=np.int64)
    return np.stack([(k >> 42) & _MASK, (k >> 21) & _MASK, k & _MASK], axis=1) - _OFF


__all__ = ["pack_coords", "unpack_keys"]
