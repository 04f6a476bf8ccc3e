"""Ground truth + predictions -> ``EvalScene``: the one bridge from scene graphs to the evaluator.

Two input settings (README "Evaluation"):

- GT objects (``object_eval_scene``): the evaluation points are the cells of the GT object's
  O-Voxel (``mesh_to_ovoxel`` of its rest mesh, object frame); every cell gets its GT part / FIE
  by ``funart.ovoxel.transfer_labels``. Movable parts (revolute / continuous -> rotation = 1,
  prismatic -> translation = 2) are the GT instances; fixed parts, the base and cells beyond the
  label gate are void. The FIEs of one movable part form that part's interactable instance
  (``gt_interact`` = the part's id on their cells); FIEs on the base or on fixed parts are not
  interactables of any movable part and stay void. Predictions must be made on the SAME O-Voxel
  (pass it to the method): a predicted part's ``grounding.mask`` (mask_domain "ovoxel") indexes
  its rows. Axes / origins are compared in the GT object's frame (m).
  Conventions: only movable parts are GT instances; void parts (wheels, casters:
  ``Part.is_void``) are void like the base; an FIE is an interactable of the movable part it
  sits on whether or not it has its own joint (a knob, button or switch is never a movable
  part), and FIEs on the base are void.
- Reconstructed scenes (``scene_eval_scene``): the evaluation points are the cells of every
  reconstructed object's O-Voxel (world frame, concatenated in object order); GT labels come
  from the placed GT meshes (``transfer_labels`` with ``T_frame_obj = obj.T_world_obj``; a cell
  takes the nearest GT object's label), so a reconstruction that merges or splits objects is
  scored as it is. Each reconstructed object is associated with the GT object holding most of its
  labelled cells (recorded with the map's own ``gt_name`` in ``extras["association"]``).
  Frames: world, m.

Spans (motion-range metric): GT span = upper - lower (None for continuous joints); predicted
span = upper - lower of the predicted joint range (NaN when it has none). Scores: ``predictor``
(the method's own), ``fused`` (after the simulation check, ``sim_check.write_back``; parts the
check did not score keep their predictor score and are counted in ``extras["score_fallbacks"]``),
or ``best`` (``Scores.best``).

Every GT-object and reconstructed scene also carries ``extras["anatomy"]``
(``funart.eval.anatomy.AnatomyInputs``: static points, every GT FIE, every predicted FIE) for the
failure-anatomy table.

Inconsistent inputs (a mask index beyond the O-Voxel, a mask in another domain, a predicted part
without a mask) raise ``InputError`` naming the scene, object, part and field.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from funart.errors import InputError, listed
from funart.eval.anatomy import AnatomyInputs, FIERef
from funart.eval.data import KIND_TO_CLASS, EvalScene, GTInstance
from funart.geometry import as_transform, transform_points

log = logging.getLogger(__name__)

ScoreSource = Literal["predictor", "fused", "best"]
SCORE_SOURCES: tuple[str, ...] = ("predictor", "fused", "best")
DEFAULT_LABEL_DISTANCE_VOXELS = 2.0
"""GT-object setting: cells farther than this many cell sizes from every GT surface are void."""
DEFAULT_RECON_LABEL_DISTANCE_M = 0.03
"""Reconstructed setting: the label gate (m); also at least 2 O-Voxel cells."""


# ------------------------------------------------------------------------------------------------
# joints
# ------------------------------------------------------------------------------------------------
def joint_in_frame(joint, T_frame_obj: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(origin (3,), unit axis (3,)) of an object-frame joint expressed in another frame."""
    T = as_transform(T_frame_obj)
    origin = transform_points(T, np.asarray(joint.origin, dtype=np.float64)[None])[0]
    axis = T[:3, :3] @ np.asarray(joint.axis, dtype=np.float64)
    return origin, axis / np.linalg.norm(axis)


def joint_span(joint) -> float | None:
    """upper - lower (rad or m); None for continuous / fixed joints (no limits)."""
    if joint.lower is None or joint.upper is None:
        return None
    return float(joint.upper - joint.lower)


# ------------------------------------------------------------------------------------------------
# ground truth
# ------------------------------------------------------------------------------------------------
@dataclass
class GTPoints:
    """Ground truth of one array of evaluation points.

    labels: (P,) int64, 0 = void, else an id of ``instances``; interact: (P,) int64, the parent
    part's id on its interactables. names: id -> "object/part". Ids are ``cls * 1000 + k + 1``
    (the benchmark's encoding) with k counting the scene's movable parts.
    """

    labels: np.ndarray
    interact: np.ndarray
    instances: dict[int, GTInstance]
    names: dict[int, str] = field(default_factory=dict)
    unobserved: list[str] = field(default_factory=list)
    """GT parts with no evaluation point (occluded / not reconstructed): not counted."""
    anatomy: AnatomyInputs | None = None
    """the GT side of the failure anatomy (``pred_fies`` filled by ``_eval_scene``)."""


