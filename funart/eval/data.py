"""Per-scene evaluation inputs: ground truth and predictions as per-point masks.

This mirrors the Articulate3D benchmark (USDNet's evaluator): every mask is over one array of
evaluation points of the scene; classes are motion types only (rotation = 1, translation = 2);
every point that is not a movable part is void. A GT point label follows the benchmark's
encoding ``sem * 1000 + inst + 1`` (0 = void); any positive id works here, the class comes from
``gt_instances``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from funart.errors import InputError, listed

ROTATION = 1
TRANSLATION = 2
CLASS_NAMES: dict[int, str] = {ROTATION: "rotation", TRANSLATION: "translation"}
KIND_TO_CLASS: dict[str, int] = {"rotational": ROTATION, "prismatic": TRANSLATION}


@dataclass(frozen=True)
class GTInstance:
    """One ground-truth movable part. origin/axis in the scene frame (m); span in rad or m."""

    cls: int
    origin: np.ndarray
    axis: np.ndarray
    span: float | None = None


@dataclass
class EvalScene:
    """Everything the evaluator needs for one scene (or one object in the GT-object setting).

    gt_labels: (P,) int64, 0 = void, else a key of ``gt_instances``.
    gt_interact: (P,) int64, 0 = not interactable, else the id of the movable GT instance the
        interactable belongs to (all interactables of one part form one instance).
    pred_masks: (K, P) bool; pred_scores (K,) ranking only; pred_classes (K,) in {1, 2};
    pred_origins, pred_axes (K, 3) scene frame; pred_spans (K,) (NaN = not predicted);
    pred_interact_masks: (K, P) bool or None, the interaction mask of each movable prediction
        (union of its FIEs), scored as one interactable instance with the part's class and score.
    """

    name: str
    gt_labels: np.ndarray
    gt_instances: dict[int, GTInstance]
    pred_masks: np.ndarray
    pred_scores: np.ndarray
    pred_classes: np.ndarray
    pred_origins: np.ndarray
    pred_axes: np.ndarray
    pred_spans: np.ndarray | None = None
    gt_interact: np.ndarray | None = None
    pred_interact_masks: np.ndarray | None = None
    category: str = "all"
    extras: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.validate()

    @property
    def num_points(self) -> int:
        return int(self.gt_labels.shape[0])

    def _fail(self, field_name: str, msg: str) -> InputError:
        return InputError(f"scene {self.name!r}: {field_name}: {msg}")

    def validate(self) -> None:
        self.gt_labels = np.asarray(self.gt_labels)
        if self.gt_labels.ndim != 1 or not np.issubdtype(self.gt_labels.dtype, np.integer):
            raise self._fail("gt_labels", f"expected (P,) integers, got {self.gt_labels.dtype} {self.gt_labels.shape}")
        P = self.num_points
        present = set(np.unique(self.gt_labels[self.gt_labels > 0]).tolist())
        missing = sorted(present - set(self.gt_instances))
        if missing:
            raise self._fail("gt_labels", f"instance ids {listed(missing)} have no entry in gt_instances")
        for gid, inst in self.gt_instances.items():
            if inst.cls not in CLASS_NAMES:
                raise self._fail(f"gt_instances[{gid}].cls", f"unknown class id {inst.cls}, expected one of {listed(sorted(CLASS_NAMES))}")
            for name in ("origin", "axis"):
                v = np.asarray(getattr(inst, name), dtype=np.float64)
                if v.shape != (3,) or not np.all(np.isfinite(v)):
                    raise self._fail(f"gt_instances[{gid}].{name}", f"expected a finite 3-vector, got {v.tolist()}")
            if np.linalg.norm(inst.axis) < 1e-9:
                raise self._fail(f"gt_instances[{gid}].axis", "zero-length axis")
        masks = np.asarray(self.pred_masks)
        if masks.ndim != 2 or masks.shape[1] != P:
            raise self._fail("pred_masks", f"expected (K, {P}) masks over the scene's {P} points, got shape {masks.shape}")
        self.pred_masks = masks > 1e-3 if masks.dtype != bool else masks
        K = masks.shape[0]
        self.pred_scores = self._vector("pred_scores", self.pred_scores, K)
        classes = np.asarray(self.pred_classes)
        if classes.shape != (K,):
            raise self._fail("pred_classes", f"expected ({K},), got {classes.shape}")
        bad = sorted(set(classes.tolist()) - set(CLASS_NAMES))
        if bad:
            raise self._fail("pred_classes", f"unknown class ids {listed(bad)}, expected {listed(sorted(CLASS_NAMES))}")
        self.pred_classes = classes.astype(np.int64)
        for name in ("pred_origins", "pred_axes"):
            arr = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1, 3) if K else np.zeros((0, 3))
            if arr.shape != (K, 3) or not np.all(np.isfinite(arr)):
                raise self._fail(name, f"expected finite ({K}, 3), got shape {np.shape(getattr(self, name))} or non-finite values")
            setattr(self, name, arr)
        if K and np.any(np.linalg.norm(self.pred_axes, axis=1) < 1e-9):
            raise self._fail("pred_axes", "zero-length axis")
        if self.pred_spans is not None:
            spans = np.asarray(self.pred_spans, dtype=np.float64)
            if spans.shape != (K,):
                raise self._fail("pred_spans", f"expected ({K},), got {spans.shape}")
            self.pred_spans = spans
        if self.gt_interact is not None:
            gi = np.asarray(self.gt_interact)
            if gi.shape != (P,) or not np.issubdtype(gi.dtype, np.integer):
                raise self._fail("gt_interact", f"expected ({P},) integers, got {gi.dtype} {gi.shape}")
            unknown = sorted(set(np.unique(gi[gi > 0]).tolist()) - set(self.gt_instances))
            if unknown:
                raise self._fail("gt_interact", f"parent ids {listed(unknown)} are not movable GT instances")
            self.gt_interact = gi.astype(np.int64)
        if self.pred_interact_masks is not None:
            im = np.asarray(self.pred_interact_masks)
            if im.shape != (K, P):
                raise self._fail("pred_interact_masks", f"expected ({K}, {P}), got {im.shape}")
            self.pred_interact_masks = im > 1e-3 if im.dtype != bool else im

    def _vector(self, name: str, value, K: int) -> np.ndarray:
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape != (K,) or not np.all(np.isfinite(arr)):
            raise self._fail(name, f"expected finite ({K},), got shape {arr.shape}")
        return arr
