"""O-Voxel -> triangle mesh by dual contouring (TRELLIS.2's ``flexible_dual_grid_to_mesh``).

For every set flag a of cell x, the dual vertices of the 4 cells x + EDGE_NEIGHBOUR_OFFSETS[a]
(x-edge: [0,0,0],[0,0,1],[0,1,1],[0,1,0]; y-edge: [0,0,0],[1,0,0],[1,0,1],[0,0,1];
z-edge: [0,0,0],[0,1,0],[1,1,0],[1,0,0]) form a quad; quads with a missing cell are dropped.
In that vertex order every quad's winding normal points to -a. Each quad is split into two
triangles along the diagonal (0-2 or 1-3) whose two triangle normals agree better (larger
cosine between the unit normals; TRELLIS.2's C++ picks the smaller angle the same way).

Orientation: O-Voxel flags carry no sign. When ``outward_positive`` is present (both FunArt
converters fill it: TSDF sign, mesh face normals), quads whose outside faces +a are reversed so
every triangle winds counter-clockwise seen from outside (normals point out). Without it the
TRELLIS.2 winding is kept (normals toward -a) and, with ``fix_orientation=True``, trimesh makes
the winding consistent per connected component and outward where the mesh is watertight.
"""

from __future__ import annotations

import logging
from typing import Literal

import numpy as np
import trimesh

from funart.ovoxel.format import OVoxel
from funart.ovoxel.grid import EDGE_NEIGHBOUR_OFFSETS, encode, in_range, lookup

log = logging.getLogger(__name__)

# Triangle splits of a quad (0, 1, 2, 3): along diagonal 0-2 or along 1-3, both keeping the quad's winding.
_SPLIT_02 = np.array([[0, 1, 2], [0, 2, 3]])
_SPLIT_13 = np.array([[0, 1, 3], [1, 2, 3]])


def ovoxel_quads(ov: OVoxel, orient: bool = True) -> np.ndarray:
    """(L, 4) int64 row indices of the dual quads, one per set flag whose 4 cells are all active.

    Ordered by axis (x, y, z), then by flagged row. With ``orient`` and ``ov.outward_positive``,
    quads are wound counter-clockwise seen from the outside.
    """
    R = ov.resolution
    keys = encode(ov.coords, R)  # ascending by the OVoxel invariant
    quads = []
    for a in range(3):
        rows = np.nonzero(ov.flags[:, a])[0]
        if len(rows) == 0:
            continue
        nb = ov.coords[rows].astype(np.int64)[:, None, :] + EDGE_NEIGHBOUR_OFFSETS[a][None]  # [L, 4, 3]
        flat = nb.reshape(-1, 3)
        idx = np.full(len(flat), -1, dtype=np.int64)
        ok = in_range(flat, R)
        idx[ok] = lookup(keys, encode(flat[ok], R))
        idx = idx.reshape(-1, 4)
        valid = np.all(idx >= 0, axis=1)
        q = idx[valid]
        if orient and ov.outward_positive is not None:
            flip = ov.outward_positive[rows[valid], a]
            q[flip] = q[flip][:, ::-1]
        quads.append(q)
    if not quads:
        return np.zeros((0, 4), dtype=np.int64)
    return np.concatenate(quads)


def split_quads(vertices: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """(L, 4) quads over (V, 3) vertices -> (2L, 3) triangles, each quad along its better diagonal."""
    if len(quads) == 0:
        return np.zeros((0, 3), dtype=np.int64)
    v = np.asarray(vertices, dtype=np.float64)

    def cosine(split: np.ndarray) -> np.ndarray:
        t = quads[:, split]  # [L, 2, 3]
        p = v[t]  # [L, 2, 3, 3]
        n = np.cross(p[:, :, 1] - p[:, :, 0], p[:, :, 2] - p[:, :, 0])  # [L, 2, 3]
        n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
        return np.sum(n[:, 0] * n[:, 1], axis=-1)

    use_02 = cosine(_SPLIT_02) >= cosine(_SPLIT_13)
    tris = np.where(use_02[:, None, None], quads[:, _SPLIT_02], quads[:, _SPLIT_13])  # [L, 2, 3]
    return tris.reshape(-1, 3)


def ovoxel_to_mesh(
    ov: OVoxel,
    frame: Literal["canonical", "metric"] = "metric",
    fix_orientation: bool = True,
) -> trimesh.Trimesh:
    """Dual-contouring mesh of an O-Voxel.

    frame: "metric" (tau^-1, the frame ``ov.canonical`` was fitted in, m) or "canonical".
    Vertex i of the mesh is the dual vertex of row i (all N rows are kept, unreferenced ones
    included, so per-voxel data indexes the mesh vertices directly; call
    ``remove_unreferenced_vertices()`` on the result if that is unwanted).
    fix_orientation: only used without ``outward_positive`` (see the module docstring).
    """
    if frame not in ("canonical", "metric"):
        raise ValueError(f"ovoxel_to_mesh: frame must be 'canonical' or 'metric', got {frame!r}")
    verts = ov.positions_metric() if frame == "metric" else ov.positions_canonical()
    # Diagonals are chosen in grid units so the triangulation does not depend on the output frame.
    faces = split_quads(ov.positions_grid(), ovoxel_quads(ov))
    mesh = trimesh.Trimesh(vertices=verts, faces=faces, process=False)
    if ov.outward_positive is None and fix_orientation and len(faces):
        trimesh.repair.fix_normals(mesh)
    return mesh
