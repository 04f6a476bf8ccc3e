"""Connected components of point sets through their integer grid cells (vectorised, scipy graphs)."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from funart.mapping.keys import pack_coords


def _forward_offsets(radius: int) -> np.ndarray:
    """Half of the (2r+1)^3 - 1 neighbour offsets (the other half is their negation)."""
    r = np.arange(-radius, radius + 1)
    offs = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    keys = offs[:, 0] * 1_000_000 + offs[:, 1] * 1_000 + offs[:, 2]
    return offs[keys > 0]


def cell_components(cells: np.ndarray, radius: int = 1) -> np.ndarray:
    """(P,) int64 component id per row of (P, 3) int cells; cells within Chebyshev ``radius`` connect.

    Rows sharing a cell share a component. Component ids are 0..C-1 in order of first appearance
    of their smallest cell key (deterministic).
    """
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
    if len(cells) == 0:
        return np.zeros(0, dtype=np.int64)
    keys = pack_coords(cells)
    uniq, inverse = np.unique(keys, return_inverse=True)
    ucells = cells[np.unique(inverse, return_index=True)[1]]
    src, dst = [], []
    for off in _forward_offsets(radius):
        nk = pack_coords(ucells + off)
        pos = np.minimum(np.searchsorted(uniq, nk), len(uniq) - 1)
        hit = uniq[pos] == nk
        src.append(np.flatnonzero(hit))
        dst.append(pos[hit])
    src_a = np.concatenate(src)
    dst_a = np.concatenate(dst)
    n = len(uniq)
    graph = coo_matrix((np.ones(len(src_a), dtype=np.int8), (src_a, dst_a)), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    # renumber by the smallest key in each component (uniq is sorted, so first occurrence)
    _, first = np.unique(comp, return_index=True)
    order = np.argsort(first, kind="stable")
    remap = np.empty(len(order), dtype=np.int64)
    remap[np.unique(comp)[order]] = np.arange(len(order))
    return remap[comp][inverse.reshape(-1)]


def keep_major_components(cells: np.ndarray, min_fraction: float, radius: int = 1) -> np.ndarray:
    """(P,) bool: rows in components holding at least ``min_fraction`` of all rows."""
    comp = cell_components(cells, radius)
    if len(comp) == 0:
        return np.zeros(0, dtype=bool)
    sizes = np.bincount(comp)
    return sizes[comp] >= min_fraction * len(comp)
