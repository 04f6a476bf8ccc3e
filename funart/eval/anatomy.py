"""Failure anatomy: where a method loses movable parts and FIEs, per object category.

AP says how much is wrong; this table says what. Per category (of the GT object a GT node or a
prediction belongs to), counted on the same ``EvalScene`` s the evaluator scores, every
prediction counted whatever its score (ranking plays no part):

- ``gt_parts``: GT movable parts (void parts, FIEs and unobserved parts are not counted);
- ``found``: GT parts that some prediction, of any class, overlaps at IoU > 0.5;
- ``predictions``: predicted movable parts, attributed to the GT object holding most of their
  cells (predictions on no GT object: category ``(none)``);
- ``merged``: predictions holding at least half of the cells of two or more GT parts;
- ``spurious_static``: predictions with more than 90 % of their cells on static geometry (the
  base and fixed parts of a GT object, their FIEs excluded);
- ``hinge_checked`` / ``wrong_hinge``: found GT rotational parts whose best-overlapping
  prediction is rotational, and those of them whose hinge is vertical where the GT hinge is
  horizontal or vice versa (vertical: |axis z| > cos 45 deg; door versus flap);
- ``gt_fies`` / ``fies_found``: GT FIEs (every one, on movable parts or on the base, jointed or
  not) and those some predicted FIE overlaps at IoU > 0.5.

Inputs: ``EvalScene.extras["anatomy"]``, an ``AnatomyInputs`` that ``funart.eval.convert`` adds
to every GT-object and reconstructed scene. ``anatomy_table(scenes)`` sums them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from funart.eval.data import ROTATION, EvalScene

IOU_FOUND = 0.5
STATIC_SHARE = 0.9
MERGE_COVER = 0.5
VERTICAL_COS = float(np.cos(np.radians(45.0)))
NO_CATEGORY = "(none)"


@dataclass
class FIERef:
    """One GT FIE: its object (index into ``AnatomyInputs.object_categories``), name, label, cells."""

    object: int
    name: str
    label: str
    cells: np.ndarray


@dataclass
class AnatomyInputs:
    """What the anatomy needs beyond the evaluator's arrays, for one scene.

    point_object: (P,) int64 GT object of each evaluation point (-1 none); static: (P,) bool,
    points on a GT object's base or fixed parts that are not FIE points; gt_part_object: GT
    instance id -> object index; gt_fies: every GT FIE; pred_fies: (M,) int64 point indices of
    each predicted FIE (on parts and on the base).
    """

    object_categories: list[str]
    point_object: np.ndarray
    static: np.ndarray
    gt_part_object: dict[int, int]
    gt_fies: list[FIERef] = field(default_factory=list)
    pred_fies: list[np.ndarray] = field(default_factory=list)


@dataclass
class Counts:
    objects: int = 0
    gt_parts: int = 0
    found: int = 0
    predictions: int = 0
    merged: int = 0
    spurious_static: int = 0
    hinge_checked: int = 0
    wrong_hinge: int = 0
    gt_fies: int = 0
    fies_found: int = 0

    def add(self, other: "Counts") -> None:
        for f in fields(self):
            setattr(self, f.name, getattr(self, f.name) + getattr(other, f.name))


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of two (P,) bool masks."""
    union = int(np.count_nonzero(a | b))
    return int(np.count_nonzero(a & b)) / union if union else 0.0


def _vertical(axis: np.ndarray) -> bool:
    a = np.asarray(axis, dtype=np.float64)
    return abs(a[2]) / max(float(np.linalg.norm(a)), 1e-12) > VERTICAL_COS


