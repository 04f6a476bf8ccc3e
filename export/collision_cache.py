"""On-disk cache of collision results: ``<cache_dir>/<key>.npz`` per body mesh and configuration.

The key is a SHA-256 of the cache format, the CoACD version, every ``CollisionConfig`` field
that can change the result (all but ``timeout_s``) and the mesh (vertices at float32 precision,
so a ``save_scene`` / ``load_scene`` round trip through PLY keeps it; faces as int64). Only
complete results are stored: never an empty one, never one where CoACD failed (a timeout
depends on the machine's load, so its fallback is recomputed next time instead of reused). An
entry that cannot be read, or holds no hull or a hull with fewer than 4 vertices or faces, is a
miss (with a warning), never an error.
"""

from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path

import numpy as np
import trimesh

from funart.errors import shown
from funart.fsio import atomic_write_bytes, npz_bytes

log = logging.getLogger(__name__)

CACHE_FORMAT = 3
"""Part of every key: 3 = surface pieces past a component's share are merged down to it
(``funart.export.piece_budget``); 2 = the decomposition of components (hulls, CoACD pieces,
surface boxes); 1 was one CoACD run per body. Bump it whenever the same config can give other hulls."""


def coacd_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("coacd")
    except PackageNotFoundError:
        return "unknown"


def key_vertices(mesh: trimesh.Trimesh) -> np.ndarray:
    """(V, 3) float64 vertices rounded to float32 precision, in the mesh's order (the key's view).

    Scene folders store meshes as binary PLY with float32 coordinates (``funart.scene.io``), so
    ``load_scene`` returns every vertex rounded to the nearest float32 while faces and vertex
    order come back unchanged; hashing the rounded values keeps the key across that round trip.
    """
    return np.asarray(mesh.vertices, dtype=np.float64).astype(np.float32).astype(np.float64)


def cache_key(mesh: trimesh.Trimesh, config_fields: dict) -> str:
    """SHA-256 hex of (cache format, CoACD version, ``config_fields``, mesh vertices and faces)."""
    h = hashlib.sha256()
    h.update(json.dumps({"format": CACHE_FORMAT, "coacd": coacd_version(), "config": config_fields}, sort_keys=True).encode())
    h.update(np.ascontiguousarray(key_vertices(mesh)).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return h.hexdigest()


def load_entry(path: Path) -> tuple[list[trimesh.Trimesh], dict] | None:
    """(hulls, meta) of the entry at ``path``, or None when it is missing or unusable."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"].reshape(-1)[0]))
            vertices, faces = np.asarray(data["vertices"], dtype=np.float64), np.asarray(data["faces"], dtype=np.int64)
            vcounts, fcounts = np.asarray(data["vertex_counts"], dtype=np.int64), np.asarray(data["face_counts"], dtype=np.int64)
        if meta.get("format") != CACHE_FORMAT or not isinstance(meta.get("method"), str):
            raise ValueError(f"entry format {shown(meta.get('format'))}, expected {CACHE_FORMAT}")
        if len(vcounts) == 0 or len(vcounts) != len(fcounts) or vcounts.min() < 4 or fcounts.min() < 4:
            raise ValueError(f"hull sizes {vcounts.tolist()[:8]} vertices / {fcounts.tolist()[:8]} faces (need >= 4 each)")
        if vcounts.sum() != len(vertices) or fcounts.sum() != len(faces) or not np.all(np.isfinite(vertices)):
            raise ValueError("vertex / face counts do not match the arrays")
        hulls = []
        for v, f in zip(np.split(vertices, np.cumsum(vcounts)[:-1]), np.split(faces, np.cumsum(fcounts)[:-1])):
            if f.min() < 0 or f.max() >= len(v):
                raise ValueError("a face index is out of range")
            hulls.append(trimesh.Trimesh(v, f, process=False))
    except Exception as exc:  # a corrupt, foreign or outdated file is a cache miss, never an error
        log.warning("ignoring unusable collision cache entry %s (%s)", path, exc)
        return None
    return hulls, meta


def store_entry(path: Path, hulls: list[trimesh.Trimesh], meta: dict) -> None:
    """Write an entry atomically; refuses an empty result (callers never cache one)."""
    if not hulls:
        raise ValueError("store_entry: an empty collision result is never cached")
    arrays = {
        "vertices": np.concatenate([h.vertices for h in hulls]),
        "faces": np.concatenate([h.faces for h in hulls]),
        "vertex_counts": np.array([len(h.vertices) for h in hulls], dtype=np.int64),
        "face_counts": np.array([len(h.faces) for h in hulls], dtype=np.int64),
        "meta": np.array(json.dumps({**meta, "format": CACHE_FORMAT})),
    }
    atomic_write_bytes(path, npz_bytes(arrays))
