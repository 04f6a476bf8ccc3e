"""Surfaces out of an instance TSDF: zero crossings on grid edges, their cleaned instance labels,
and normals from the TSDF gradient.

A zero crossing is kept on a grid edge whose two voxels are observed, not clamped
(|tsdf| < truncation) and differ by at most ``max_jump_voxels`` voxel sizes (larger jumps are
occlusion boundaries, not surfaces); it carries the fused label of the edge's voxel nearer the
surface. An instance's crossings are then split into connected components of their grid cells
(``funart.mapping.components``) and the splinters dropped (``SurfaceConfig``).

Everything here reads the TSDF through its public accessors (``observed_voxels``, ``tsdf_at``,
``weight_at``, ``lookup``, ``voxel_coords``, ``labels_at``, ``sample``); ``InstanceTSDF`` caches
``crossings()`` and ``crossing_instance_labels()`` until the map changes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from funart.errors import ConfigError
from funart.mapping.components import keep_major_components

if TYPE_CHECKING:
    from funart.mapping.tsdf import InstanceTSDF


@dataclass(frozen=True)
class SurfaceConfig:
    """How surfaces and object point sets come out of the TSDF.

    A zero crossing is kept on a grid edge whose two voxels are observed, not clamped
    (|tsdf| < truncation) and differ by at most ``max_jump_voxels`` voxel sizes (larger jumps are
    occlusion boundaries, not surfaces). An instance's surface points are split into connected
    components (26-neighbourhood of their grid cells); components with fewer than
    ``min_component_fraction`` of the instance's points are removed (stray mislabelled splinters),
    and instances with fewer than ``min_instance_points`` points left are dropped.
    """

    max_jump_voxels: float = 4.0
    min_component_fraction: float = 0.05
    min_instance_points: int = 20

    def __post_init__(self) -> None:
        if not self.max_jump_voxels > 0:
            raise ConfigError(f"SurfaceConfig.max_jump_voxels: expected > 0, got {self.max_jump_voxels!r}")
        if not 0 <= self.min_component_fraction < 1:
            raise ConfigError(f"SurfaceConfig.min_component_fraction: expected [0, 1), got {self.min_component_fraction!r}")
        if self.min_instance_points < 1:
            raise ConfigError(f"SurfaceConfig.min_instance_points: expected >= 1, got {self.min_instance_points!r}")


@dataclass(frozen=True, eq=False)
class SurfaceCrossings:
    """Zero crossings of the TSDF on grid edges (all labels).

    points: (P, 3) float64 world, m. labels: (P,) int64 fused instance label (0 = background).
    cells: (P, 3) int64 voxel coordinates of the edge's lower end. voxels: (P,) int64 flat
    storage index of the end nearer the surface (the voxel whose label the crossing carries).
    """

    points: np.ndarray
    labels: np.ndarray
    cells: np.ndarray
    voxels: np.ndarray


def edge_crossings(tsdf: InstanceTSDF) -> SurfaceCrossings:
    """All zero crossings of ``tsdf`` on grid edges (see the module docstring)."""
    trunc = np.float32(tsdf.truncation_m)
    max_jump = tsdf.surface_config.max_jump_voxels * tsdf.voxel_size_m
    observed = tsdf.observed_voxels()
    cand = observed[np.abs(tsdf.tsdf_at(observed)) < trunc]
    coords = tsdf.voxel_coords(cand)
    d0 = tsdf.tsdf_at(cand).astype(np.float64)
    pts, cells, vox = [], [], []
    for axis in range(3):
        e = np.zeros(3, dtype=np.int64)
        e[axis] = 1
        nb = tsdf.lookup(coords + e)
        ok = nb >= 0
        safe = np.where(ok, nb, 0)
        d1 = tsdf.tsdf_at(safe).astype(np.float64)
        ok &= (tsdf.weight_at(safe) > 0) & (np.abs(d1) < trunc)
        ok &= (d0 >= 0) != (d1 >= 0)
        ok &= np.abs(d0 - d1) <= max_jump
        i = np.flatnonzero(ok)
        lam = d0[i] / (d0[i] - d1[i])
        p = coords[i].astype(np.float64)
        p[:, axis] += lam
        pts.append(p * tsdf.voxel_size_m)
        cells.append(coords[i])
        vox.append(np.where(np.abs(d0[i]) <= np.abs(d1[i]), cand[i], nb[i]))
    points = np.concatenate(pts) if pts else np.zeros((0, 3))
    voxels = np.concatenate(vox).astype(np.int64) if vox else np.zeros(0, np.int64)
    return SurfaceCrossings(
        points=points,
        labels=tsdf.labels_at(voxels),
        cells=np.concatenate(cells) if cells else np.zeros((0, 3), np.int64),
        voxels=voxels,
    )


def clean_instance_labels(crossings: SurfaceCrossings, config: SurfaceConfig) -> np.ndarray:
    """(P,) int64 instance label of every crossing after cleaning (0 = background or removed):
    per label, components below ``min_component_fraction`` go, then instances below
    ``min_instance_points``."""
    clean = np.zeros(len(crossings.labels), dtype=np.int64)
    for lab in np.unique(crossings.labels):
        if lab <= 0:
            continue
        sel = np.flatnonzero(crossings.labels == lab)
        kept = sel[keep_major_components(crossings.cells[sel], config.min_component_fraction)]
        if len(kept) >= config.min_instance_points:
            clean[kept] = lab
    return clean


def surface_normals(tsdf: InstanceTSDF, points_world: np.ndarray) -> np.ndarray:
    """(N, 3) unit normals (pointing to free space) from the TSDF gradient (central differences of
    ``tsdf.sample`` half a voxel apart); NaN where unobserved."""
    p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    h = 0.5 * tsdf.voxel_size_m
    grad = np.zeros_like(p)
    ok = np.ones(len(p), dtype=bool)
    for a in range(3):
        e = np.zeros(3)
        e[a] = h
        dp, op = tsdf.sample(p + e)
        dm, om = tsdf.sample(p - e)
        grad[:, a] = (dp.astype(np.float64) - dm) / (2 * h)
        ok &= op & om
    norm = np.linalg.norm(grad, axis=1)
    ok &= norm > 1e-6
    out = np.full_like(p, np.nan)
    out[ok] = grad[ok] / norm[ok, None]
    return out


__all__ = ["SurfaceConfig", "SurfaceCrossings", "clean_instance_labels", "edge_crossings", "surface_normals"]