def _movable(obj, require_interactable: bool) -> list[int]:
    """Indices of ``obj.parts`` that are GT instances."""
    out = []
    for i, part in enumerate(obj.parts):
        if part.kind == "fixed" or part.is_void or part.joint.kind not in KIND_TO_CLASS:
            continue
        if require_interactable and not part.fies:
            continue
        out.append(i)
    return out


def gt_points_from_labels(
    objects: Sequence,
    part_labels: np.ndarray,
    fie_labels: np.ndarray,
    object_index: np.ndarray,
    T_frame_objs: Sequence[np.ndarray | None],
    require_interactable: bool = False,
    count_unobserved: bool = False,
) -> GTPoints:
    """GT arrays from per-point labels of several GT objects.

    part_labels / fie_labels: (P,) ``VoxelLabels.part`` / ``.fie`` values of the point's object;
    object_index: (P,) index into ``objects`` (-1 = no object: void). T_frame_objs: per object,
    object frame -> evaluation frame (None = identity). require_interactable: the benchmark's
    quirk (a movable part counts only with an interactable on it); off by default.
    count_unobserved: keep GT parts that have no point (they become hard false negatives).
    """
    P = len(part_labels)
    labels = np.zeros(P, dtype=np.int64)
    interact = np.zeros(P, dtype=np.int64)
    instances: dict[int, GTInstance] = {}
    names: dict[int, str] = {}
    unobserved: list[str] = []
    anatomy = AnatomyInputs([o.category for o in objects], np.asarray(object_index, np.int64), np.zeros(P, bool), {})
    k = 0
    for oi, obj in enumerate(objects):
        on_obj = object_index == oi
        fie_owner = {j: p for j, (p, _) in enumerate(obj.all_fies)}
        static_parts = [0] + [i + 1 for i, p in enumerate(obj.parts) if p.kind == "fixed"]
        anatomy.static |= on_obj & np.isin(part_labels, static_parts) & (fie_labels < 0)
        for j, (_, fie) in enumerate(obj.all_fies):
            anatomy.gt_fies.append(FIERef(oi, f"{obj.name}/{fie.name}", fie.label, np.flatnonzero(on_obj & (fie_labels == j))))
        for i in _movable(obj, require_interactable):
            part = obj.parts[i]
            cls = KIND_TO_CLASS[part.kind]
            gid = cls * 1000 + k + 1
            k += 1
            rows = on_obj & (part_labels == i + 1)
            name = f"{obj.name}/{part.name}"
            if not rows.any():
                unobserved.append(name)
                if not count_unobserved:
                    continue
            labels[rows] = gid
            fie_ids = [j for j, owner in fie_owner.items() if owner is part]
            if fie_ids:
                interact[on_obj & np.isin(fie_labels, fie_ids)] = gid
            origin, axis = joint_in_frame(part.joint, T_frame_objs[oi])
            instances[gid] = GTInstance(cls, origin, axis, joint_span(part.joint))
            names[gid] = name
            anatomy.gt_part_object[gid] = oi
    return GTPoints(labels, interact, instances, names, unobserved, anatomy)


# ------------------------------------------------------------------------------------------------
# predictions
# ------------------------------------------------------------------------------------------------
@dataclass
class PredArrays:
    """Predicted movable parts of one or more objects over the evaluation points (see EvalScene)."""

    masks: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    origins: np.ndarray
    axes: np.ndarray
    spans: np.ndarray
    interact_masks: np.ndarray
    names: list[str] = field(default_factory=list)
    score_fallbacks: int = 0
    fie_cells: list[np.ndarray] = field(default_factory=list)
    """point indices of every predicted FIE (on parts and on the base), for the anatomy."""

    @classmethod
    def empty(cls, P: int) -> "PredArrays":
        return cls(np.zeros((0, P), bool), np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros((0, P), bool))

    @classmethod
    def concat(cls, parts: Sequence["PredArrays"], P: int) -> "PredArrays":
        if not parts:
            return cls.empty(P)
        return cls(
            np.concatenate([p.masks for p in parts]), np.concatenate([p.scores for p in parts]),
            np.concatenate([p.classes for p in parts]), np.concatenate([p.origins for p in parts]),
            np.concatenate([p.axes for p in parts]), np.concatenate([p.spans for p in parts]),
            np.concatenate([p.interact_masks for p in parts]), [n for p in parts for n in p.names],
            sum(p.score_fallbacks for p in parts), [c for p in parts for c in p.fie_cells],
        )


