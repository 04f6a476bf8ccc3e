"""Integer grid helpers shared by the O-Voxel converters: keys, lookups, dilation.

Cells of an O-Voxel grid at resolution R are indexed (x, y, z) in [0, R); their corners in
[0, R]. A point ``p`` of the canonical cube [-0.5, 0.5]^3 has grid coordinates ``(p + 0.5) * R``;
cell (i, j, k) spans [i, i+1] x [j, j+1] x [k, k+1] in grid units.

Keys encode integer triples as one int64, ``key = (x * n + y) * n + z`` for a side ``n``
(R for cells, R + 1 for corners), so ascending keys are lexicographic (x, y, z) order.
"""

from __future__ import annotations

import numpy as np

# Unit vectors of the three axes.
AXES = np.eye(3, dtype=np.int64)

# The 8 corner offsets of a cell, index = dx + 2 dy + 4 dz.
CORNER_OFFSETS = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=np.int64)

# For an edge parallel to axis a whose lower corner is g, the 4 cells sharing it, in the
# TRELLIS.2 order (o_voxel.convert.flexible_dual_grid_to_mesh: the quad of an a-edge is the dual
# vertices of cells  flagged_cell + EDGE_NEIGHBOUR_OFFSETS[a][i]), where flagged_cell = g - e_b - e_c
# is the cell whose MAX corner in the two other axes touches the edge.
EDGE_NEIGHBOUR_OFFSETS = np.array(
    [
        [[0, 0, 0], [0, 0, 1], [0, 1, 1], [0, 1, 0]],  # x-edge
        [[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1]],  # y-edge
        [[0, 0, 0], [0, 1, 0], [1, 1, 0], [1, 0, 0]],  # z-edge
    ],
    dtype=np.int64,
)


def other_axes(axis: int) -> tuple[int, int]:
    """The two axes orthogonal to ``axis`` in cyclic order (b, c) = (a+1, a+2) mod 3."""
    return (axis + 1) % 3, (axis + 2) % 3


def encode(coords: np.ndarray, n: int) -> np.ndarray:
    """(N, 3) integer coords in [0, n) -> (N,) int64 keys, lexicographic (x, y, z) order."""
    c = np.asarray(coords, dtype=np.int64)
    return (c[:, 0] * n + c[:, 1]) * n + c[:, 2]


def decode(keys: np.ndarray, n: int) -> np.ndarray:
    """(N,) int64 keys -> (N, 3) int64 coords (inverse of :func:`encode`)."""
    keys = np.asarray(keys, dtype=np.int64)
    z = keys % n
    xy = keys // n
    return np.stack([xy // n, xy % n, z], axis=1)


def in_range(coords: np.ndarray, n: int) -> np.ndarray:
    """(N,) bool: all three coords in [0, n)."""
    c = np.asarray(coords)
    return np.all((c >= 0) & (c < n), axis=1)


def unique_keys(keys: np.ndarray) -> np.ndarray:
    """Ascending unique int64 keys (sort based: far faster than numpy 2's hash ``np.unique`` here)."""
    k = np.sort(np.asarray(keys, dtype=np.int64).ravel())
    if len(k) == 0:
        return k
    keep = np.empty(len(k), dtype=bool)
    keep[0] = True
    np.not_equal(k[1:], k[:-1], out=keep[1:])
    return k[keep]


def lookup(sorted_keys: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Row index of each ``query`` key in ascending unique ``sorted_keys``, -1 where absent."""
    sorted_keys = np.asarray(sorted_keys, dtype=np.int64)
    query = np.asarray(query, dtype=np.int64)
    if len(sorted_keys) == 0:
        return np.full(query.shape, -1, dtype=np.int64)
    idx = np.searchsorted(sorted_keys, query)
    idx_c = np.minimum(idx, len(sorted_keys) - 1)
    found = sorted_keys[idx_c] == query
    return np.where(found, idx_c, -1).astype(np.int64)


def dilate_cells(cell_keys: np.ndarray, resolution: int, radius: int) -> np.ndarray:
    """Chebyshev dilation of a set of cells by ``radius`` cells, clipped to [0, R)^3.

    cell_keys: (N,) int64 cell keys (side R). Returns ascending unique keys. Done as three
    separable 1-D dilations in key space (exact for a cube neighbourhood, far cheaper than
    (2r+1)^3 offsets).
    """
    keys = unique_keys(cell_keys)
    if radius <= 0 or len(keys) == 0:
        return keys
    R = int(resolution)
    for stride in (R * R, R, 1):  # x, y, z
        coord = (keys // stride) % R
        parts = [keys]
        for s in range(-radius, radius + 1):
            if s == 0:
                continue
            ok = (coord + s >= 0) & (coord + s < R)
            parts.append(keys[ok] + s * stride)
        keys = unique_keys(np.concatenate(parts))
    return keys


def key_offsets(offsets: np.ndarray, n: int) -> np.ndarray:
    """(K, 3) integer offsets -> (K,) key deltas for side n (valid while the result stays in range)."""
    o = np.asarray(offsets, dtype=np.int64).reshape(-1, 3)
    return (o[:, 0] * n + o[:, 1]) * n + o[:, 2]
