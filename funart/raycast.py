"""The one open3d ray caster: triangle meshes in, first hits of rays and closest points out.

Wraps ``open3d.t.geometry.RaycastingScene`` (Embree, CPU) for the preview renderer
(``funart.render``) and the virtual RGB-D camera (``funart.capture.render``). Meshes are
addressed by their index in the list given at construction (open3d's geometry ids stay inside);
empty meshes are allowed and never hit. open3d is imported on first use, so importing this module
is cheap.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

MeshArrays = tuple[np.ndarray, np.ndarray]
"""(vertices (V, 3) float, faces (F, 3) int) of one mesh, world frame."""


@dataclass(frozen=True, eq=False)
class RayCast:
    """First hits of N rays.

    t: (N,) float32 ray parameter of the hit (the distance for unit directions; inf: no hit).
    mesh: (N,) int64 index of the hit mesh in the caster's list (-1: no hit).
    face: (N,) int64 face of that mesh (-1: no hit).
    normal: (N, 3) float32 unit face normal, world frame (0 where nothing is hit).
    """

    t: np.ndarray
    mesh: np.ndarray
    face: np.ndarray
    normal: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        """(N,) bool: the ray hit a mesh."""
        return self.mesh >= 0


class Raycaster:
    """A RaycastingScene over ``meshes`` ((vertices, faces) pairs; None or no faces: never hit)."""

    def __init__(self, meshes: Sequence[MeshArrays | None]):
        import open3d as o3d  # heavy: imported on first use

        self._o3d = o3d
        self._scene = o3d.t.geometry.RaycastingScene()
        self.num_meshes = len(meshes)
        ids: dict[int, int] = {}
        for i, arrays in enumerate(meshes):
            if arrays is None or arrays[1] is None or len(arrays[1]) == 0:
                continue
            vertices, faces = arrays
            gid = self._scene.add_triangles(
                o3d.core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32)),
                o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)),
            )
            ids[int(gid)] = i
        self._lut = np.full(max(ids, default=-1) + 2, -1, np.int64)  # open3d id -> mesh index; last: none
        for gid, i in ids.items():
            self._lut[gid] = i

    @property
    def empty(self) -> bool:
        """No mesh can be hit."""
        return not np.any(self._lut >= 0)

    def _mesh_index(self, gids: np.ndarray, valid: np.ndarray) -> np.ndarray:
        return np.where(valid, self._lut[np.where(valid, gids, len(self._lut) - 1)], -1)

    def cast(self, rays: np.ndarray) -> RayCast:
        """First hits of (..., 6) rays [origin, direction] (world frame; float32 is what open3d takes).
        The result arrays have the rays' leading shape."""
        rays = np.ascontiguousarray(rays, dtype=np.float32)
        shape = rays.shape[:-1]
        if self.empty:
            return RayCast(np.full(shape, np.inf, np.float32), np.full(shape, -1, np.int64), np.full(shape, -1, np.int64),
                           np.zeros((*shape, 3), np.float32))
        out = self._scene.cast_rays(self._o3d.core.Tensor(rays))
        t = out["t_hit"].numpy()
        gids = out["geometry_ids"].numpy().astype(np.int64)
        hit = np.isfinite(t) & (gids != int(self._o3d.t.geometry.RaycastingScene.INVALID_ID))
        face = np.where(hit, out["primitive_ids"].numpy().astype(np.int64), -1)
        normal = np.where(hit[..., None], out["primitive_normals"].numpy(), 0.0).astype(np.float32)
        return RayCast(np.where(hit, t, np.inf).astype(np.float32), self._mesh_index(gids, hit), face, normal)

    def closest_points(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) float64 closest surface points of (N, 3) query points and (N,) int64 their mesh index."""
        q = self._o3d.core.Tensor(np.ascontiguousarray(np.asarray(points, dtype=np.float32).reshape(-1, 3)))
        out = self._scene.compute_closest_points(q)
        gids = out["geometry_ids"].numpy().astype(np.int64)
        valid = (gids >= 0) & (gids < len(self._lut) - 1)
        return out["points"].numpy().astype(np.float64), self._mesh_index(gids, valid)


__all__ = ["MeshArrays", "RayCast", "Raycaster"]