def _score(scores, source: ScoreSource, where: str) -> tuple[float, bool]:
    """(score, fell back to the predictor score)."""
    if scores is None:
        raise InputError(f"{where}.scores: a predicted part needs scores (got None: is this ground truth?)")
    if source == "predictor":
        value, fallback = scores.predictor, False
    elif source == "fused":
        value, fallback = (scores.fused, False) if scores.fused is not None else (scores.predictor, True)
    elif source == "best":
        value, fallback = scores.best, False
    else:
        raise InputError(f"{where}: unknown score source {source!r}, expected one of {listed(SCORE_SOURCES)}")
    if value is None:
        raise InputError(f"{where}.scores.{source}: missing")
    return float(value), fallback


def _mask_rows(grounding, n_cells: int, where: str) -> np.ndarray:
    if grounding is None or grounding.mask is None:
        raise InputError(f"{where}.grounding.mask: missing (a predicted node must carry an O-Voxel mask to be scored)")
    if grounding.mask_domain != "ovoxel":
        raise InputError(f"{where}.grounding.mask_domain: {grounding.mask_domain!r}, expected 'ovoxel' (indices into the object's O-Voxel cells)")
    mask = np.asarray(grounding.mask, dtype=np.int64)
    if mask.size and (mask.min() < 0 or mask.max() >= n_cells):
        raise InputError(f"{where}.grounding.mask: index {int(mask.max())} out of range for an O-Voxel of {n_cells} cells (predicted on another O-Voxel?)")
    return mask


def predicted_arrays(
    pred_obj,
    n_cells: int,
    num_points: int,
    offset: int = 0,
    T_frame_world: np.ndarray | None = None,
    score: ScoreSource = "predictor",
    scene: str = "",
) -> PredArrays:
    """Movable parts of one predicted object as evaluator arrays.

    n_cells: the object's O-Voxel size (its masks index it); its cells are points
    [offset, offset + n_cells) of the scene's ``num_points``. T_frame_world: world -> evaluation
    frame (None = identity); the part joints are mapped by T_frame_world @ pred_obj.T_world_obj.
    """
    T_eval_obj = as_transform(T_frame_world) @ pred_obj.T_world_obj
    rows = []
    fallbacks = 0
    fie_cells = [offset + _mask_rows(f.grounding, n_cells, f"scene {scene!r}: object {pred_obj.name}.fie[{f.name}]")
                 for _, f in pred_obj.all_fies if f.grounding is not None and f.grounding.mask is not None]
    for part in pred_obj.parts:
        if part.kind == "fixed":
            continue
        where = f"scene {scene!r}: object {pred_obj.name}.part[{part.name}]"
        m = np.zeros(num_points, dtype=bool)
        m[offset + _mask_rows(part.grounding, n_cells, where)] = True
        im = np.zeros(num_points, dtype=bool)
        for fie in part.fies:
            im[offset + _mask_rows(fie.grounding, n_cells, f"{where}.fie[{fie.name}]")] = True
        s, fb = _score(part.scores, score, where)
        fallbacks += fb
        origin, axis = joint_in_frame(part.joint, T_eval_obj)
        span = joint_span(part.joint)
        rows.append((m, s, KIND_TO_CLASS[part.kind], origin, axis, np.nan if span is None else span, im, f"{pred_obj.name}/{part.name}"))
    if not rows:
        empty = PredArrays.empty(num_points)
        empty.fie_cells = fie_cells
        return empty
    m, s, c, o, a, sp, im, names = zip(*rows)
    return PredArrays(np.stack(m), np.array(s), np.array(c, np.int64), np.stack(o), np.stack(a), np.array(sp, float), np.stack(im), list(names),
                      fallbacks, fie_cells)


def _eval_scene(name: str, gt: GTPoints, pred: PredArrays, category: str, extras: dict) -> EvalScene:
    if gt.anatomy is not None:
        gt.anatomy.pred_fies = pred.fie_cells
        extras = {**extras, "anatomy": gt.anatomy}
    return EvalScene(
        name=name, gt_labels=gt.labels, gt_instances=gt.instances,
        pred_masks=pred.masks, pred_scores=pred.scores, pred_classes=pred.classes,
        pred_origins=pred.origins, pred_axes=pred.axes, pred_spans=pred.spans,
        gt_interact=gt.interact, pred_interact_masks=pred.interact_masks, category=category,
        extras={"gt_names": gt.names, "pred_names": pred.names, "unobserved_gt": gt.unobserved,
                "score_fallbacks": pred.score_fallbacks, **extras},
    )


