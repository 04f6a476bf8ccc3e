"""Measure a map against the scene it was captured from: surface accuracy and instance overlap.

Ground truth is the SceneGraph at rest (the geometry the virtual capture rendered). Instance ids
of the GT follow the capture: object index + 1, 0 = room structure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from funart.mapping.tsdf import InstanceTSDF
from funart.scene import SceneGraph


def closest_gt(scene: SceneGraph, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N,) distance (m) of world points to the nearest GT surface, and (N,) its instance id."""
    from funart.capture.render import SceneRenderer

    return SceneRenderer(scene).closest_surface(points)


@dataclass(frozen=True)
class InstanceMatch:
    """One GT object and the map instance matched to it (Hungarian on point IoU)."""

    gt_instance: int
    gt_name: str
    instance_id: int | None
    iou: float
    gt_points: int


def instance_overlap(tsdf: InstanceTSDF, scene: SceneGraph, tol_voxels: float = 2.0) -> list[InstanceMatch]:
    """Match GT objects to map instances by IoU over the map's surface crossings.

    Every crossing within ``tol_voxels`` voxel sizes of a GT surface gets that surface's GT id;
    prediction = the crossing's fused label after cleaning (``surface_points``), else 0. IoU(i, k)
    = |label i and GT k| / |label i or GT k| over crossings; one-to-one by linear_sum_assignment.
    """
    cr = tsdf.crossings()
    dist, gt = closest_gt(scene, cr.points)
    gt = np.where(dist < tol_voxels * tsdf.voxel_size_m, gt.astype(np.int64), -1)
    ids = tsdf.instance_ids()
    pred = tsdf.crossing_instance_labels()
    n_gt = len(scene.objects)
    if len(ids) == 0:
        return [InstanceMatch(k + 1, scene.objects[k].name, None, 0.0, int(np.sum(gt == k + 1))) for k in range(n_gt)]
    iou = np.zeros((n_gt, len(ids)))
    for a in range(n_gt):
        g = gt == a + 1
        for b, i in enumerate(ids):
            p = pred == i
            union = np.sum(g | p)
            iou[a, b] = np.sum(g & p) / union if union else 0.0
    rows, cols = linear_sum_assignment(-iou)
    best = {r: c for r, c in zip(rows, cols)}
    out = []
    for a in range(n_gt):
        c = best.get(a)
        matched = c is not None and iou[a, c] > 0
        out.append(InstanceMatch(a + 1, scene.objects[a].name, int(ids[c]) if matched else None, float(iou[a, c]) if matched else 0.0, int(np.sum(gt == a + 1))))
    return out
