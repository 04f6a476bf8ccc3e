"""Small rigid-transform helpers over numpy arrays (4x4 homogeneous, metres, radians).

Names follow the frames: ``T_a_b`` maps b coordinates into a coordinates.
"""

from __future__ import annotations

import numpy as np


def make_transform(rotation: np.ndarray | None = None, translation: np.ndarray | None = None) -> np.ndarray:
    """(4, 4) float64 from a (3, 3) rotation and a (3,) translation (identity where omitted)."""
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    if translation is not None:
        T[:3, 3] = translation
    return T


def rotation_about_axis(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """(3, 3) rotation by ``angle_rad`` about the unit ``axis`` (right-hand rule, Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle_rad) * K + (1.0 - np.cos(angle_rad)) * (K @ K)


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) rotation taking unit vector ``a`` onto unit vector ``b`` (shortest arc)."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    if c < -1.0 + 1e-12:  # opposite: rotate pi about any axis orthogonal to a
        ortho = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(ortho) < 1e-6:
            ortho = np.cross(a, [0.0, 1.0, 0.0])
        return rotation_about_axis(ortho, np.pi)
    K = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + K + K @ K / (1.0 + c)


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply (4, 4) ``T`` to (N, 3) points."""
    points = np.asarray(points, dtype=np.float64)
    return points @ T[:3, :3].T + T[:3, 3]


def is_rigid(T: np.ndarray, tol: float = 1e-4) -> bool:
    """True when ``T`` is a finite (4, 4) proper rigid transform (R^T R = I, det R = +1)."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    R = T[:3, :3]
    return (
        np.allclose(R.T @ R, np.eye(3), atol=tol)
        and abs(np.linalg.det(R) - 1.0) < tol
        and np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=tol)
    )


def point_line_distance(points: np.ndarray, origin: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Distance of (N, 3) points (or one (3,) point) to the line through ``origin`` along ``axis``."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    d = np.asarray(points, float) - np.asarray(origin, float)
    return np.linalg.norm(d - np.outer(d @ axis, axis).reshape(d.shape), axis=-1)


class Canonicalization:
    """The seed's canonical object frame: tau(x) = s (x - t), t = bbox centre, s = 1 / largest side.

    Maps an object (world or object frame, m) into the cube [-0.5, 0.5]^3 the backbone expects;
    every prediction is mapped back with ``inverse`` before it leaves the model. ``margin`` < 1
    shrinks the scale slightly (TRELLIS.2 uses 0.99999) so the largest side stays strictly inside.
    """

    __slots__ = ("centre", "scale")

    def __init__(self, centre: np.ndarray, scale: float):
        centre = np.asarray(centre, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(centre)) or not np.isfinite(scale) or scale <= 0:
            raise ValueError(f"Canonicalization: need a finite centre and a positive scale, got {centre}, {scale}")
        self.centre = centre
        self.scale = float(scale)

    @classmethod
    def from_points(cls, points: np.ndarray, margin: float = 1.0) -> "Canonicalization":
        """Fit to (N, 3) points: t = centre of their axis-aligned bbox, s = margin / largest side."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if len(points) == 0:
            raise ValueError("Canonicalization.from_points: no points")
        lo, hi = points.min(0), points.max(0)
        side = float((hi - lo).max())
        if side <= 0:
            raise ValueError("Canonicalization.from_points: the points have zero extent")
        return cls((lo + hi) / 2, margin / side)

    def in_frame(self, T_world_frame: np.ndarray) -> "Canonicalization":
        """The same tau taking points of another frame: tau'(x) = tau(T_world_frame @ x).

        Only translations keep the (centre, scale) form; the world-aligned object frames of
        reconstructed instances are translations (a rotated frame raises ValueError)."""
        T = np.asarray(T_world_frame, dtype=np.float64)
        if T.shape != (4, 4) or not np.allclose(T[:3, :3], np.eye(3), atol=1e-9):
            raise ValueError(f"Canonicalization.in_frame: expected a (4, 4) translation-only transform, got {T.tolist()}")
        return Canonicalization(self.centre - T[:3, 3], self.scale)

    def forward(self, points: np.ndarray) -> np.ndarray:
        """tau: (N, 3) metric points -> canonical [-0.5, 0.5]^3."""
        return (np.asarray(points, dtype=np.float64) - self.centre) * self.scale

    def inverse(self, points: np.ndarray) -> np.ndarray:
        """tau^-1: canonical points -> metric points."""
        return np.asarray(points, dtype=np.float64) / self.scale + self.centre

    def inverse_length(self, length: np.ndarray | float) -> np.ndarray | float:
        """Canonical lengths (e.g. prismatic ranges) -> metres. Directions need no mapping."""
        return np.asarray(length) / self.scale

    def to_dict(self) -> dict:
        return {"centre": self.centre.tolist(), "scale": self.scale}

    @classmethod
    def from_dict(cls, d: dict) -> "Canonicalization":
        return cls(np.asarray(d["centre"], dtype=np.float64), float(d["scale"]))

    def __repr__(self) -> str:
        return f"Canonicalization(centre={self.centre.tolist()}, scale={self.scale:.6g})"
