"""Per-voxel ground-truth labels: which part and which FIE each O-Voxel cell belongs to.

Each active cell's metric dual vertex is matched to the nearest annotated surface of the
ground-truth object at rest (the base mesh, every part mesh, and the FIE face regions on them):

- ``part``: 0 = base, i + 1 = ``obj.parts[i]``, -1 = farther than ``max_distance_m`` from every
  annotated surface (or nothing annotated): background / clutter / reconstruction noise.
- ``fie``: index into ``obj.all_fies`` order (base FIEs first, then each part's), -1 = the nearest
  face is not in any FIE's ``face_indices`` (or the cell is beyond the gate). A face listed by two
  FIEs goes to the later one.

The O-Voxel's metric frame is the one its ``canonical`` was fitted in: the object frame for the
GT-mesh route, the world frame for a world-frame TSDF. ``T_frame_obj`` maps object coordinates
into that frame (``obj.T_world_obj`` for the TSDF route; identity by default).

Nearest faces are found through a k-d tree of dense deterministic surface samples (k nearest
samples -> their faces -> exact point-triangle distances), so the reported distance is exact for
the face chosen and the chosen face is the nearest one up to the sample spacing.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from funart.errors import InputError, listed
from funart.geometry import as_transform, is_rigid, transform_points
from funart.ovoxel.format import OVoxel
from funart.scene import ArticulatedObject

log = logging.getLogger(__name__)

BACKGROUND = -1


@dataclass(frozen=True, eq=False)
class VoxelLabels:
    """Labels of the N rows of one O-Voxel (same row order).

    part: (N,) int32, 0 = base, i + 1 = parts[i], -1 = beyond the gate.
    fie: (N,) int32 index into ``fie_names``, -1 = none.
    distance_m: (N,) float32 distance of the dual vertex to the nearest annotated surface (m, inf if none).
    part_names: ("base", *part names); fie_names: FIE names in ``obj.all_fies`` order.
    """

    part: np.ndarray
    fie: np.ndarray
    distance_m: np.ndarray
    part_names: tuple[str, ...]
    fie_names: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.part)

    def part_mask(self, name: str) -> np.ndarray:
        """(M,) int64 row indices labelled with part ``name`` ("base" or a part name)."""
        if name not in self.part_names:
            raise KeyError(f"no part {name!r}. Available: {listed(self.part_names)}")
        return np.nonzero(self.part == self.part_names.index(name))[0].astype(np.int64)

    def fie_mask(self, name: str) -> np.ndarray:
        """(M,) int64 row indices labelled with FIE ``name``."""
        if name not in self.fie_names:
            raise KeyError(f"no FIE {name!r}. Available: {listed(self.fie_names)}")
        return np.nonzero(self.fie == self.fie_names.index(name))[0].astype(np.int64)


def _labelled_soup(obj: ArticulatedObject) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All annotated triangles (object frame) with per-face part and FIE labels."""
    tris, part_lab, fie_lab = [], [], []
    fie_index = {fie.name: i for i, (_, fie) in enumerate(obj.all_fies)}
    owners = [(0, obj.base_mesh, obj.base_fies)] + [(i + 1, p.mesh, p.fies) for i, p in enumerate(obj.parts)]
    for label, mesh, fies in owners:
        if mesh is None:
            continue
        faces = np.asarray(mesh.faces, dtype=np.int64)
        tris.append(np.asarray(mesh.vertices, dtype=np.float64)[faces])
        part_lab.append(np.full(len(faces), label, dtype=np.int32))
        f_lab = np.full(len(faces), BACKGROUND, dtype=np.int32)
        for fie in fies:
            if fie.face_indices is not None:
                f_lab[fie.face_indices] = fie_index[fie.name]
        fie_lab.append(f_lab)
    if not tris:
        return np.zeros((0, 3, 3)), np.zeros(0, np.int32), np.zeros(0, np.int32)
    return np.concatenate(tris), np.concatenate(part_lab), np.concatenate(fie_lab)


