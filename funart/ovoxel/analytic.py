"""Analytic signed-distance fields and a dense trilinear TSDF: test and benchmark inputs.

Each class implements the :class:`funart.ovoxel.from_tsdf.TSDFSampler` contract
(``sample(points_world) -> (tsdf float32 m, observed bool)``, negative inside) and gives the
exact distance to its true surface (``distance``) so errors can be measured against ground truth.
``observed`` is an optional mask function over world points (True = observed space);
``truncation_m`` clips the returned distance to +-truncation like a fused TSDF.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from funart.errors import InputError

ObservedFn = Callable[[np.ndarray], np.ndarray]


class _AnalyticSDF:
    truncation_m: float | None
    observed: ObservedFn | None

    def sdf(self, points: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(N,) float64 exact unsigned distance of world points to the surface, m."""
        return np.abs(self.sdf(np.asarray(points, dtype=np.float64)))

    def sample(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        d = self.sdf(p)
        if self.truncation_m is not None:
            d = np.clip(d, -self.truncation_m, self.truncation_m)
        obs = np.ones(len(p), dtype=bool) if self.observed is None else np.asarray(self.observed(p), dtype=bool)
        return d.astype(np.float32), obs


@dataclass(frozen=True)
class SphereSDF(_AnalyticSDF):
    """Sphere of ``radius_m`` about ``centre`` (world, m)."""

    centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius_m: float = 0.25
    truncation_m: float | None = None
    observed: ObservedFn | None = None

    def sdf(self, points: np.ndarray) -> np.ndarray:
        return np.linalg.norm(points - np.asarray(self.centre), axis=-1) - self.radius_m

    def surface_points(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) uniform random points on the sphere."""
        v = rng.normal(size=(n, 3))
        return np.asarray(self.centre) + self.radius_m * v / np.linalg.norm(v, axis=1, keepdims=True)


@dataclass(frozen=True)
class BoxSDF(_AnalyticSDF):
    """Box of ``half_extents_m`` about ``centre`` (exact Euclidean SDF), optionally rotated.

    rotation: (3, 3) nested tuple R_world_box (box axes in the world), None = axis-aligned.
    """

    centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    half_extents_m: tuple[float, float, float] = (0.2, 0.15, 0.1)
    rotation: tuple[tuple[float, float, float], ...] | None = None
    truncation_m: float | None = None
    observed: ObservedFn | None = None

    def _to_local(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64) - np.asarray(self.centre)
        return p if self.rotation is None else p @ np.asarray(self.rotation)

    def sdf(self, points: np.ndarray) -> np.ndarray:
        q = np.abs(self._to_local(points)) - np.asarray(self.half_extents_m)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        inside = np.minimum(q.max(axis=-1), 0.0)
        return outside + inside

    def surface_points(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) random points on the box faces (area-weighted), world frame."""
        h = np.asarray(self.half_extents_m, dtype=np.float64)
        areas = np.array([h[1] * h[2], h[0] * h[2], h[0] * h[1]] * 2)
        face = rng.choice(6, size=n, p=areas / areas.sum())
        p = rng.uniform(-1.0, 1.0, size=(n, 3)) * h
        axis = face % 3
        p[np.arange(n), axis] = np.where(face < 3, 1.0, -1.0) * h[axis]
        if self.rotation is not None:
            p = p @ np.asarray(self.rotation).T
        return p + np.asarray(self.centre)

    def corners(self) -> np.ndarray:
        """(8, 3) world corners."""
        h = np.asarray(self.half_extents_m, dtype=np.float64)
        c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
        if self.rotation is not None:
            c = c @ np.asarray(self.rotation).T
        return c + np.asarray(self.centre)


@dataclass(frozen=True)
class PlaneSDF(_AnalyticSDF):
    """Half-space below the plane through ``point`` with unit ``normal`` (inside = -normal side)."""

    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    truncation_m: float | None = None
    observed: ObservedFn | None = None

    def sdf(self, points: np.ndarray) -> np.ndarray:
        n = np.asarray(self.normal, dtype=np.float64)
        n = n / np.linalg.norm(n)
        return (points - np.asarray(self.point)) @ n


class GridTSDF:
    """A dense TSDF grid sampled trilinearly, with per-voxel weights: a fused-TSDF stand-in.

    Voxel (i, j, k) has its centre at ``origin + ((i, j, k) + 0.5) * voxel_size_m`` (world, m). ``sample`` interpolates the 8 voxel
    centres around a point; observed is False unless all 8 have weight > 0 (and lie in the grid).
    values: (X, Y, Z) float32 signed distances (m), weights: (X, Y, Z) float32 >= 0.
    """

    def __init__(self, origin: np.ndarray, voxel_size_m: float, values: np.ndarray, weights: np.ndarray):
        values = np.asarray(values, dtype=np.float32)
        weights = np.asarray(weights, dtype=np.float32)
        if values.ndim != 3 or weights.shape != values.shape:
            raise InputError(f"GridTSDF: values and weights must be equal (X, Y, Z) arrays, got {values.shape}, {weights.shape}")
        if voxel_size_m <= 0:
            raise InputError(f"GridTSDF: voxel_size_m must be positive, got {voxel_size_m}")
        self.origin = np.asarray(origin, dtype=np.float64).reshape(3)
        self.voxel_size_m = float(voxel_size_m)
        self.values = values
        self.weights = weights

    @classmethod
    def from_sdf(
        cls,
        sdf: _AnalyticSDF,
        bounds_min: np.ndarray,
        bounds_max: np.ndarray,
        voxel_size_m: float,
        truncation_m: float,
        observed: ObservedFn | None = None,
    ) -> "GridTSDF":
        """Voxelise an analytic SDF over a box (world, m), truncated; weight 1 where observed."""
        lo = np.asarray(bounds_min, dtype=np.float64)
        hi = np.asarray(bounds_max, dtype=np.float64)
        shape = np.maximum(np.ceil((hi - lo) / voxel_size_m).astype(int), 2)
        axes = [lo[i] + (np.arange(shape[i]) + 0.5) * voxel_size_m for i in range(3)]
        X, Y, Z = np.meshgrid(*axes, indexing="ij")
        centres = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)
        values = np.clip(sdf.sdf(centres), -truncation_m, truncation_m).reshape(shape)
        weights = np.ones(centres.shape[0], dtype=np.float32)
        if observed is not None:
            weights = np.asarray(observed(centres), dtype=np.float32)
        return cls(lo, voxel_size_m, values, weights.reshape(shape))

    def voxel_centres_axes(self) -> list[np.ndarray]:
        """The world coordinates of the voxel centres along each axis."""
        return [self.origin[i] + (np.arange(self.values.shape[i]) + 0.5) * self.voxel_size_m for i in range(3)]

    def sample(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        u = (p - self.origin) / self.voxel_size_m - 0.5  # continuous index of voxel centres
        i0 = np.floor(u).astype(np.int64)
        f = u - i0
        shape = np.array(self.values.shape)
        ok = np.all((i0 >= 0) & (i0 + 1 < shape), axis=1)
        i0 = np.clip(i0, 0, shape - 2)
        sy, sz = shape[1] * shape[2], shape[2]
        base = i0[:, 0] * sy + i0[:, 1] * sz + i0[:, 2]
        values = self.values.reshape(-1)
        observed = self.weights.reshape(-1) > 0
        d = np.zeros(len(p), dtype=np.float64)
        obs = ok
        for dx in (0, 1):
            wx = f[:, 0] if dx else 1.0 - f[:, 0]
            for dy in (0, 1):
                wxy = wx * (f[:, 1] if dy else 1.0 - f[:, 1])
                for dz in (0, 1):
                    w = wxy * (f[:, 2] if dz else 1.0 - f[:, 2])
                    flat = base + (dx * sy + dy * sz + dz)
                    d += w * values[flat]
                    obs &= observed[flat]
        return d.astype(np.float32), obs
