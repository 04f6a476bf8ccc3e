"""Build an instance map from a posed RGB-D sequence: integrate, segment, annotate instances.

``build_map(sequence, segmenter)`` runs three steps:

1. integrate every frame into an ``InstanceTSDF`` (fusing the segmenter's 2D labels, if any);
2. ``segmenter.segment_map`` (3D segmenters relabel here);
3. a visibility pass that counts, per instance, the frames it was seen in, and, when the
   sequence has ground-truth instance images, the GT object it overlaps most (``InstanceMeta``).
   It runs on copies of the depth and instance images kept during integration, subsampled to at
   most ``VISIBILITY_WIDTH`` pixels wide (a lazy sequence is neither re-read nor re-rendered).

Visibility rule: up to ``max_points`` of the instance's surface points (evenly strided) are
projected into the frame; a point is visible when it falls in the image in front of the camera
and the frame's depth there is within ``truncation_m`` of the point's depth; the instance was
seen in the frame when at least max(5% of its sampled points, min(20, all of them)) are visible.
The GT match is the most frequent non-zero GT id under the visible points, kept when it holds at
least half of them.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from funart.datasets.rgbd import CameraIntrinsics, RGBDSequence
from funart.mapping.segment import InstanceSegmenter, MaskSegmenter
from funart.mapping.surface import SurfaceConfig
from funart.mapping.tsdf import InstanceMeta, InstanceTSDF, TSDFConfig

log = logging.getLogger(__name__)

VISIBILITY_WIDTH = 160


@dataclass(frozen=True, eq=False)
class _VisFrame:
    """What the visibility pass needs of a frame (images subsampled by ``stride``)."""

    depth_m: np.ndarray
    instance: np.ndarray | None
    T_world_cam: np.ndarray


def _subsampled(intr: CameraIntrinsics, stride: int) -> CameraIntrinsics:
    """Intrinsics of the pixel grid [::stride, ::stride] (pixel u' is full-resolution u = stride u')."""
    return CameraIntrinsics(
        intr.fx / stride, intr.fy / stride, intr.cx / stride, intr.cy / stride, -(-intr.width // stride), -(-intr.height // stride)
    )


@dataclass(frozen=True)
class BuildStats:
    """Timings of ``build_map`` (seconds) and sizes."""

    frames: int
    integrate_s: float
    segment_s: float
    annotate_s: float
    load_s: float
    voxels_updated: int


def build_map(
    sequence: RGBDSequence,
    segmenter: InstanceSegmenter | None = None,
    config: TSDFConfig | None = None,
    surface: SurfaceConfig | None = None,
    max_points: int = 2000,
) -> tuple[InstanceTSDF, BuildStats]:
    """Integrate ``sequence`` into a new InstanceTSDF, label it with ``segmenter`` (default: the
    sequence's instance masks), annotate instances. Returns the map and timings."""
    seg = segmenter or MaskSegmenter()
    tsdf = InstanceTSDF(config, surface)
    intr = sequence.intrinsics
    t_int = t_load = 0.0
    updated = 0
    stride = max(1, -(-intr.width // VISIBILITY_WIDTH))
    vis: list[_VisFrame] = []
    t0 = time.perf_counter()
    for frame in sequence:
        t1 = time.perf_counter()
        t_load += t1 - t0
        labels = seg.frame_labels(frame)
        updated += tsdf.integrate(frame.depth_m, frame.T_world_cam, intr, labels)
        inst = frame.instance[::stride, ::stride].copy() if frame.instance is not None else None
        vis.append(_VisFrame(frame.depth_m[::stride, ::stride].copy(), inst, np.asarray(frame.T_world_cam)))
        t0 = time.perf_counter()
        t_int += t0 - t1
    t1 = time.perf_counter()
    seg.segment_map(tsdf)
    t_seg = time.perf_counter() - t1
    t1 = time.perf_counter()
    _annotate(tsdf, vis, _subsampled(intr, stride), sequence.instance_names, max_points)
    t_ann = time.perf_counter() - t1
    tsdf.source = {
        "sequence": str(sequence.root) if sequence.root is not None else None,
        "frames": len(sequence),
        "segmenter": seg.name,
        "sequence_source": dict(sequence.source),
    }
    stats = BuildStats(len(sequence), t_int, t_seg, t_ann, t_load, updated)
    log.info(
        "map: %d frames, %.3f s/frame integration, %d blocks, %d instances",
        len(sequence), t_int / max(len(sequence), 1), tsdf.n_blocks, len(tsdf.instance_ids()),
    )
    return tsdf, stats


def annotate_instances(tsdf: InstanceTSDF, sequence: RGBDSequence, max_points: int = 2000) -> dict[int, InstanceMeta]:
    """Fill ``tsdf.instance_meta`` with frames seen and the GT match (module docstring), reading
    the sequence's frames at full resolution."""
    frames = (_VisFrame(f.depth_m, f.instance, np.asarray(f.T_world_cam)) for f in sequence)
    return _annotate(tsdf, frames, sequence.intrinsics, sequence.instance_names, max_points)


def _annotate(tsdf: InstanceTSDF, frames, intr: CameraIntrinsics, instance_names, max_points: int) -> dict[int, InstanceMeta]:
    ids = tsdf.instance_ids()
    samples: list[np.ndarray] = []
    for i in ids:
        pts = tsdf.surface_points(int(i))
        step = max(1, int(np.ceil(len(pts) / max_points)))
        samples.append(pts[::step])
    seen = np.zeros(len(ids), dtype=np.int64)
    gt_votes: list[dict[int, int]] = [dict() for _ in ids]
    tol = tsdf.truncation_m
    for frame in frames:
        T = frame.T_world_cam
        for k, pts in enumerate(samples):
            p_cam = (pts - T[:3, 3]) @ T[:3, :3]
            u, v, ok = intr.project(p_cam, 1e-3)
            uu, vv, zz = u[ok], v[ok], p_cam[ok, 2]
            d = frame.depth_m[vv, uu]
            vis = (d > 0) & (np.abs(d - zz) < tol)
            n_vis = int(vis.sum())
            if n_vis >= max(0.05 * len(pts), min(20, len(pts))):
                seen[k] += 1
            if frame.instance is not None and n_vis:
                g = frame.instance[vv[vis], uu[vis]]
                for gid, cnt in zip(*np.unique(g, return_counts=True)):
                    gt_votes[k][int(gid)] = gt_votes[k].get(int(gid), 0) + int(cnt)
    meta: dict[int, InstanceMeta] = {}
    for k, i in enumerate(ids):
        votes = gt_votes[k]
        total = sum(votes.values())
        nonzero = {g: c for g, c in votes.items() if g > 0}
        gt_id = gt_name = gt_frac = None
        if nonzero and total:
            g = max(sorted(nonzero), key=lambda x: nonzero[x])
            frac = nonzero[g] / total
            if frac >= 0.5:
                gt_id, gt_frac = g, float(frac)
                gt_name = instance_names.get(g)
        meta[int(i)] = InstanceMeta(frames_seen=int(seen[k]), gt_instance=gt_id, gt_name=gt_name, gt_fraction=gt_frac)
    tsdf.instance_meta = meta
    return meta
