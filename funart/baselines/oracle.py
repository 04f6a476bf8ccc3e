"""The oracle "method": ground truth written as a prediction on the evaluation O-Voxel.

Its masks are the GT cells of every movable part (``transfer_labels``), its joints the GT
joints, every score 1. Scored by the same converter and evaluator it gives AP 100 on GT objects
(a check of the whole scoring path) and, on reconstructed objects, the ceiling that the
reconstruction itself allows (missed objects and parts, merged instances).
"""

from __future__ import annotations

import numpy as np

from funart.geometry import as_transform, transform_points
from funart.scene import ArticulatedObject, FunctionalElement, Grounding, Joint, Part, Scores


def _joint_in(joint: Joint, T_new_old: np.ndarray) -> Joint:
    origin = transform_points(T_new_old, np.asarray(joint.origin)[None])[0]
    axis = T_new_old[:3, :3] @ np.asarray(joint.axis)
    return Joint(joint.type, tuple(axis / np.linalg.norm(axis)), tuple(origin), joint.lower, joint.upper)  # parent: base


def oracle_prediction(
    gt_obj: ArticulatedObject,
    ovoxel,
    labels,
    name: str | None = None,
    T_frame_obj: np.ndarray | None = None,
    T_world_pred: np.ndarray | None = None,
) -> ArticulatedObject:
    """GT parts of ``gt_obj`` as a prediction over ``ovoxel``'s rows.

    labels: ``transfer_labels(ovoxel, gt_obj, ..., T_frame_obj)`` (VoxelLabels, same rows).
    T_frame_obj: GT object frame -> the O-Voxel's metric frame (identity for the GT-mesh route,
    ``gt_obj.T_world_obj`` for a world-frame TSDF). T_world_pred: the predicted object's frame
    (default the GT object's); joints and groundings are re-expressed in it.
    """
    T_frame_obj = as_transform(T_frame_obj)
    T_world_pred = gt_obj.T_world_obj if T_world_pred is None else np.asarray(T_world_pred, dtype=np.float64)
    T_pred_world = np.linalg.inv(T_world_pred)
    T_pred_frame = T_pred_world @ gt_obj.T_world_obj @ np.linalg.inv(T_frame_obj)
    T_pred_gt = T_pred_world @ gt_obj.T_world_obj
    pts = transform_points(T_pred_frame, ovoxel.positions_metric())
    fie_index = {id(f): k for k, (_, f) in enumerate(gt_obj.all_fies)}
    parts = []
    for i, part in enumerate(gt_obj.parts):
        rows = np.flatnonzero(labels.part == i + 1)
        if part.kind == "fixed" or len(rows) == 0:
            continue
        fies = []
        for fie in part.fies:
            frows = np.flatnonzero(labels.fie == fie_index[id(fie)])
            if len(frows):
                fies.append(FunctionalElement(fie.name, fie.label, grounding=Grounding.from_points(pts[frows], frows, "ovoxel"),
                                              scores=Scores(predictor=1.0)))
        parts.append(Part(part.name, part.label, _joint_in(part.joint, T_pred_gt), fies=fies,
                          grounding=Grounding.from_points(pts[rows], rows, "ovoxel"), scores=Scores(predictor=1.0)))
    return ArticulatedObject(name or gt_obj.name, gt_obj.category, parts=parts, T_world_obj=T_world_pred, scores=Scores(),
                             extras={"prediction": {"status": "ok", "method": "oracle"}})


__all__ = ["oracle_prediction"]
