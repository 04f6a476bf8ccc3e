"""Direct TSDF -> O-Voxel (FunArt seed, "From Fused TSDF Reconstructions to O-Voxel").

No intermediate mesh: the fused TSDF is sampled at the corners of the O-Voxel cells near the
instance, and every grid edge whose two ends are observed and of opposite sign gives a crossing
at lambda = d0 / (d0 - d1). A cell is active when at least one of its 12 edges is crossed; its
dual vertex is the (clamped) centroid of those crossings; flag a is set when its max-corner
a-edge is crossed. Edges touching unobserved space never cross, so unobserved space creates no
geometry.

Candidate region: the cells (at resolution R in the canonical cube) that hold an instance
surface point, dilated by ``neighbourhood_cells`` (Chebyshev, default 2). Crossed edges are the
edges of candidate cells; each crossed edge activates the 4 cells around it (as TRELLIS.2's
mesh converter does), so every set flag has its 4 quad cells active and the dual-contouring mesh
has no holes except where the surface leaves the candidate region or observed space.

Corner samples are shared: the TSDF is evaluated once per unique corner (world frame, through
tau^-1), and every quantity is computed with whole-array numpy operations.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from funart.errors import ConfigError, InputError
from funart.geometry import Canonicalization
from funart.ovoxel.format import TRELLIS_MARGIN, OVoxel
from funart.ovoxel.grid import (
    AXES,
    CORNER_OFFSETS,
    decode,
    dilate_cells,
    encode,
    in_range,
    key_offsets,
    lookup,
    other_axes,
    unique_keys,
)

log = logging.getLogger(__name__)


@runtime_checkable
class TSDFSampler(Protocol):
    """Anything that samples a fused TSDF (funart.mapping's InstanceTSDF, analytic test fields).

    sample(points_world (N, 3) float, world frame, m) -> (tsdf (N,) float32 signed distance in m,
    negative inside; observed (N,) bool, False unless all 8 TSDF voxels around the point have
    weight > 0). Values at unobserved points are ignored.
    """

    def sample(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class TSDFToOVoxelConfig:
    """Settings of the direct route.

    resolution: O-Voxel grid R over the canonical cube (512 in the paper; 64/128/256 for CPU).
    neighbourhood_cells: Chebyshev dilation (cells) of the point-occupied cells -> candidate cells.
    sample_chunk: TSDF points per ``sample`` call (bounds peak memory of the sampler).
    """

    resolution: int = 512
    neighbourhood_cells: int = 2
    sample_chunk: int = 1_000_000

    def __post_init__(self) -> None:
        if not isinstance(self.resolution, int) or self.resolution < 2:
            raise ConfigError(f"TSDFToOVoxelConfig.resolution: expected an integer >= 2, got {self.resolution!r}")
        if not isinstance(self.neighbourhood_cells, int) or self.neighbourhood_cells < 0:
            raise ConfigError(f"TSDFToOVoxelConfig.neighbourhood_cells: expected an integer >= 0, got {self.neighbourhood_cells!r}")
        if not isinstance(self.sample_chunk, int) or self.sample_chunk < 1:
            raise ConfigError(f"TSDFToOVoxelConfig.sample_chunk: expected a positive integer, got {self.sample_chunk!r}")


@dataclass(frozen=True)
class TSDFCrossings:
    """Diagnostics of one conversion (all counts), returned by :func:`tsdf_to_ovoxel_with_stats`."""

    candidate_cells: int
    corners_sampled: int
    corners_observed: int
    edges_tested: int
    edges_crossed: int
    active_cells: int
    seconds: float


def _sample_chunked(tsdf: TSDFSampler, points: np.ndarray, chunk: int) -> tuple[np.ndarray, np.ndarray]:
    d = np.empty(len(points), dtype=np.float64)
    obs = np.empty(len(points), dtype=bool)
    for s in range(0, len(points), chunk):
        out = tsdf.sample(points[s : s + chunk])
        if not (isinstance(out, tuple) and len(out) == 2):
            raise InputError(f"TSDF sampler {type(tsdf).__name__}.sample must return (tsdf, observed), got {type(out).__name__}")
        di, oi = (np.asarray(x) for x in out)
        n = min(chunk, len(points) - s)
        if di.shape != (n,) or oi.shape != (n,):
            raise InputError(f"TSDF sampler {type(tsdf).__name__}.sample: expected two ({n},) arrays, got {di.shape}, {oi.shape}")
        d[s : s + n] = di
        obs[s : s + n] = oi.astype(bool)
    obs &= np.isfinite(d)
    return d, obs


def tsdf_to_ovoxel(
    tsdf: TSDFSampler,
    surface_points_world: np.ndarray,
    canonical: Canonicalization | None = None,
    config: TSDFToOVoxelConfig = TSDFToOVoxelConfig(),
) -> OVoxel:
    """Convert a fused TSDF around one instance into an O-Voxel (see the module docstring).

    tsdf: any :class:`TSDFSampler` (world frame, m).
    surface_points_world: (M, 3) the instance's surface points, world frame, m (they choose the
        candidate cells; points outside the canonical cube are ignored).
    canonical: world -> canonical cube; default fitted to the points with TRELLIS.2's 0.99999 margin.
    Returns an :class:`OVoxel` whose ``canonical`` maps WORLD coordinates, with ``outward_positive``
    from the TSDF sign (outside = positive distance).
    """
    return tsdf_to_ovoxel_with_stats(tsdf, surface_points_world, canonical, config)[0]


def tsdf_to_ovoxel_with_stats(
    tsdf: TSDFSampler,
    surface_points_world: np.ndarray,
    canonical: Canonicalization | None = None,
    config: TSDFToOVoxelConfig = TSDFToOVoxelConfig(),
) -> tuple[OVoxel, TSDFCrossings]:
    """:func:`tsdf_to_ovoxel` plus counts and timing of each stage."""
    t0 = time.perf_counter()
    if not hasattr(tsdf, "sample"):
        raise InputError(f"tsdf_to_ovoxel: {type(tsdf).__name__} has no sample(points_world) method")
    pts = np.asarray(surface_points_world, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0:
        raise InputError("tsdf_to_ovoxel: surface_points_world is empty")
    if not np.all(np.isfinite(pts)):
        raise InputError("tsdf_to_ovoxel: surface_points_world has non-finite values")
    if canonical is None:
        canonical = Canonicalization.from_points(pts, margin=TRELLIS_MARGIN)
    R = config.resolution
    Rc = R + 1  # corner grid side

    # 1. Candidate cells: point-occupied cells, dilated.
    g = np.floor((canonical.forward(pts) + 0.5) * R).astype(np.int64)
    inside = in_range(g, R)
    if not inside.all():
        log.debug("tsdf_to_ovoxel: %d of %d surface points lie outside the canonical cube", int((~inside).sum()), len(g))
    cells = dilate_cells(unique_keys(encode(g[inside], R)), R, config.neighbourhood_cells)
    # Corner-grid keys of each cell's min corner; offsets become key deltas (no overflow: a
    # cell's corners lie in [0, R]).
    cell_ck = encode(decode(cells, R), Rc)

    # 2. Unique corners of the candidate cells, TSDF sampled once each (world frame).
    corner_keys = unique_keys(cell_ck[:, None] + key_offsets(CORNER_OFFSETS, Rc)[None])
    corner_world = canonical.inverse(decode(corner_keys, Rc) / R - 0.5)
    d, obs = _sample_chunked(tsdf, corner_world, config.sample_chunk)
    del corner_world

    # 3. Crossings on the unique edges of the candidate cells, per axis.
    hit_cells: list[np.ndarray] = []  # cell keys receiving a crossing point
    hit_points: list[np.ndarray] = []  # the crossing point (grid units), one row per hit_cells entry
    flag_cells: list[np.ndarray] = []
    flag_axis: list[np.ndarray] = []
    flag_out: list[np.ndarray] = []
    edges_tested = edges_crossed = 0
    for a in range(3):
        b, c = other_axes(a)
        # An a-edge of cell x has its lower corner at x + {0, e_b, e_c, e_b + e_c}.
        lower_offsets = np.array([0 * AXES[b], AXES[b], AXES[c], AXES[b] + AXES[c]])
        lower = unique_keys(cell_ck[:, None] + key_offsets(lower_offsets, Rc)[None])
        i0 = lookup(corner_keys, lower)
        i1 = lookup(corner_keys, lower + key_offsets(AXES[a], Rc)[0])
        edges_tested += len(lower)
        d0, d1 = d[i0], d[i1]
        crossed = obs[i0] & obs[i1] & ((d0 < 0) != (d1 < 0))
        edges_crossed += int(crossed.sum())
        if not crossed.any():
            continue
        g_lo = decode(lower[crossed], Rc)
        d0c, d1c = d0[crossed], d1[crossed]
        lam = np.clip(d0c / (d0c - d1c), 0.0, 1.0)
        point = g_lo.astype(np.float64)
        point[:, a] += lam
        # The 4 cells sharing the edge: g - {0, e_b, e_c, e_b + e_c}; index 3 is the flagged cell.
        for k, off in enumerate(lower_offsets):
            cell = g_lo - off
            ok = in_range(cell, R)
            keys = encode(cell[ok], R)
            hit_cells.append(keys)
            hit_points.append(point[ok])
            if k == 3:
                flag_cells.append(keys)
                flag_axis.append(np.full(len(keys), a, dtype=np.int64))
                flag_out.append((d0c < 0)[ok])  # inside at the lower end -> outward faces +a

    if not hit_cells:
        ov = OVoxel(np.zeros((0, 3), np.int32), np.zeros((0, 3), np.float32), np.zeros((0, 3), bool), R, canonical,
                    np.zeros((0, 3), bool))
        stats = TSDFCrossings(len(cells), len(corner_keys), int(obs.sum()), edges_tested, 0, 0, time.perf_counter() - t0)
        return ov, stats

    # 4. Active cells, centroids, flags.
    keys_all = np.concatenate(hit_cells)
    pts_all = np.concatenate(hit_points)
    active, inverse = np.unique(keys_all, return_inverse=True)
    count = np.bincount(inverse, minlength=len(active)).astype(np.float64)
    centroid = np.stack([np.bincount(inverse, weights=pts_all[:, k], minlength=len(active)) for k in range(3)], axis=1)
    centroid /= count[:, None]
    coords = decode(active, R)
    vertices = np.clip(centroid - coords, 0.0, 1.0).astype(np.float32)
    flags = np.zeros((len(active), 3), dtype=bool)
    outward = np.zeros((len(active), 3), dtype=bool)
    fk = np.concatenate(flag_cells)
    fa = np.concatenate(flag_axis)
    rows = lookup(active, fk)
    flags[rows, fa] = True
    outward[rows, fa] = np.concatenate(flag_out)

    ov = OVoxel(coords.astype(np.int32), vertices, flags, R, canonical, outward)
    stats = TSDFCrossings(
        candidate_cells=len(cells),
        corners_sampled=len(corner_keys),
        corners_observed=int(obs.sum()),
        edges_tested=edges_tested,
        edges_crossed=edges_crossed,
        active_cells=len(active),
        seconds=time.perf_counter() - t0,
    )
    log.debug("tsdf_to_ovoxel: %s", stats)
    return ov, stats
