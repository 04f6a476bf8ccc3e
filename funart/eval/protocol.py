"""The Articulate3D instance-segmentation protocol (USDNet's evaluator, ScanNet AP), re-implemented.

Rules (see ../shared/reference/articulate3d-eval.md and the README's Evaluation section):
- Matching is per scene and per class. For each GT instance in id order, walk the predictions of
  that class overlapping it, in prediction order: the first unvisited one with IoU strictly > tau
  (and passing the optional articulation criterion) is the TP; every further matching prediction
  adds a FP carrying the lower of the two scores (the GT keeps the max). Unmatched GTs count as
  hard false negatives.
- An unmatched prediction is a FP unless more than tau of its points are void.
- AP: ScanNet's central-difference integration of the precision/recall curve over unique scores,
  with the artificial point (p = 1, r = 0); class with GT but no prediction = 0; class without
  GT = NaN (dropped by nanmean).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

# accept(k, gt_id) -> bool: an extra condition on top of IoU > tau (articulation criteria).
Criterion = Callable[[int, int], bool]


@dataclass
class MatchLists:
    """TP/FP evidence of one class at one threshold, concatenated over scenes."""

    y_true: list[float] = field(default_factory=list)
    y_score: list[float] = field(default_factory=list)
    hard_false_negatives: int = 0
    num_gt: int = 0
    num_pred: int = 0
    true_positive_preds: list[int] = field(default_factory=list)
    """``pred_index`` of the predictions that became true positives (one scene's indices)."""

    def extend(self, other: "MatchLists") -> None:
        """Pool ``other`` in (``true_positive_preds`` are per-scene indices: not pooled)."""
        self.y_true += other.y_true
        self.y_score += other.y_score
        self.hard_false_negatives += other.hard_false_negatives
        self.num_gt += other.num_gt
        self.num_pred += other.num_pred


def match_scene(
    gt_labels: np.ndarray,
    gt_ids: Sequence[int],
    pred_masks: np.ndarray,
    pred_scores: np.ndarray,
    tau: float,
    accept: Criterion | None = None,
    pred_index: Sequence[int] | None = None,
    iou_gate: bool = True,
) -> MatchLists:
    """Greedy matching of one class in one scene.

    gt_labels: (P,) int, 0 = void, other ids = GT instances of any class.
    gt_ids: the GT instance ids of this class, in evaluation (id) order.
    pred_masks: (K, P) bool masks of this class's predictions, in prediction order;
    pred_scores: (K,). pred_index: the original indices of these predictions, passed to
    ``accept`` (defaults to 0..K-1). iou_gate=False replaces the IoU test by ``accept`` alone
    (the official hierarchical interactable criterion); candidates always need an overlap > 0.
    Empty prediction masks are skipped entirely, as in the official evaluator.
    """
    nonempty = pred_masks.any(1)
    pred_index = np.arange(pred_masks.shape[0]) if pred_index is None else np.asarray(pred_index)
    pred_masks, pred_scores, pred_index = pred_masks[nonempty], np.asarray(pred_scores)[nonempty], pred_index[nonempty]
    K = pred_masks.shape[0]
    out = MatchLists(num_gt=len(gt_ids), num_pred=K)
    all_ids = np.unique(gt_labels[gt_labels > 0])
    gt_masks = gt_labels[None, :] == all_ids[:, None]  # [G_all, P]
    pred_f = pred_masks.astype(np.float64)
    inter = pred_f @ gt_masks.T.astype(np.float64)  # [K, G_all]
    pred_count = pred_masks.sum(1).astype(np.float64)
    gt_count = gt_masks.sum(1).astype(np.float64)
    union = pred_count[:, None] + gt_count[None, :] - inter
    iou = np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)
    col = {int(g): i for i, g in enumerate(all_ids)}

    def passes(k: int, g: int) -> bool:
        if inter[k, col[g]] <= 0 or (iou_gate and iou[k, col[g]] <= tau):
            return False
        return accept is None or accept(int(pred_index[k]), g)

    visited = np.zeros(K, dtype=bool)
    true: list[float] = []
    score: list[float] = []
    gt_true = [1.0] * len(gt_ids)
    gt_score = [0.0] * len(gt_ids)
    gt_matched = [False] * len(gt_ids)
    for gi, g in enumerate(gt_ids):
        if g not in col:  # GT instance with no points: can never be matched
            out.hard_false_negatives += 1
            continue
        for k in range(K):
            if visited[k] or not passes(k, g):
                continue
            conf = float(pred_scores[k])
            if gt_matched[gi]:
                low = min(gt_score[gi], conf)
                gt_score[gi] = max(gt_score[gi], conf)
                true.append(0.0)
                score.append(low)
            else:
                gt_matched[gi] = True
                gt_score[gi] = conf
                visited[k] = True
                out.true_positive_preds.append(int(pred_index[k]))
        if not gt_matched[gi]:
            out.hard_false_negatives += 1
    out.y_true = [t for t, m in zip(gt_true, gt_matched) if m] + true
    out.y_score = [s for s, m in zip(gt_score, gt_matched) if m] + score

    class_gts = [col[g] for g in gt_ids if g in col]
    void = gt_labels == 0
    for k in range(K):
        if any(passes(k, int(all_ids[c])) for c in class_gts):
            continue
        if (pred_masks[k] & void).sum() / pred_count[k] > tau:
            continue  # mostly on void: not a false positive
        out.y_true.append(0.0)
        out.y_score.append(float(pred_scores[k]))
    return out


def average_precision(lists: MatchLists) -> float:
    """ScanNet's AP from TP/FP evidence (central-difference integration); NaN without GT."""
    if lists.num_gt == 0:
        return float("nan")
    if lists.num_pred == 0 or len(lists.y_true) == 0:
        return 0.0
    y_true = np.asarray(lists.y_true, dtype=np.float64)
    y_score = np.asarray(lists.y_score, dtype=np.float64)
    order = np.argsort(y_score, kind="stable")
    y_score_sorted, y_true_sorted = y_score[order], y_true[order]
    cumsum = np.append(np.cumsum(y_true_sorted), 0.0)  # index -1 reads 0: "nothing below"
    _, unique_idx = np.unique(y_score_sorted, return_index=True)
    n_pr = len(unique_idx) + 1
    n = len(y_score_sorted)
    n_true = cumsum[-2] if n else 0.0
    precision, recall = np.zeros(n_pr), np.zeros(n_pr)
    for i, idx in enumerate(unique_idx):
        below = cumsum[idx - 1]
        tp = n_true - below
        fp = n - idx - tp
        fn = below + lists.hard_false_negatives
        precision[i] = tp / (tp + fp)
        recall[i] = tp / (tp + fn) if (tp + fn) > 0 else 0.0
    precision[-1], recall[-1] = 1.0, 0.0
    r = np.concatenate([[recall[0]], recall, [0.0]])
    step = np.convolve(r, [-0.5, 0.0, 0.5], "valid")
    return float(np.dot(precision, step))
