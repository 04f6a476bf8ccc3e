"""A piece budget that holds: convex pieces merged, cheapest first, until there are few enough.

Surface pieces (``funart.export.surface_pieces``) follow a component's surface per facing
direction and sheet, so a small curved component (a knob ring, a burner cap) still gives tens of
pieces when its cells cannot grow any coarser. ``merge_pieces`` brings any list of pieces down to
a budget: it joins, one pair at a time, the two pieces whose joint bounding box adds the least
volume over their own two boxes, every box grown by ``pad_m`` on each side (their hull lies
inside the joint box, so this bounds what the merged hull fills that neither filled before; the
growth gives flat pieces a volume, so two strips side by side in a panel join before two
coplanar strips across an opening; ties go to the lowest indices), and the merged piece is the
hull of both. An inside corner is filled only when nothing cheaper is left. The work is O(n^2) in the number of pieces, set by the geometry alone:
the same input gives the same pieces on any machine.
"""

from __future__ import annotations

import numpy as np
import scipy.spatial

MAX_POINTS = 256
"""a merged piece with more points than this keeps only its hull's vertices"""


def _hull_points(points: np.ndarray) -> np.ndarray:
    if len(points) <= MAX_POINTS:
        return points
    try:
        return points[scipy.spatial.ConvexHull(points).vertices]
    except scipy.spatial.QhullError:  # flat or degenerate: the hull is cleaned (thickened) later
        return points


def merge_pieces(pieces: list[np.ndarray], max_pieces: int, pad_m: float = 0.001) -> list[np.ndarray]:
    """``pieces`` ((N_i, 3) point sets, each a convex piece as its points) merged until at most
    ``max_pieces`` are left (module docstring); the input when it is already within the budget.
    The merged pieces keep the order of their first member."""
    if max_pieces < 1:
        raise ValueError(f"merge_pieces: max_pieces must be >= 1, got {max_pieces}")
    n = len(pieces)
    if n <= max_pieces:
        return list(pieces)
    points = [np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in pieces]
    lo = np.array([p.min(axis=0) for p in points]) - pad_m
    hi = np.array([p.max(axis=0) for p in points]) + pad_m
    alive = np.ones(n, dtype=bool)

    def added_volume(i: int) -> np.ndarray:  # (n,) what the box around piece i and each other adds
        own = np.prod(hi - lo, axis=1)
        v = np.prod(np.maximum(hi, hi[i]) - np.minimum(lo, lo[i]), axis=1) - own - own[i]
        v[~alive] = np.inf
        v[i] = np.inf
        return v

    cost = np.stack([added_volume(i) for i in range(n)])
    for _ in range(n - max_pieces):
        k = int(np.argmin(cost))  # row-major: the lowest (i, j) among equal costs
        i, j = sorted(divmod(k, n))
        points[i] = _hull_points(np.concatenate([points[i], points[j]]))
        lo[i], hi[i] = np.minimum(lo[i], lo[j]), np.maximum(hi[i], hi[j])
        alive[j] = False
        cost[j, :] = cost[:, j] = np.inf
        cost[i, :] = cost[:, i] = added_volume(i)
    return [points[i] for i in np.flatnonzero(alive)]