# ------------------------------------------------------------------------------------------------
# the two settings
# ------------------------------------------------------------------------------------------------
def gt_object_ovoxel(gt_obj, resolution: int):
    """The GT-object setting's evaluation O-Voxel: ``mesh_to_ovoxel`` of the rest mesh (object
    frame), exactly as ``funart.pipeline.predict_object`` builds it."""
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel

    return mesh_to_ovoxel(gt_obj.mesh_at(), config=MeshToOVoxelConfig(resolution=resolution))


def object_eval_scene(
    gt_obj,
    ovoxel,
    pred_obj,
    name: str | None = None,
    category: str | None = None,
    label_distance_voxels: float = DEFAULT_LABEL_DISTANCE_VOXELS,
    score: ScoreSource = "predictor",
    require_interactable: bool = False,
    labels=None,
) -> EvalScene:
    """The GT-object setting for one object (see the module docstring).

    ovoxel: the O-Voxel the prediction was made on, in the GT object's frame (``gt_object_ovoxel``).
    labels: precomputed ``transfer_labels(ovoxel, gt_obj, ...)`` (optional, to share the work).
    """
    from funart.ovoxel import transfer_labels

    name = name or gt_obj.name
    if labels is None:
        labels = transfer_labels(ovoxel, gt_obj, label_distance_voxels * ovoxel.voxel_size_m)
    if len(labels) != len(ovoxel):
        raise InputError(f"scene {name!r}: labels: {len(labels)} rows for an O-Voxel of {len(ovoxel)} cells")
    P = len(ovoxel)
    gt = gt_points_from_labels([gt_obj], labels.part, labels.fie, np.zeros(P, np.int64), [None], require_interactable)
    # predictions are compared in the GT object's frame: world -> GT object frame
    T_gtobj_world = np.linalg.inv(gt_obj.T_world_obj)
    pred = predicted_arrays(pred_obj, P, P, 0, T_gtobj_world, score, name)
    return _eval_scene(name, gt, pred, category or gt_obj.category, {"setting": "gt-objects", "num_cells": P})


@dataclass
class ReconObject:
    """One reconstructed object: its O-Voxel (world frame), the prediction on it, the map's GT name."""

    ovoxel: object
    prediction: object
    gt_name: str | None = None


def _bounds_world(obj) -> np.ndarray:
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=np.float64)
    lo, hi = obj.bounds()
    pts = lo + corners * (hi - lo)
    w = transform_points(obj.T_world_obj, pts)
    return np.stack([w.min(0), w.max(0)])


