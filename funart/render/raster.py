"""Ray-cast images of meshes: per-pixel first hits (``funart.raycast``) and two-sided Lambert
shading with per-face colours. Images are (H, W, 3) uint8 RGB."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

from funart.errors import InputError
from funart.raycast import MeshArrays, Raycaster
from funart.render.camera import check_camera, pixel_rays

RGB = tuple[int, int, int]

BACKGROUND: RGB = (255, 255, 255)


@dataclass(frozen=True)
class RayHits:
    """Per-pixel first hits of a ray cast.

    depth: (H, W) float32 distance along the ray (m; inf where nothing is hit).
    mesh_index: (H, W) int32 index into the mesh list (-1: background).
    face_index: (H, W) int64 face of that mesh (-1: background).
    normal: (H, W, 3) float32 unit face normal (world frame; zero on background).
    ray_dirs: (H, W, 3) float32 unit ray directions (world frame).
    """

    depth: np.ndarray
    mesh_index: np.ndarray
    face_index: np.ndarray
    normal: np.ndarray
    ray_dirs: np.ndarray


def raycast(meshes: Sequence[trimesh.Trimesh], K: np.ndarray, T_world_cam: np.ndarray, width: int, height: int) -> RayHits:
    """Cast one ray per pixel against world-frame ``meshes``; see ``RayHits``."""
    return raycast_arrays([None if m is None else (m.vertices, m.faces) for m in meshes], K, T_world_cam, width, height)


def raycast_arrays(meshes: Sequence[MeshArrays | None], K: np.ndarray, T_world_cam: np.ndarray, width: int, height: int) -> RayHits:
    """``raycast`` on (vertices (V, 3), faces (F, 3)) pairs (world frame); None is skipped."""
    check_camera(K, T_world_cam, width, height)
    rays = pixel_rays(K, T_world_cam, width, height)
    hits = Raycaster(meshes).cast(rays)
    return RayHits(hits.t, hits.mesh.astype(np.int32), hits.face, hits.normal, rays[..., 3:])


def face_colors(mesh: trimesh.Trimesh, color) -> np.ndarray:
    c = np.asarray(color, dtype=np.float32)
    if c.shape == (3,):
        return np.broadcast_to(c, (len(mesh.faces), 3))
    if c.shape == (len(mesh.faces), 3):
        return c
    raise InputError(f"render: a colour must be an rgb triple or one rgb per face ({len(mesh.faces)}, 3), got shape {c.shape}")


def shade(hits: RayHits, face_colors: Sequence[np.ndarray], background: RGB = BACKGROUND) -> np.ndarray:
    """(H, W, 3) uint8: two-sided Lambert shading of ``hits`` with per-mesh per-face colours.

    Light: a head light along the rays (weight 0.55) plus a sky light from +Z (0.25), ambient 0.3.
    """
    h, w = hits.depth.shape
    img = np.empty((h, w, 3), np.float32)
    img[:] = np.asarray(background, np.float32)
    hit = hits.mesh_index >= 0
    if not hit.any():
        return img.astype(np.uint8)
    offsets = np.cumsum([0] + [len(c) for c in face_colors])
    table = np.concatenate([np.asarray(c, np.float32) for c in face_colors]) if face_colors else np.zeros((0, 3), np.float32)
    idx = offsets[hits.mesh_index[hit]] + hits.face_index[hit]
    base = table[idx]
    n = hits.normal[hit]
    head = np.abs(np.einsum("ij,ij->i", n, hits.ray_dirs[hit]))
    sky = np.abs(n[:, 2])
    intensity = 0.3 + 0.55 * head + 0.25 * sky
    img[hit] = np.clip(base * intensity[:, None], 0, 255)
    return img.astype(np.uint8)


def render_meshes(
    meshes: Sequence[trimesh.Trimesh],
    colors: Sequence,
    K: np.ndarray,
    T_world_cam: np.ndarray,
    width: int,
    height: int,
    background: RGB = BACKGROUND,
) -> np.ndarray:
    """(H, W, 3) uint8 image of world-frame ``meshes``.

    colors[i]: an rgb triple (0-255) for mesh i, or an (F_i, 3) array of per-face colours.
    """
    if len(colors) != len(meshes):
        raise InputError(f"render_meshes: {len(meshes)} meshes but {len(colors)} colours")
    hits = raycast(meshes, K, T_world_cam, width, height)
    return shade(hits, [face_colors(m, c) for m, c in zip(meshes, colors)], background)


__all__ = ["BACKGROUND", "RGB", "RayHits", "face_colors", "raycast", "raycast_arrays", "render_meshes", "shade"]