def scene_anatomy(ev: EvalScene) -> dict[str, Counts]:
    """Counts per category for one scene (see the module docstring); {} without inputs."""
    inp: AnatomyInputs | None = ev.extras.get("anatomy")
    if inp is None:
        return {}
    out: dict[str, Counts] = {}

    def at(category: str) -> Counts:
        return out.setdefault(category, Counts())

    cats = inp.object_categories
    for c in cats:
        at(c).objects += 1
    P = ev.num_points
    preds = np.asarray(ev.pred_masks, dtype=bool).reshape(-1, P)
    sizes = preds.sum(1)
    gt_ids = sorted(gid for gid in ev.gt_instances if np.any(ev.gt_labels == gid))
    gt_sizes = np.array([np.count_nonzero(ev.gt_labels == gid) for gid in gt_ids])
    inter = np.stack([(preds & (ev.gt_labels == gid)).sum(1) for gid in gt_ids], axis=1) if gt_ids else np.zeros((len(preds), 0))
    iou = inter / np.maximum(sizes[:, None] + gt_sizes[None, :] - inter, 1)  # (K, G)
    for g, gid in enumerate(gt_ids):
        c = at(cats[inp.gt_part_object[gid]])
        c.gt_parts += 1
        if len(preds) == 0 or iou[:, g].max() <= IOU_FOUND:
            continue
        c.found += 1
        best = int(np.argmax(iou[:, g]))
        if ev.gt_instances[gid].cls == ROTATION and int(ev.pred_classes[best]) == ROTATION:
            c.hinge_checked += 1
            c.wrong_hinge += int(_vertical(ev.pred_axes[best]) != _vertical(ev.gt_instances[gid].axis))
    on_static = (preds & inp.static).sum(1)
    for k, m in enumerate(preds):
        if sizes[k] == 0:
            continue
        owners = inp.point_object[m]
        owners = owners[owners >= 0]
        c = at(cats[int(np.bincount(owners).argmax())] if len(owners) else NO_CATEGORY)
        c.predictions += 1
        c.merged += int(np.count_nonzero(inter[k] >= MERGE_COVER * gt_sizes) >= 2)
        c.spurious_static += int(on_static[k] > STATIC_SHARE * sizes[k])
    pred_fie_masks = []
    for cells in inp.pred_fies:
        mask = np.zeros(P, dtype=bool)
        mask[cells] = True
        pred_fie_masks.append(mask)
    for fie in inp.gt_fies:
        if len(fie.cells) == 0:
            continue
        c = at(cats[fie.object])
        c.gt_fies += 1
        gt = np.zeros(P, dtype=bool)
        gt[fie.cells] = True
        c.fies_found += int(any(_iou(m, gt) > IOU_FOUND for m in pred_fie_masks))
    return out


@dataclass
class AnatomyTable:
    """Counts per category and their total."""

    rows: dict[str, Counts]

    @property
    def total(self) -> Counts:
        t = Counts()
        for c in self.rows.values():
            t.add(c)
        return t

    def to_dict(self) -> dict:
        return {"categories": {k: asdict(v) for k, v in self.rows.items()}, "all": asdict(self.total),
                "definitions": {"iou_found": IOU_FOUND, "static_share": STATIC_SHARE, "merge_cover": MERGE_COVER,
                                "vertical_if_abs_axis_z_above": VERTICAL_COS}}

    def markdown(self, title: str = "") -> str:
        head = ("| category | objects | GT parts | found (IoU > 0.5) | predictions | merged (> 1 GT part) | spurious (> 90 % static) "
                "| wrong hinge / checked | GT FIEs | FIEs found |")
        lines = ([f"Failure anatomy{': ' + title if title else ''} (every prediction, whatever its score)", ""] if title is not None else [])
        lines += [head, "|" + "---|" * 10]
        for name, c in [*sorted(self.rows.items()), ("**all**", self.total)]:
            lines.append(f"| {name} | {c.objects} | {c.gt_parts} | {c.found} | {c.predictions} | {c.merged} | {c.spurious_static} "
                         f"| {c.wrong_hinge} / {c.hinge_checked} | {c.gt_fies} | {c.fies_found} |")
        return "\n".join(lines)


def anatomy_table(scenes: Sequence[EvalScene]) -> AnatomyTable:
    """The anatomy summed over scenes (scenes without ``extras["anatomy"]`` add nothing)."""
    rows: dict[str, Counts] = {}
    for ev in scenes:
        for cat, c in scene_anatomy(ev).items():
            rows.setdefault(cat, Counts()).add(c)
    return AnatomyTable(rows)


__all__ = ["AnatomyInputs", "AnatomyTable", "Counts", "FIERef", "anatomy_table", "scene_anatomy"]