def scene_labels(gt_scene, ovoxels: Sequence, gate_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per cell of the concatenated world-frame O-Voxels: (part, fie, object index, distance m)
    from the nearest GT object surface within ``gate_m`` (object index -1 = none)."""
    from funart.ovoxel import transfer_labels

    parts, fies, objs, dists = [], [], [], []
    boxes = [_bounds_world(o) for o in gt_scene.objects]
    for ov in ovoxels:
        n = len(ov)
        part = np.full(n, -1, np.int32)
        fie = np.full(n, -1, np.int32)
        oi = np.full(n, -1, np.int64)
        dist = np.full(n, np.inf)
        if n:
            pts = ov.positions_metric()
            lo, hi = pts.min(0) - gate_m, pts.max(0) + gate_m
            for j, (obj, box) in enumerate(zip(gt_scene.objects, boxes)):
                if np.any(box[0] > hi) or np.any(box[1] < lo):
                    continue
                lab = transfer_labels(ov, obj, gate_m, T_frame_obj=obj.T_world_obj)
                better = (lab.part >= 0) & (lab.distance_m < dist)
                part[better], fie[better], oi[better], dist[better] = lab.part[better], lab.fie[better], j, lab.distance_m[better]
        parts.append(part), fies.append(fie), objs.append(oi), dists.append(dist)
    cat = lambda xs, dt: np.concatenate(xs).astype(dt) if xs else np.zeros(0, dt)  # noqa: E731
    return cat(parts, np.int32), cat(fies, np.int32), cat(objs, np.int64), cat(dists, np.float64)


def scene_eval_scene(
    gt_scene,
    recon: Sequence[ReconObject],
    name: str | None = None,
    category: str = "scene",
    label_distance_m: float = DEFAULT_RECON_LABEL_DISTANCE_M,
    score: ScoreSource = "predictor",
    require_interactable: bool = False,
    count_unobserved: bool = False,
) -> EvalScene:
    """The reconstructed setting for one scene (see the module docstring)."""
    name = name or gt_scene.name
    ovoxels = [r.ovoxel for r in recon]
    sizes = [len(ov) for ov in ovoxels]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    P = int(offsets[-1])
    gate = max([label_distance_m] + [2.0 * ov.voxel_size_m for ov in ovoxels if len(ov)])
    part, fie, obj_index, _ = scene_labels(gt_scene, ovoxels, gate)
    T_frames = [o.T_world_obj for o in gt_scene.objects]
    gt = gt_points_from_labels(gt_scene.objects, part, fie, obj_index, T_frames, require_interactable, count_unobserved)
    preds, assoc = [], []
    for k, r in enumerate(recon):
        preds.append(predicted_arrays(r.prediction, sizes[k], P, int(offsets[k]), None, score, name))
        oi = obj_index[offsets[k] : offsets[k + 1]]
        labelled = oi[oi >= 0]
        if len(labelled):
            best = int(np.bincount(labelled).argmax())
            frac = float(np.mean(labelled == best))
            gt_obj = gt_scene.objects[best].name
        else:
            gt_obj, frac = None, 0.0
        assoc.append({"prediction": r.prediction.name, "map_gt_name": r.gt_name, "gt_object": gt_obj, "fraction": frac,
                      "cells": sizes[k], "agrees": r.gt_name is None or r.gt_name == gt_obj})
    pred = PredArrays.concat(preds, P)
    seen = {a["gt_object"] for a in assoc if a["gt_object"]}
    extras = {"setting": "reconstructed", "num_cells": P, "association": assoc,
              "missed_objects": [o.name for o in gt_scene.objects if o.name not in seen]}
    return _eval_scene(name, gt, pred, category, extras)


# ------------------------------------------------------------------------------------------------
# scene points (Articulate3D): predictions on O-Voxel cells lifted to the scan's points
# ------------------------------------------------------------------------------------------------
def lift_to_points(cell_positions: np.ndarray, cell_masks: np.ndarray, points: np.ndarray, max_distance_m: float) -> np.ndarray:
    """(C, 3) cell positions, (K, C) bool masks, (P, 3) points (same frame) -> (K, P) bool: a point
    takes the membership of its nearest cell when that cell is within ``max_distance_m``."""
    from scipy.spatial import cKDTree

    cell_masks = np.asarray(cell_masks, dtype=bool).reshape(-1, len(cell_positions))
    if len(cell_positions) == 0 or len(points) == 0:
        return np.zeros((len(cell_masks), len(points)), dtype=bool)
    dist, nearest = cKDTree(np.asarray(cell_positions, float)).query(np.asarray(points, float), k=1)
    return cell_masks[:, nearest] & (dist <= max_distance_m)[None, :]


def points_eval_scene(a3d_scene, recon: Sequence[ReconObject], max_distance_m: float = 0.03, score: ScoreSource = "predictor") -> EvalScene:
    """An Articulate3D scan (``funart.datasets.articulate3d.Articulate3DScene``, scan frame = world)
    scored on its own points: every predicted mask over the reconstructed cells is lifted to the
    scan points by nearest cell (``lift_to_points``)."""
    ovoxels = [r.ovoxel for r in recon]
    sizes = [len(ov) for ov in ovoxels]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    C = int(offsets[-1])
    preds = PredArrays.concat(
        [predicted_arrays(r.prediction, sizes[k], C, int(offsets[k]), None, score, a3d_scene.scan_id) for k, r in enumerate(recon)], C
    )
    cells = np.concatenate([ov.positions_metric() for ov in ovoxels]) if C else np.zeros((0, 3))
    masks = lift_to_points(cells, preds.masks, a3d_scene.points, max_distance_m)
    inter = lift_to_points(cells, preds.interact_masks, a3d_scene.points, max_distance_m)
    ev = a3d_scene.eval_scene(masks, preds.scores, preds.classes, preds.origins, preds.axes, inter)
    ev.pred_spans = preds.spans
    ev.extras.update({"setting": "scene-points", "pred_names": preds.names, "score_fallbacks": preds.score_fallbacks})
    return ev


__all__ = [
    "DEFAULT_LABEL_DISTANCE_VOXELS",
    "DEFAULT_RECON_LABEL_DISTANCE_M",
    "SCORE_SOURCES",
    "GTPoints",
    "PredArrays",
    "ReconObject",
    "gt_object_ovoxel",
    "gt_points_from_labels",
    "joint_in_frame",
    "joint_span",
    "lift_to_points",
    "object_eval_scene",
    "points_eval_scene",
    "predicted_arrays",
    "scene_eval_scene",
    "scene_labels",
]
