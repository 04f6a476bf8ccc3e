"""Where the map's instance labels come from: one interface, 2D-mask and 3D-geometric segmenters.

``InstanceSegmenter`` has two hooks, called by ``funart.mapping.build_map``:

- ``frame_labels(frame)``: an (H, W) uint16 instance image to fuse by voting during integration,
  or None. Ids must be consistent across frames (as ground-truth masks or a video instance
  tracker give); 0 = background.
- ``segment_map(tsdf)``: called once after integration; may (re)label voxels in 3D.

``MaskSegmenter`` fuses the sequence's own instance images (ground truth from a virtual
capture, or external masks written in the sequence folder). ``GeometricSegmenter`` is class-
agnostic and needs no masks: it removes the room structure (large planes that bound the scene)
and splits the rest into connected components. A learned segmenter replaces either by
implementing the same two hooks.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from funart.config_checks import require_finite_non_negative, require_integers
from funart.datasets.rgbd import RGBDFrame
from funart.errors import ConfigError, InputError, shown
from funart.mapping.components import cell_components
from funart.mapping.keys import pack_coords
from funart.mapping.surface import surface_normals
from funart.mapping.tsdf import InstanceTSDF

log = logging.getLogger(__name__)


class InstanceSegmenter:
    """Base class: gives an instance TSDF its labels (see the module docstring)."""

    name: str = "none"

    def frame_labels(self, frame: RGBDFrame) -> np.ndarray | None:
        """(H, W) uint16 instance ids for this frame, or None when labels come from 3D."""
        return None

    def segment_map(self, tsdf: InstanceTSDF) -> None:
        """Relabel the map in 3D after integration (default: keep the fused labels)."""
        return None


class MaskSegmenter(InstanceSegmenter):
    """Fuse the per-frame instance images stored with the sequence (``frame.instance``)."""

    name = "masks"

    def frame_labels(self, frame: RGBDFrame) -> np.ndarray:
        if frame.instance is None:
            raise InputError(
                f"frame {frame.name!r}: no instance mask (the sequence has no instance/ images); use the geometric segmenter"
            )
        return frame.instance


@dataclass(frozen=True)
class GeometricSegmenterConfig:
    """Class-agnostic 3D segmentation (Z-up world assumed for "horizontal" / "vertical").

    Planes: normal-constrained RANSAC on the surface points (``ransac_hypotheses`` one-point
    hypotheses from points whose TSDF normal is within ``axis_tolerance_deg`` of horizontal or
    vertical, scored on ``ransac_sample`` points); inliers are within ``plane_distance_voxels``
    and have normals within ``normal_tolerance_deg``. A plane is room structure when it covers at
    least ``min_plane_area_m2`` and bounds the scene: at most ``max_behind_fraction`` of all
    points lie more than ``behind_margin_m`` behind it. Up to ``max_planes`` planes are removed.
    Points within the inlier distance of a structural plane but with other normals (object
    bottoms, room corners) are removed too, then given back to an object they touch
    (``regrow_steps`` dilation steps). Objects: connected components of the remaining points'
    cells (Chebyshev ``cluster_gap_voxels``); components under ``min_object_area_m2`` (points
    x voxel area) are dropped, and so are flat components (RMS off their plane under
    ``fragment_flatness_voxels``) whose plane bounds the scene like a structural one: pieces of
    wall or floor too small to be found as planes. With ``merge_under``, a component that lies entirely below another
    one and inside its footprint (table legs under a top seen from above) joins it.
    """

    plane_distance_voxels: float = 2.0
    normal_tolerance_deg: float = 30.0
    axis_tolerance_deg: float = 12.0
    min_plane_area_m2: float = 0.25
    max_behind_fraction: float = 0.02
    behind_margin_m: float = 0.05
    max_planes: int = 12
    ransac_hypotheses: int = 256
    ransac_sample: int = 10000
    regrow_steps: int = 3
    cluster_gap_voxels: int = 1
    min_object_area_m2: float = 0.02
    merge_under: bool = True
    fragment_flatness_voxels: float = 0.5
    seed: int = 0

    def __post_init__(self) -> None:
        require_finite_non_negative(self, "plane_distance_voxels", "min_plane_area_m2", "behind_margin_m", "min_object_area_m2")
        for name in ("normal_tolerance_deg", "axis_tolerance_deg"):
            v = getattr(self, name)
            if not 0 < v < 90:
                raise ConfigError(f"GeometricSegmenterConfig.{name}: expected (0, 90) degrees, got {shown(v)}")
        if not 0 <= self.max_behind_fraction < 1:
            raise ConfigError(f"GeometricSegmenterConfig.max_behind_fraction: expected [0, 1), got {self.max_behind_fraction!r}")
        require_integers(self, 1, "max_planes", "ransac_hypotheses", "ransac_sample", "cluster_gap_voxels")


@dataclass(frozen=True)
class Plane:
    """n . x + d = 0, unit normal ``n`` pointing to the observed (free) side."""

    normal: tuple[float, float, float]
    offset: float
    inliers: int


class GeometricSegmenter(InstanceSegmenter):
    """Remove floor / walls / ceiling (bounding planes), cluster the rest into objects."""

    name = "geometric"

    def __init__(self, config: GeometricSegmenterConfig | None = None):
        self.config = config or GeometricSegmenterConfig()
        self.planes: list[Plane] = []

    def segment_map(self, tsdf: InstanceTSDF) -> None:
        cfg = self.config
        tsdf.clear_labels()
        cr = tsdf.crossings()
        if len(cr.points) == 0:
            return
        labels = self.segment_points(cr.points, cr.cells, surface_normals(tsdf, cr.points), tsdf.voxel_size_m)
        # background first, then objects, so an object wins a voxel two crossings share
        bg = labels == 0
        tsdf.set_labels(cr.voxels[bg], np.zeros(int(bg.sum()), dtype=np.int64))
        tsdf.set_labels(cr.voxels[~bg], labels[~bg])
        log.info("geometric segmenter: %d structural planes, %d objects", len(self.planes), int(labels.max(initial=0)))

    def segment_points(self, points: np.ndarray, cells: np.ndarray, normals: np.ndarray, voxel_size_m: float) -> np.ndarray:
        """(P,) int64 labels (0 = structure / clutter, 1..K objects, largest first).

        points: (P, 3) world m; cells: (P, 3) int grid cells; normals: (P, 3) unit or NaN.
        """
        cfg = self.config
        rng = np.random.default_rng(cfg.seed)
        n_pts = len(points)
        thr = cfg.plane_distance_voxels * voxel_size_m
        cos_normal = math.cos(math.radians(cfg.normal_tolerance_deg))
        structural = np.zeros(n_pts, dtype=bool)  # strict plane inliers: never given back
        boundary = np.zeros(n_pts, dtype=bool)  # near a plane, other normal: may be given back
        has_n = np.all(np.isfinite(normals), axis=1)
        nz = np.abs(np.where(has_n, normals[:, 2], 0.0))
        axis_ok = has_n & ((nz > math.cos(math.radians(cfg.axis_tolerance_deg))) | (nz < math.sin(math.radians(cfg.axis_tolerance_deg))))
        self.planes = []
        for _ in range(cfg.max_planes):
            plane = self._best_plane(points, normals, has_n, axis_ok & ~structural, ~structural & ~boundary, thr, cos_normal, voxel_size_m, rng)
            if plane is None:
                break
            n, d = np.asarray(plane.normal), plane.offset
            dist = points @ n + d
            near = np.abs(dist) < thr
            aligned = has_n & (normals @ n > cos_normal)
            structural |= near & aligned
            boundary |= near & ~aligned  # other normals or none: may belong to an object
            self.planes.append(plane)
        boundary &= ~structural
        free = ~structural & ~boundary
        labels = np.zeros(n_pts, dtype=np.int64)
        idx = np.flatnonzero(free)
        if len(idx) == 0:
            return labels
        comp = cell_components(cells[idx], cfg.cluster_gap_voxels)
        sizes = np.bincount(comp)
        min_pts = cfg.min_object_area_m2 / (voxel_size_m**2)
        big = np.flatnonzero(sizes >= min_pts)
        order = big[np.argsort(-sizes[big], kind="stable")]  # largest first
        remap = np.zeros(len(sizes), dtype=np.int64)
        remap[order] = np.arange(1, len(order) + 1)
        labels[idx] = remap[comp]
        labels = self._drop_structural_fragments(labels, points, normals, has_n, voxel_size_m)
        if cfg.merge_under and len(order) > 1:
            labels = self._merge_under(labels, points, voxel_size_m)
        if cfg.regrow_steps > 0 and boundary.any() and len(order):
            labels = self._regrow(labels, boundary, cells, cfg.regrow_steps)
        return labels

    def _best_plane(self, points, normals, has_n, hyp_ok, avail, thr, cos_normal, voxel_size_m, rng) -> Plane | None:
        cfg = self.config
        cand = np.flatnonzero(hyp_ok & avail)
        pool = np.flatnonzero(avail)
        if len(cand) == 0 or len(pool) == 0:
            return None
        hyp = rng.choice(cand, size=min(cfg.ransac_hypotheses, len(cand)), replace=False)
        samp = rng.choice(pool, size=min(cfg.ransac_sample, len(pool)), replace=False)
        everyone = rng.choice(len(points), size=min(cfg.ransac_sample, len(points)), replace=False)
        N = normals[hyp]  # [H, 3]
        D = -np.sum(N * points[hyp], axis=1)  # [H]
        dist = points[samp] @ N.T + D  # [S, H]
        aligned = np.where(has_n[samp, None], normals[samp] @ N.T > cos_normal, False)
        score = np.sum((np.abs(dist) < thr) & aligned, axis=0)  # [H]
        behind = np.mean(points[everyone] @ N.T + D < -cfg.behind_margin_m, axis=0)  # [H]
        score = np.where(behind <= cfg.max_behind_fraction, score, -1)
        best = int(np.argmax(score))
        if score[best] <= 0:
            return None
        # refine on all available inliers: least-squares plane through them
        n = N[best]
        d = D[best]
        dist_all = points[pool] @ n + d
        near = np.abs(dist_all) < thr
        inl = pool[near & has_n[pool] & (np.where(has_n[pool], normals[pool] @ n, -1) > cos_normal)]
        if len(inl) < 3:
            return None
        support = int(np.sum(near & (~has_n[pool] | (np.where(has_n[pool], normals[pool] @ n, -1) > cos_normal))))
        centroid = points[inl].mean(axis=0)
        _, _, vt = np.linalg.svd(points[inl] - centroid, full_matrices=False)
        n_ref = vt[-1] * np.sign(vt[-1] @ n)
        d_ref = -float(n_ref @ centroid)
        behind_ref = float(np.mean(points[everyone] @ n_ref + d_ref < -cfg.behind_margin_m))
        area = support * voxel_size_m**2
        if area < cfg.min_plane_area_m2 or behind_ref > cfg.max_behind_fraction:
            return None
        return Plane(tuple(float(x) for x in n_ref), d_ref, int(len(inl)))

    def _drop_structural_fragments(self, labels, points, normals, has_n, voxel_size_m) -> np.ndarray:
        """Relabel 0 the flat components lying on a bounding, axis-aligned plane; renumber the rest."""
        cfg = self.config
        rng = np.random.default_rng(cfg.seed + 1)
        everyone = points[rng.choice(len(points), size=min(cfg.ransac_sample, len(points)), replace=False)]
        sin_axis = math.sin(math.radians(cfg.axis_tolerance_deg))
        out = labels.copy()
        for i in [int(i) for i in np.unique(labels) if i > 0]:
            sel = labels == i
            p = points[sel]
            c = p.mean(axis=0)
            _, sv, vt = np.linalg.svd(p - c, full_matrices=False)
            if sv[-1] / math.sqrt(len(p)) > cfg.fragment_flatness_voxels * voxel_size_m:
                continue  # not flat
            n = vt[-1]
            nn = normals[sel][has_n[sel]]
            if len(nn) and np.mean(nn @ n) < 0:
                n = -n  # orient to the free side
            if not (abs(n[2]) > math.cos(math.radians(cfg.axis_tolerance_deg)) or abs(n[2]) < sin_axis):
                continue
            behind = np.mean(everyone @ n - c @ n < -cfg.behind_margin_m)
            if behind <= cfg.max_behind_fraction:
                out[sel] = 0
        return _renumber_largest_first(out)

    @staticmethod
    def _merge_under(labels: np.ndarray, points: np.ndarray, voxel_size_m: float) -> np.ndarray:
        """Join each object that hangs under another (below its bottom, inside its footprint) to it."""
        margin = 2 * voxel_size_m
        ids = [int(i) for i in np.unique(labels) if i > 0]
        lo = {i: points[labels == i].min(0) for i in ids}
        hi = {i: points[labels == i].max(0) for i in ids}
        parent = {i: i for i in ids}
        for a in ids:
            for b in ids:  # b above a, a inside b's footprint: a is part of b
                if a == b or parent[b] != b:
                    continue
                inside = np.all(lo[a][:2] >= lo[b][:2] - margin) and np.all(hi[a][:2] <= hi[b][:2] + margin)
                if inside and hi[a][2] <= lo[b][2] + margin:
                    parent[a] = b
                    break
        out = labels.copy()
        for a, b in parent.items():
            while parent[b] != b:
                b = parent[b]
            out[labels == a] = b
        return _renumber_largest_first(out)

    @staticmethod
    def _regrow(labels: np.ndarray, boundary: np.ndarray, cells: np.ndarray, steps: int) -> np.ndarray:
        """Give boundary points to a labelled neighbour cell (26-neighbourhood), ``steps`` times."""
        labels = labels.copy()
        offs = np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij"), axis=-1).reshape(-1, 3)
        for _ in range(steps):
            lab_idx = np.flatnonzero(labels > 0)
            todo = np.flatnonzero(boundary & (labels == 0))
            if len(todo) == 0 or len(lab_idx) == 0:
                break
            keys = pack_coords(cells[lab_idx])
            order = np.argsort(keys, kind="stable")
            skeys, slabs = keys[order], labels[lab_idx][order]
            got = np.zeros(len(todo), dtype=np.int64)
            for off in offs:
                nk = pack_coords(cells[todo] + off)
                pos = np.minimum(np.searchsorted(skeys, nk), len(skeys) - 1)
                hit = (skeys[pos] == nk) & (got == 0)
                got[hit] = slabs[pos[hit]]
            if not got.any():
                break
            labels[todo] = got
        return labels


SEGMENTERS = {"masks": MaskSegmenter, "geometric": GeometricSegmenter}
SEGMENTER_CHOICES = ("auto", "masks", "geometric")
"""the --segmenter names of ``funart map`` and ``funart run``: 'auto' picks masks when the sequence has them"""


def _renumber_largest_first(labels: np.ndarray) -> np.ndarray:
    """Labels renumbered 1..K by size, largest first (stable on ties); 0 stays unlabelled."""
    uniq, counts = np.unique(labels[labels > 0], return_counts=True)
    order = uniq[np.argsort(-counts, kind="stable")]
    remap = np.zeros(int(labels.max(initial=0)) + 1, dtype=np.int64)
    remap[order] = np.arange(1, len(order) + 1)
    return remap[labels]


def make_segmenter(name: str, has_masks: bool | None = None, source: str = "the sequence") -> InstanceSegmenter:
    """A segmenter by CLI name (one of ``SEGMENTER_CHOICES``).

    'masks' fuses the sequence's 2D instance masks, 'geometric' segments the map in 3D, 'auto' is
    masks when ``has_masks`` (the sequence's ``has_instance``) else geometric. ``source`` names the
    sequence in the error raised when masks are asked for but ``has_masks`` is False.
    """
    if name not in SEGMENTER_CHOICES:
        raise ConfigError(f"segmenter {name!r}: expected one of {', '.join(SEGMENTER_CHOICES)}")
    if name == "auto":
        if has_masks is None:
            raise ConfigError("segmenter 'auto' needs has_masks (whether the sequence has instance masks)")
        name = "masks" if has_masks else "geometric"
    elif name == "masks" and has_masks is False:
        raise InputError(
            f"{source}: --segmenter masks, but the sequence has no instance/ masks (has_instance false); "
            "use --segmenter geometric or auto"
        )
    return SEGMENTERS[name]()