def _surface_samples(tris: np.ndarray, spacing: float, max_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Deterministic samples: every face centroid plus ~area / spacing^2 random points per face."""
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    total = float(area.sum())
    spacing = max(spacing, np.sqrt(total / max(max_samples, 1)) if total > 0 else spacing)
    extra = np.floor(area / spacing**2).astype(np.int64)
    face = np.concatenate([np.arange(len(tris)), np.repeat(np.arange(len(tris)), extra)])
    rng = np.random.default_rng(0)
    r1 = rng.random(len(face) - len(tris))
    r2 = rng.random(len(face) - len(tris))
    s = np.sqrt(r1)
    bary = np.concatenate([np.full((len(tris), 3), 1.0 / 3.0), np.stack([1 - s, s * (1 - r2), s * r2], axis=1)])
    pts = np.einsum("nk,nkd->nd", bary, tris[face])
    return pts, face


def nearest_faces(
    points: np.ndarray, tris: np.ndarray, spacing: float, k: int = 8, max_samples: int = 2_000_000
) -> tuple[np.ndarray, np.ndarray]:
    """For (N, 3) points: (distance (N,), face (N,)) to the nearest of the (F, 3, 3) triangles.

    Candidates are the faces of the k nearest surface samples (spacing ~ ``spacing``).
    """
    pts, face_of = _surface_samples(tris, spacing, max_samples)
    tree = cKDTree(pts)
    k = min(k, len(pts))
    _, idx = tree.query(points, k=k)
    idx = np.asarray(idx).reshape(len(points), k)
    cand = face_of[idx]  # [N, k]
    q = np.repeat(points, k, axis=0)
    closest = trimesh.triangles.closest_point(tris[cand.reshape(-1)], q)
    dist = np.linalg.norm(closest - q, axis=1).reshape(len(points), k)
    best = np.argmin(dist, axis=1)
    rows = np.arange(len(points))
    return dist[rows, best], cand[rows, best]


def transfer_labels(
    ovoxel: OVoxel,
    obj: ArticulatedObject,
    max_distance_m: float,
    T_frame_obj: np.ndarray | None = None,
) -> VoxelLabels:
    """Label every O-Voxel cell with its GT part and FIE by the nearest annotated surface.

    ovoxel: any O-Voxel of the object (GT-mesh route or reconstructed).
    obj: the ground-truth object (meshes in the object frame at rest).
    max_distance_m: gate; cells whose dual vertex is farther from every annotated surface stay -1.
    T_frame_obj: (4, 4) object -> the O-Voxel's metric frame (e.g. ``obj.T_world_obj`` for a
        world-frame TSDF); identity when None.
    """
    if not np.isfinite(max_distance_m) or max_distance_m <= 0:
        raise InputError(f"transfer_labels: max_distance_m must be positive, got {max_distance_m!r}")
    T = as_transform(T_frame_obj)
    if not is_rigid(T):
        raise InputError("transfer_labels: T_frame_obj must be a (4, 4) rigid transform")
    part_names = ("base", *(p.name for p in obj.parts))
    fie_names = tuple(f.name for _, f in obj.all_fies)
    n = len(ovoxel)
    part = np.full(n, BACKGROUND, dtype=np.int32)
    fie = np.full(n, BACKGROUND, dtype=np.int32)
    distance = np.full(n, np.inf, dtype=np.float32)
    tris, part_lab, fie_lab = _labelled_soup(obj)
    if n == 0 or len(tris) == 0:
        if len(tris) == 0:
            log.warning("transfer_labels: object %s has no meshes; every cell is background", obj.name)
        return VoxelLabels(part, fie, distance, part_names, fie_names)
    p_obj = transform_points(np.linalg.inv(T), ovoxel.positions_metric())
    spacing = 0.5 * min(ovoxel.voxel_size_m, max_distance_m)
    dist, face = nearest_faces(p_obj, tris, spacing)
    near = dist <= max_distance_m
    part[near] = part_lab[face[near]]
    fie[near] = fie_lab[face[near]]
    distance[:] = dist
    log.debug("transfer_labels: %d of %d cells within %.3g m of %s", int(near.sum()), n, max_distance_m, obj.name)
    return VoxelLabels(part, fie, distance, part_names, fie_names)
