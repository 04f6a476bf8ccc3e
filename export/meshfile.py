"""Deterministic Wavefront OBJ bytes (one mesh per file: MuJoCo merges a multi-object OBJ)."""

from __future__ import annotations

import numpy as np
import trimesh


def obj_bytes(mesh: trimesh.Trimesh, transform: np.ndarray | None = None) -> bytes:
    """OBJ text of ``mesh`` (vertices and triangles only, %.9g), optionally moved by (4, 4) ``transform``."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    if transform is not None:
        v = v @ transform[:3, :3].T + transform[:3, 3]
    f = np.asarray(mesh.faces, dtype=np.int64) + 1
    # one format operation per block (the bytes np.savetxt writes, without its per-row loop)
    text = "# funart export\n" + ("v %.9g %.9g %.9g\n" * len(v)) % tuple(v.ravel().tolist()) + ("f %d %d %d\n" * len(f)) % tuple(f.ravel().tolist())
    return text.encode("ascii")
