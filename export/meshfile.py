"""Deterministic Wavefront OBJ bytes (one mesh per file: MuJoCo merges a multi-object OBJ)."""

from __future__ import annotations

import io

import numpy as np
import trimesh


def obj_bytes(mesh: trimesh.Trimesh, transform: np.ndarray | None = None) -> bytes:
    """OBJ text of ``mesh`` (vertices and triangles only, %.9g), optionally moved by (4, 4) ``transform``."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    if transform is not None:
        v = v @ transform[:3, :3].T + transform[:3, 3]
    buf = io.StringIO()
    buf.write("# funart export\n")
    np.savetxt(buf, v, fmt="v %.9g %.9g %.9g")
    np.savetxt(buf, np.asarray(mesh.faces, dtype=np.int64) + 1, fmt="f %d %d %d")
    return buf.getvalue().encode("ascii")
