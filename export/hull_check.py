"""Is a collision mesh one closed convex volume? The per-piece check of every exported hull.

MuJoCo takes the convex hull of whatever a collision mesh holds, so a piece that is open, in
several parts, inside out, not convex or flat would silently collide as something else (or make
Qhull fail). ``hull_problem`` works straight from the vertex and face arrays (no trimesh caches:
an export validates thousands of pieces in three formats).
"""

from __future__ import annotations

import numpy as np
import scipy.spatial
import trimesh

from funart.export.hulls import principal_extents

MIN_HULL_THICKNESS_M = 1e-4


def hull_problem(mesh: trimesh.Trimesh) -> str | None:
    """What is wrong with ``mesh`` as a collision piece, None when it is one closed convex volume
    at least ``MIN_HULL_THICKNESS_M`` thick: one closed piece = every edge in exactly two faces
    and Euler characteristic 2; convex = outward volume equal to its Qhull hull's, within the
    rounding of float32 points (USD stores them so; ~1e-7 m over the surface, which trimesh's
    ``is_convex`` does not allow)."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    if len(f) < 4 or len(v) < 4:
        return f"collision mesh has {len(v)} vertices / {len(f)} faces"
    ext, _ = principal_extents(v)
    if ext[0] < MIN_HULL_THICKNESS_M:
        return f"collision mesh is degenerate (thickness {ext[0]:.2e} m; Qhull fails on planar hulls)"
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, uses = np.unique(edges[:, 0] * len(v) + edges[:, 1], return_counts=True)
    if len(np.unique(f)) - len(uses) + len(f) > 2:  # Euler: one closed piece has 2
        return "collision mesh has several pieces (MuJoCo merges them into one hull)"
    try:
        hull_vol = float(scipy.spatial.ConvexHull(v).volume)
    except Exception as exc:
        return f"Qhull failed on the collision mesh: {exc}"
    tri = v[f]
    volume = float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()) / 6.0
    area = 0.5 * float(np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())
    slack = 1e-6 * hull_vol + 1e-7 * area + 1e-15
    if np.any(uses != 2) or volume <= 0 or abs(volume - hull_vol) > slack:
        return f"collision mesh is not a closed convex volume (volume {volume:.3g} vs hull {hull_vol:.3g} m^3)"
    return None
