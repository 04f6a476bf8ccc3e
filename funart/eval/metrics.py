"""The seed's three tables (movable-part segmentation, articulation, interactable segmentation)
plus motion-range metrics and a per-category breakdown, from a list of ``EvalScene``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from funart.eval.data import CLASS_NAMES, ROTATION, TRANSLATION, EvalScene
from funart.eval.protocol import Criterion, MatchLists, average_precision, match_scene

AP_THRESHOLDS: tuple[float, ...] = tuple(round(0.5 + 0.05 * i, 2) for i in range(9))  # 0.50:0.05:0.90
AXIS_TOL_DEG = 15.0
ORIGIN_TOL_M = 0.25
RANGE_TOL_REVOLUTE_DEG = 15.0
RANGE_TOL_PRISMATIC_M = 0.10


def _unit(v: np.ndarray) -> np.ndarray:
    return np.asarray(v, float) / np.linalg.norm(v)


def axis_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Sign-invariant angle between two axes, degrees in [0, 90]."""
    c = abs(float(np.dot(_unit(a), _unit(b))))
    return float(np.degrees(np.arccos(min(1.0, c))))


def line_distance(point: np.ndarray, origin: np.ndarray, axis: np.ndarray) -> float:
    d = np.asarray(point, float) - np.asarray(origin, float)
    u = _unit(axis)
    return float(np.linalg.norm(d - np.dot(d, u) * u))


def articulation_criteria(scene: EvalScene) -> dict[str, Criterion]:
    """The benchmark's AP50 articulation criteria for one scene, as accept(k, gt_id) functions."""
    gts = scene.gt_instances
    O, A = scene.pred_origins, scene.pred_axes

    def axis_ok(k: int, g: int) -> bool:
        return axis_angle_deg(A[k], gts[g].axis) < AXIS_TOL_DEG

    def origin_ok(k: int, g: int) -> bool:  # rotation only: prismatic origins are ignored
        return gts[g].cls != ROTATION or line_distance(O[k], gts[g].origin, gts[g].axis) < ORIGIN_TOL_M

    def standard(k: int, g: int) -> bool:
        if not axis_ok(k, g):
            return False
        if gts[g].cls != ROTATION:
            return True
        return line_distance(O[k], gts[g].origin, gts[g].axis) < ORIGIN_TOL_M and line_distance(gts[g].origin, O[k], A[k]) < ORIGIN_TOL_M

    def point(k: int, g: int) -> bool:
        return axis_ok(k, g) and float(np.linalg.norm(O[k] - gts[g].origin)) < ORIGIN_TOL_M

    return {"+axis": axis_ok, "+origin": origin_ok, "+origin+axis (standard)": standard, "+origin+axis (point)": point}


def _ap_over(scenes: Sequence[EvalScene], tau: float, which: str = "movable", criterion: str | None = None) -> dict[int, float]:
    """AP per class at one IoU threshold, matching per scene and class, pooled over scenes."""
    pooled = {c: MatchLists() for c in CLASS_NAMES}
    for s in scenes:
        if which == "movable":
            labels, masks, keep = s.gt_labels, s.pred_masks, np.ones(len(s.pred_scores), bool)
            gt_cls = {g: inst.cls for g, inst in s.gt_instances.items()}
        else:  # interactables: one instance per movable parent, class of the parent
            if s.gt_interact is None or s.pred_interact_masks is None:
                raise ValueError(f"scene {s.name!r}: interactable evaluation needs gt_interact and pred_interact_masks")
            labels, masks = s.gt_interact, s.pred_interact_masks
            keep = masks.any(1)
            gt_cls = {g: s.gt_instances[g].cls for g in np.unique(labels[labels > 0]).tolist()}
        accept, iou_gate = None, True
        if criterion == "+interact":
            accept, iou_gate = _interact_criterion(s, tau), False
        elif criterion is not None:
            accept = articulation_criteria(s)[criterion]
        for c in CLASS_NAMES:
            idx = np.flatnonzero((s.pred_classes == c) & keep)
            gt_ids = sorted(g for g, gc in gt_cls.items() if gc == c)
            pooled[c].extend(match_scene(labels, gt_ids, masks[idx], s.pred_scores[idx], tau, accept, idx, iou_gate))
    return {c: average_precision(m) for c, m in pooled.items()}


def true_positive_predictions(scene: EvalScene, tau: float = 0.5, criterion: str | None = None) -> np.ndarray:
    """(K,) bool: which movable predictions of ``scene`` the protocol counts as true positives at
    IoU ``tau`` with an articulation ``criterion`` (a key of ``articulation_criteria``, or None
    for the mask alone): labels for calibrating scores on predictions."""
    accept = None if criterion is None else articulation_criteria(scene)[criterion]
    gt_cls = {g: inst.cls for g, inst in scene.gt_instances.items()}
    out = np.zeros(len(scene.pred_scores), dtype=bool)
    for c in CLASS_NAMES:
        idx = np.flatnonzero(scene.pred_classes == c)
        gt_ids = sorted(g for g, gc in gt_cls.items() if gc == c)
        lists = match_scene(scene.gt_labels, gt_ids, scene.pred_masks[idx], scene.pred_scores[idx], tau, accept, idx)
        out[lists.true_positive_preds] = True
    return out


