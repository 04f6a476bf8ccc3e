"""Subprocess entry point that runs CoACD on one mesh: ``python -m funart.export._coacd_worker IN OUT``.

CoACD can segfault (preprocess "off" on self-intersecting soups) or run for a minute, so
``funart.export.collision`` never calls it in-process. IN is an .npz with ``vertices`` (V, 3)
float64, ``faces`` (F, 3) int32 and ``params`` (a JSON string of ``coacd.run_coacd`` keyword
arguments); OUT receives ``vertices`` (sum V_i, 3) float64, ``faces`` (sum F_i, 3) int64 with
per-hull indices, and ``vertex_counts`` / ``face_counts`` (H,) int64.
"""

from __future__ import annotations

import json
import sys

import numpy as np


def main(argv: list[str]) -> int:
    src, dst = argv
    import coacd

    coacd.set_log_level("error")
    with np.load(src, allow_pickle=False) as data:
        vertices = np.ascontiguousarray(data["vertices"], dtype=np.float64)
        faces = np.ascontiguousarray(data["faces"], dtype=np.int32)
        params = json.loads(str(data["params"]))
    parts = coacd.run_coacd(coacd.Mesh(vertices, faces), **params)
    verts = [np.asarray(v, dtype=np.float64).reshape(-1, 3) for v, _ in parts]
    tris = [np.asarray(f, dtype=np.int64).reshape(-1, 3) for _, f in parts]
    np.savez(
        dst,
        vertices=np.concatenate(verts) if verts else np.zeros((0, 3)),
        faces=np.concatenate(tris) if tris else np.zeros((0, 3), np.int64),
        vertex_counts=np.array([len(v) for v in verts], dtype=np.int64),
        face_counts=np.array([len(f) for f in tris], dtype=np.int64),
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
