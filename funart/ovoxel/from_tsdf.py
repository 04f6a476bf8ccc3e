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

Sparse instance points: a two-cell neighbourhood only covers the surface when the points are at
most ~5 cells apart (1 cm points at R = 256 for a 0.5 m object; not at R = 512). With
``grow_m > 0`` the candidate region then follows the surface: cells activated just outside it
(by crossed edges on its border) are added, with their corners sampled once, as long as their
centre is within ``grow_m`` of an instance point, until no new cell appears (or
``max_grow_steps``). ``grow_m = 0`` (default) is the seed's rule exactly.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.spatial import cKDTree

from funart.config_checks import require_finite_non_negative, require_integers
from funart.errors import InputError
from funart.geometry import Canonicalization, canonical_to_grid, cell_centres, grid_to_canonical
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
    grow_m: surface-following growth radius around the instance points (m); 0 = off.
    max_grow_steps: bound on growth rounds (each adds at most a one-cell ring along the surface).
    """

    resolution: int = 512
    neighbourhood_cells: int = 2
    sample_chunk: int = 1_000_000
    grow_m: float = 0.0
    max_grow_steps: int = 64

    def __post_init__(self) -> None:
        require_integers(self, 2, "resolution")
        require_integers(self, 0, "neighbourhood_cells")
        require_integers(self, 1, "sample_chunk")
        require_finite_non_negative(self, "grow_m")
        require_integers(self, 0, "max_grow_steps")


@dataclass(frozen=True)
class TSDFCrossings:
    """Diagnostics of one conversion (all counts), returned by :func:`tsdf_to_ovoxel_with_stats`."""

    candidate_cells: int
    corners_sampled: int
    corners_observed: int
    edges_tested: int
    edges_crossed: int
    active_cells: int
    grow_steps: int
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

    # 1. Candidate cells: point-occupied cells, dilated.
    g = np.floor(canonical_to_grid(canonical.forward(pts), R)).astype(np.int64)
    inside = in_range(g, R)
    if not inside.all():
        log.debug("tsdf_to_ovoxel: %d of %d surface points lie outside the canonical cube", int((~inside).sum()), len(g))
    cells = dilate_cells(unique_keys(encode(g[inside], R)), R, config.neighbourhood_cells)

    # 2. Unique corners of the candidate cells, TSDF sampled once each (world frame).
    corners = _Corners(tsdf, canonical, R, config.sample_chunk)
    corners.add(cells)

    # Optional surface-following growth of the candidate region.
    steps = 0
    if config.grow_m > 0 and len(cells):
        tree = cKDTree(pts)
        frontier = cells
        while steps < config.max_grow_steps:
            new = _outside_cells(_crossed_edges(frontier, corners, R), cells, R)
            if len(new):
                centre_world = canonical.inverse(cell_centres(decode(new, R), R))
                dist, _ = tree.query(centre_world, distance_upper_bound=config.grow_m)
                new = new[np.isfinite(dist)]
            if len(new) == 0:
                break
            corners.add(new)
            cells = unique_keys(np.concatenate([cells, new]))
            frontier = new
            steps += 1

    # 3. Crossings on the unique edges of the candidate cells.
    cr = _crossed_edges(cells, corners, R)
    if len(cr.lower) == 0:
        ov = OVoxel(np.zeros((0, 3), np.int32), np.zeros((0, 3), np.float32), np.zeros((0, 3), bool), R, canonical,
                    np.zeros((0, 3), bool))
        stats = TSDFCrossings(len(cells), len(corners.keys), int(corners.obs.sum()), cr.tested, 0, 0, steps,
                              time.perf_counter() - t0)
        return ov, stats

    # 4. Each crossed edge feeds the 4 cells sharing it: g - {0, e_b, e_c, e_b + e_c}; the last
    # one (max corner in b and c on the edge) gets flag a.
    point = cr.lower.astype(np.float64)
    point[np.arange(len(point)), cr.axis] += cr.lam
    hit_keys, hit_rows = [], []
    flag_keys = flag_rows = None
    for k in range(4):
        cell = cr.lower - _INCIDENT[cr.axis, k]
        ok = in_range(cell, R)
        keys = encode(cell[ok], R)
        rows = np.nonzero(ok)[0]
        hit_keys.append(keys)
        hit_rows.append(rows)
        if k == 3:
            flag_keys, flag_rows = keys, rows
    keys_all = np.concatenate(hit_keys)
    rows_all = np.concatenate(hit_rows)
    active, inverse = np.unique(keys_all, return_inverse=True)
    count = np.bincount(inverse, minlength=len(active)).astype(np.float64)
    centroid = np.stack([np.bincount(inverse, weights=point[rows_all, k], minlength=len(active)) for k in range(3)], axis=1)
    centroid /= count[:, None]
    coords = decode(active, R)
    vertices = np.clip(centroid - coords, 0.0, 1.0).astype(np.float32)
    flags = np.zeros((len(active), 3), dtype=bool)
    outward = np.zeros((len(active), 3), dtype=bool)
    rows = lookup(active, flag_keys)
    flags[rows, cr.axis[flag_rows]] = True
    outward[rows, cr.axis[flag_rows]] = cr.inside_low[flag_rows]  # inside at the lower end -> outside faces +a

    ov = OVoxel(coords.astype(np.int32), vertices, flags, R, canonical, outward)
    stats = TSDFCrossings(
        candidate_cells=len(cells),
        corners_sampled=len(corners.keys),
        corners_observed=int(corners.obs.sum()),
        edges_tested=cr.tested,
        edges_crossed=len(cr.lower),
        active_cells=len(active),
        grow_steps=steps,
        seconds=time.perf_counter() - t0,
    )
    log.debug("tsdf_to_ovoxel: %s", stats)
    return ov, stats


# For an a-edge with lower corner g, the cells sharing it are g - _INCIDENT[a, k], k = 0..3
# (k = 3: the cell whose max corner in the two other axes touches the edge).
_INCIDENT = np.stack(
    [np.array([0 * AXES[(a + 1) % 3], AXES[(a + 1) % 3], AXES[(a + 2) % 3], AXES[(a + 1) % 3] + AXES[(a + 2) % 3]]) for a in range(3)]
)


class _Corners:
    """TSDF samples at unique cell corners (corner-grid keys, ascending), grown on demand."""

    def __init__(self, tsdf: TSDFSampler, canonical: Canonicalization, R: int, chunk: int):
        self.tsdf, self.canonical, self.R, self.chunk = tsdf, canonical, R, chunk
        self.keys = np.zeros(0, dtype=np.int64)
        self.d = np.zeros(0, dtype=np.float64)
        self.obs = np.zeros(0, dtype=bool)

    def add(self, cells: np.ndarray) -> None:
        """Sample the corners of ``cells`` (cell keys) that are not sampled yet."""
        R, Rc = self.R, self.R + 1
        ck = encode(decode(cells, R), Rc)  # min-corner keys; + offsets stays in [0, R]^3
        want = unique_keys(ck[:, None] + key_offsets(CORNER_OFFSETS, Rc)[None])
        new = want[lookup(self.keys, want) < 0]
        if len(new) == 0:
            return
        d, obs = _sample_chunked(self.tsdf, self.canonical.inverse(grid_to_canonical(decode(new, Rc), R)), self.chunk)
        keys = np.concatenate([self.keys, new])
        order = np.argsort(keys, kind="stable")
        self.keys = keys[order]
        self.d = np.concatenate([self.d, d])[order]
        self.obs = np.concatenate([self.obs, obs])[order]


@dataclass(frozen=True)
class _Crossed:
    lower: np.ndarray  # (E, 3) int64 lower corner of each crossed edge (corner grid)
    axis: np.ndarray  # (E,) edge axis
    lam: np.ndarray  # (E,) crossing parameter d0 / (d0 - d1) in [0, 1]
    inside_low: np.ndarray  # (E,) bool, d0 < 0
    tested: int  # unique edges examined


def _crossed_edges(cells: np.ndarray, corners: _Corners, R: int) -> _Crossed:
    """Crossings on the unique edges of ``cells`` (whose corners must all be sampled)."""
    Rc = R + 1
    ck = encode(decode(cells, R), Rc)
    lowers, axes, lams, insides = [], [], [], []
    tested = 0
    for a in range(3):
        # An a-edge of cell x has its lower corner at x + {0, e_b, e_c, e_b + e_c}.
        lower = unique_keys(ck[:, None] + key_offsets(_INCIDENT[a], Rc)[None])
        tested += len(lower)
        i0 = lookup(corners.keys, lower)
        i1 = lookup(corners.keys, lower + key_offsets(AXES[a], Rc)[0])
        d0, d1 = corners.d[i0], corners.d[i1]
        crossed = corners.obs[i0] & corners.obs[i1] & ((d0 < 0) != (d1 < 0))
        d0c, d1c = d0[crossed], d1[crossed]
        lowers.append(decode(lower[crossed], Rc))
        axes.append(np.full(len(d0c), a, dtype=np.int64))
        lams.append(np.clip(d0c / (d0c - d1c), 0.0, 1.0))
        insides.append(d0c < 0)
    return _Crossed(np.concatenate(lowers), np.concatenate(axes), np.concatenate(lams), np.concatenate(insides), tested)


def _outside_cells(cr: _Crossed, cells: np.ndarray, R: int) -> np.ndarray:
    """Cell keys sharing a crossed edge that are not in ``cells`` (ascending, unique)."""
    if len(cr.lower) == 0:
        return np.zeros(0, dtype=np.int64)
    out = []
    for k in range(4):
        cell = cr.lower - _INCIDENT[cr.axis, k]
        keys = encode(cell[in_range(cell, R)], R)
        out.append(keys[lookup(cells, keys) < 0])
    return unique_keys(np.concatenate(out))
