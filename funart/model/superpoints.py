"""Superpoints: a geometric over-segmentation of an object's O-Voxel cells, and mask pooling on it.

``superpoints`` cuts the cells into patches of nearly one surface orientation with Felzenszwalb and
Huttenlocher's graph segmentation (IJCV 2004), the method of ScanNet's mesh segmentator that
SPFormer / Mask3D / OneFormer3D take their superpoints from: a k-nearest-neighbour graph over the
cell positions, edge weight ``1 - |n_i . n_j|`` from PCA normals (sign-free: a voxel shell has no
reliable outward side), a component C merging with another across an edge of weight w while
w <= Int(C) + k / |C|, then components below ``min_size`` merged into a neighbour. It reads positions
only: superpoints come from geometry, never from part labels or the rules.

Sizes are fractions of the object's cells (``k`` and ``min_size``), and finer inputs are first
pooled to a ``grid``^3 lattice over the canonical cube (one point per occupied lattice cell, its
cells' mean; every cell takes its lattice point's superpoint), so one setting means the same patch
scale at every O-Voxel resolution and the cost is bounded by the lattice.

``pool_cell_probs`` averages each query's cell probabilities over each superpoint (the mask of a
superpoint is all or nothing), as those decoders pool their mask scores.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funart.errors import ConfigError, shown


@dataclass(frozen=True)
class SuperpointConfig:
    """Graph segmentation settings (sizes as fractions of the object's cell count)."""

    k: float = 0.0
    """Felzenszwalb's scale: a component holding a fraction f of the cells accepts edges up to
    Int(C) + k / f (larger k: larger superpoints). 0 leaves only the size pass: cells merge along
    the smoothest edges first until every superpoint holds ``min_size`` of the cells (measured
    best for pooling the decoder's masks on training and validation objects, not pm-val)."""
    min_size: float = 2e-3
    """components smaller than this fraction of the cells merge into their best neighbour."""
    neighbours: int = 8
    """graph edges: each cell to its this many nearest cells (fewer than ``normal_neighbours``)."""
    normal_neighbours: int = 16
    """cells in each PCA normal fit."""
    grid: int = 64
    """lattice cells per side of the canonical cube that the segmentation runs on."""

    def __post_init__(self) -> None:
        for name in ("k", "min_size"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v < 1.0:
                raise ConfigError(f"SuperpointConfig.{name}: expected a number in [0, 1), got {shown(v)}")
        for name in ("neighbours", "normal_neighbours", "grid"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 3:
                raise ConfigError(f"SuperpointConfig.{name}: expected an integer >= 3, got {shown(v)}")
        if self.neighbours >= self.normal_neighbours:  # the graph's edges come from the normal fits' neighbour lists
            raise ConfigError(f"SuperpointConfig.neighbours: expected fewer than normal_neighbours ({self.normal_neighbours}), got {self.neighbours}")


def pca_normals(positions: np.ndarray, neighbours: int) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) -> (V, 3) unit normals (smallest principal direction of each cell's neighbourhood)
    and the (V, k) neighbour indices (each row starts with the cell itself)."""
    from scipy.spatial import cKDTree

    pts = np.asarray(positions, dtype=np.float64)
    k = min(neighbours, len(pts))
    _, idx = cKDTree(pts).query(pts, k=k)
    idx = idx.reshape(len(pts), k)
    nb = pts[idx] - pts[idx].mean(1, keepdims=True)
    cov = np.einsum("vki,vkj->vij", nb, nb)
    _, vecs = np.linalg.eigh(cov)
    return vecs[:, :, 0], idx


def _find(parent: list[int], a: int) -> int:
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


def _segment_graph(n: int, ei: np.ndarray, ej: np.ndarray, w: np.ndarray, k: float, min_size: int) -> np.ndarray:
    """Felzenszwalb-Huttenlocher over an edge list (sizes in cells); (n,) component roots."""
    order = np.argsort(w, kind="stable")
    ei, ej, w = ei[order].tolist(), ej[order].tolist(), w[order].tolist()
    parent, size, internal = list(range(n)), [1] * n, [0.0] * n
    for a, b, wt in zip(ei, ej, w):
        ra, rb = _find(parent, a), _find(parent, b)
        if ra != rb and wt <= internal[ra] + k / size[ra] and wt <= internal[rb] + k / size[rb]:
            if size[ra] < size[rb]:
                ra, rb = rb, ra
            parent[rb] = ra
            size[ra] += size[rb]
            internal[ra] = wt
    for a, b in zip(ei, ej):  # small components join along their lightest edges first
        ra, rb = _find(parent, a), _find(parent, b)
        if ra != rb and (size[ra] < min_size or size[rb] < min_size):
            if size[ra] < size[rb]:
                ra, rb = rb, ra
            parent[rb] = ra
            size[ra] += size[rb]
    return np.array([_find(parent, a) for a in range(n)], dtype=np.int64)


def superpoints(positions: np.ndarray, config: SuperpointConfig = SuperpointConfig()) -> np.ndarray:
    """(V, 3) canonical cell positions -> (V,) int64 superpoint ids 0..S-1 (numbered by first cell)."""
    pts = np.asarray(positions, dtype=np.float64)
    if len(pts) == 0:
        return np.zeros(0, dtype=np.int64)
    lattice = _ids_by_first(np.floor((pts + 0.5) * config.grid).astype(np.int64), axis=0)
    counts = np.bincount(lattice)
    centres = np.stack([np.bincount(lattice, weights=pts[:, a]) for a in range(3)], 1) / counts[:, None]
    return _segment_points(centres, config)[lattice]


def _ids_by_first(keys: np.ndarray, axis: int | None = None) -> np.ndarray:
    """(V,) ids 0..S-1 of the distinct keys (rows with ``axis=0``), numbered in the order each
    first occurs: deterministic, whatever order ``np.unique`` sorts them in."""
    _, first, inverse = np.unique(keys, axis=axis, return_index=True, return_inverse=True)
    return np.argsort(np.argsort(first))[inverse.reshape(-1)].astype(np.int64)


def _segment_points(pts: np.ndarray, config: SuperpointConfig) -> np.ndarray:
    """(P, 3) points -> (P,) superpoint ids numbered by first point."""
    n = len(pts)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if n <= config.normal_neighbours:
        return np.zeros(n, dtype=np.int64)
    normals, idx = pca_normals(pts, config.normal_neighbours)
    nb = idx[:, 1 : config.neighbours + 1]
    ei = np.repeat(np.arange(n), nb.shape[1])
    ej = nb.reshape(-1)
    lo, hi = np.minimum(ei, ej), np.maximum(ei, ej)
    code = np.unique((lo * n + hi)[lo != hi])  # each undirected edge once
    edges = np.stack([code // n, code % n], 1)
    w = 1.0 - np.abs(np.einsum("ei,ei->e", normals[edges[:, 0]], normals[edges[:, 1]]))
    roots = _segment_graph(n, edges[:, 0], edges[:, 1], w, config.k * n, int(np.ceil(config.min_size * n)))
    return _ids_by_first(roots)


def pool_cell_probs(cell_probs: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(Q, V) probabilities, (V,) superpoint ids -> (Q, V): each cell gets its superpoint's mean."""
    probs = np.asarray(cell_probs, dtype=np.float64)
    labels = np.asarray(labels, dtype=np.int64)
    if probs.shape[-1] != len(labels):
        raise ValueError(f"pool_cell_probs: {probs.shape[-1]} cells of probabilities but {len(labels)} superpoint ids")
    if len(labels) == 0:
        return probs.copy()
    from scipy.sparse import csr_matrix

    s = int(labels.max()) + 1
    onehot = csr_matrix((np.ones(len(labels)), (np.arange(len(labels)), labels)), shape=(len(labels), s))
    means = np.asarray(onehot.T @ probs.T).T / np.maximum(np.bincount(labels, minlength=s), 1)
    return means[:, labels]


__all__ = ["SuperpointConfig", "pca_normals", "pool_cell_probs", "superpoints"]
