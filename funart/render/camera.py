"""Cameras of the preview renderer: poses, intrinsics, framing, projection, pixel rays.

OpenCV convention: ``T_world_cam`` (4, 4) maps camera coordinates into the world; camera x
points right, y down, z forward (the viewing direction). ``K`` (3, 3) is a pinhole intrinsic
matrix in pixels; pixel (u, v) = (column, row), pixel centres at +0.5.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from funart.errors import InputError

# Viewing directions (from the target towards the camera, object frame: front faces -Y).
VIEW_DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "front": (0.0, -1.0, 0.3),
    "front_left": (-0.6, -1.0, 0.55),
    "front_right": (0.6, -1.0, 0.55),
    "left": (-1.0, 0.0, 0.35),
    "right": (1.0, 0.0, 0.35),
    "back": (0.0, 1.0, 0.35),
    "top": (0.0, -0.35, 1.0),
}


def look_at(eye: Sequence[float], target: Sequence[float], up: Sequence[float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) T_world_cam of a camera at ``eye`` looking at ``target`` (OpenCV: x right, y down, z forward).

    ``up`` is the world direction that appears up in the image; when it is parallel to the
    viewing direction, world +Y (or +X) is used instead.
    """
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    if not np.linalg.norm(z) > 1e-12:
        raise ValueError(f"look_at: eye {eye.tolist()} and target coincide")
    z /= np.linalg.norm(z)
    up_v = np.asarray(up, dtype=np.float64)
    x = np.cross(z, up_v)
    if np.linalg.norm(x) < 1e-9:
        for alt in ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0)):
            x = np.cross(z, alt)
            if np.linalg.norm(x) > 1e-9:
                break
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def intrinsics(width: int, height: int, fov_x_deg: float = 50.0) -> np.ndarray:
    """(3, 3) pinhole K with square pixels, horizontal field of view ``fov_x_deg``, centred."""
    f = (width / 2.0) / math.tan(math.radians(fov_x_deg) / 2.0)
    return np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])


def fit_camera(
    bounds: np.ndarray, direction: Sequence[float], K: np.ndarray, width: int, height: int, margin: float = 1.08
) -> np.ndarray:
    """T_world_cam looking at the centre of ``bounds`` (2, 3) from ``direction``, fitting its bounding sphere."""
    bounds = np.asarray(bounds, dtype=np.float64)
    centre = bounds.mean(0)
    radius = max(float(np.linalg.norm(bounds[1] - bounds[0])) / 2.0, 1e-3)
    half_fov = min(math.atan((width / 2.0) / K[0, 0]), math.atan((height / 2.0) / K[1, 1]))
    dist = margin * radius / math.sin(half_fov)
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    return look_at(centre + dist * d, centre)


def project(points_world: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) pixel coordinates and (N,) depths (camera z, m) of (N, 3) world points."""
    T_cam_world = np.linalg.inv(T_world_cam)
    p = np.asarray(points_world, dtype=np.float64) @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (p[:, :2] / z[:, None]) * np.array([K[0, 0], K[1, 1]]) + np.array([K[0, 2], K[1, 2]])
    return uv, z


def pixel_rays(K: np.ndarray, T_world_cam: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W, 6) float32 rays [origin, unit direction] through pixel centres."""
    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    d_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    d = d_cam @ T_world_cam[:3, :3].T
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    o = np.broadcast_to(T_world_cam[:3, 3], d.shape)
    return np.concatenate([o, d], axis=-1).astype(np.float32)


def check_camera(K: np.ndarray, T_world_cam: np.ndarray, width: int, height: int) -> None:
    K = np.asarray(K)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"render: K must be a finite (3, 3) intrinsic matrix with positive focal lengths, got {K.tolist()}")
    T = np.asarray(T_world_cam)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"render: T_world_cam must be a finite (4, 4) transform, got shape {T.shape}")
    if not (isinstance(width, (int, np.integer)) and isinstance(height, (int, np.integer)) and width > 0 and height > 0):
        raise InputError(f"render: width and height must be positive integers, got {width!r} x {height!r}")


__all__ = ["VIEW_DIRECTIONS", "check_camera", "fit_camera", "intrinsics", "look_at", "pixel_rays", "project"]