def _interact_criterion(s: EvalScene, tau: float) -> Criterion:
    """Hierarchical variant (the official ``match_criteria_I``): a movable prediction overlapping
    a GT part is correct when its interaction mask reaches IoU >= tau with that part's
    interactables; the movable masks' IoU is not tested."""
    if s.gt_interact is None or s.pred_interact_masks is None:
        raise ValueError(f"scene {s.name!r}: the hierarchical interactable criterion needs gt_interact and pred_interact_masks")

    def ok(k: int, g: int) -> bool:
        gt = s.gt_interact == g
        pm = s.pred_interact_masks[k]
        union = (gt | pm).sum()
        return union > 0 and (gt & pm).sum() / union >= tau

    return ok


def _summary(per_tau: dict[float, dict[int, float]]) -> dict:
    out: dict = {}
    for c, name in CLASS_NAMES.items():
        ap = float(np.nanmean([per_tau[t][c] for t in AP_THRESHOLDS])) if not all(np.isnan(per_tau[t][c]) for t in AP_THRESHOLDS) else float("nan")
        out[name] = {"AP": ap, "AP50": per_tau[0.5][c], "AP25": per_tau[0.25][c]}
    for key in ("AP", "AP50", "AP25"):
        vals = [out[n][key] for n in CLASS_NAMES.values()]
        out.setdefault("mean", {})[key] = float(np.nanmean(vals)) if not all(np.isnan(vals)) else float("nan")
    return out


def segmentation_table(scenes: Sequence[EvalScene], which: str = "movable") -> dict:
    per_tau = {t: _ap_over(scenes, t, which) for t in (*AP_THRESHOLDS, 0.25)}
    return _summary(per_tau)


def articulation_table(scenes: Sequence[EvalScene]) -> dict:
    out: dict = {}
    names = list(articulation_criteria(scenes[0]).keys()) if scenes else []
    base = _ap_over(scenes, 0.5)
    out["AP50"] = {CLASS_NAMES[c]: v for c, v in base.items()}
    for name in names:
        out[f"AP50 {name}"] = {CLASS_NAMES[c]: v for c, v in _ap_over(scenes, 0.5, criterion=name).items()}
    for row in out.values():
        vals = [row[n] for n in CLASS_NAMES.values()]
        row["mean"] = float(np.nanmean(vals)) if not all(np.isnan(vals)) else float("nan")
    return out


def interactable_table(scenes: Sequence[EvalScene]) -> dict:
    table = segmentation_table(scenes, which="interact")
    hier = _ap_over(scenes, 0.5, criterion="+interact")
    table["hierarchical AP50"] = {CLASS_NAMES[c]: v for c, v in hier.items()}
    vals = list(hier.values())
    table["hierarchical AP50"]["mean"] = float(np.nanmean(vals)) if not all(np.isnan(vals)) else float("nan")
    return table


@dataclass
class MotionRangeResult:
    num_gt: int
    num_matched: int
    num_correct: int
    all_part_recall: float
    matched_accuracy: float
    median_error: dict[str, float] = field(default_factory=dict)  # "rotation_deg", "translation_m"


def motion_range_metrics(scenes: Sequence[EvalScene], iou_tau: float = 0.5) -> MotionRangeResult:
    """The seed's range metrics on spans: a same-class prediction matched at IoU >= 0.5 is
    correct within 15 deg (revolute) / 10 cm (prismatic). GTs without a span are skipped."""
    n_gt = n_matched = n_correct = 0
    errors: dict[int, list[float]] = {ROTATION: [], TRANSLATION: []}
    for s in scenes:
        spans = s.pred_spans
        for g, inst in sorted(s.gt_instances.items()):
            if inst.span is None:
                continue
            n_gt += 1
            gt_mask = s.gt_labels == g
            cand = np.flatnonzero(s.pred_classes == inst.cls)
            if spans is None or len(cand) == 0:
                continue
            inter = (s.pred_masks[cand] & gt_mask).sum(1)
            union = (s.pred_masks[cand] | gt_mask).sum(1)
            iou = np.where(union > 0, inter / np.maximum(union, 1), 0.0)
            best = int(np.argmax(iou))
            if iou[best] < iou_tau or not np.isfinite(spans[cand[best]]):
                continue
            n_matched += 1
            err = abs(float(spans[cand[best]]) - inst.span)
            errors[inst.cls].append(err)
            tol = np.radians(RANGE_TOL_REVOLUTE_DEG) if inst.cls == ROTATION else RANGE_TOL_PRISMATIC_M
            n_correct += err < tol
    med = {
        "rotation_deg": float(np.degrees(np.median(errors[ROTATION]))) if errors[ROTATION] else float("nan"),
        "translation_m": float(np.median(errors[TRANSLATION])) if errors[TRANSLATION] else float("nan"),
    }
    return MotionRangeResult(
        n_gt, n_matched, n_correct, n_correct / n_gt if n_gt else float("nan"), n_correct / n_matched if n_matched else float("nan"), med
    )
